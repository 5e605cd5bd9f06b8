"""Running a study's cells: in-process or on a dask.distributed cluster, each cell saved as it completes.

A cell is a module-level function and its arguments (so Dask can ship it, as the calibration campaigns ship their
chunks: analysis/campaign.py) whose result is a JSON row. Cell `key` is written atomically to DIR/cells/KEY.json
with the study's settings; a rerun with the same settings takes the saved rows (resume after Ctrl-C, a kill or a
lost scheduler) and runs only the others. The Dask client comes from the `analysis/dask_cluster.connect_dask` (the
scheduler's identity checked first, under a hard timeout); a lost scheduler is BackendLostError (exit 4).
"""
from __future__ import annotations

import json
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from legvision.analysis.dask_cluster import connect_dask, gather_as_completed
from legvision.models.io import to_json_text, write_json_atomic


@dataclass(frozen=True)
class StudyCell:
    key: str  # file name of the saved row (unique within the study)
    label: str  # what the progress line says
    fn: Callable  # module-level: fn(*args) -> dict (a JSON row)
    args: tuple


def load_saved_row(path: Path, settings: dict) -> dict | None:
    """The row saved at `path` if it was computed with `settings` (None otherwise, or when unreadable)."""
    if not path.exists():
        return None
    try:
        saved = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if isinstance(saved, dict) and saved.get("settings") == json.loads(to_json_text(settings)):
        return saved.get("row")
    return None


def run_cells(study: str, cells: list[StudyCell], cells_dir: Path, settings: dict, progress: bool = True,
              dask_scheduler: str | None = None, dask_timeout_s: float = 5.0) -> list[dict]:
    """The rows of `cells`, in order: saved ones taken, the others computed (on the Dask cluster at
    `dask_scheduler` if given) and saved as each completes."""
    rows: dict[str, dict] = {}
    for cell in cells:
        saved = load_saved_row(Path(cells_dir) / f"{cell.key}.json", settings)
        if saved is not None:
            rows[cell.key] = saved
    todo = [c for c in cells if c.key not in rows]

    def done(cell, row):
        write_json_atomic(Path(cells_dir) / f"{cell.key}.json", {"settings": settings, "row": row})
        rows[cell.key] = row
        if progress:
            sys.stderr.write(f"study {study}: {len(rows)}/{len(cells)} cells ({cell.label}) done\n")
            sys.stderr.flush()

    if progress and len(todo) < len(cells):
        sys.stderr.write(f"study {study}: {len(cells) - len(todo)} of {len(cells)} cells taken from {cells_dir}\n")
    if dask_scheduler and todo:
        _run_on_dask(todo, dask_scheduler, dask_timeout_s, done)
    else:
        for cell in todo:
            if progress:
                sys.stderr.write(f"study {study}: cell {len(rows) + 1}/{len(cells)} ({cell.label})\n")
                sys.stderr.flush()
            done(cell, cell.fn(*cell.args))
    return [rows[c.key] for c in cells]


def _run_on_dask(todo: list[StudyCell], address: str, timeout_s: float, done) -> None:
    """Every cell a task (retried twice if its worker dies); rows saved in completion order."""
    client = connect_dask(address, timeout_s)
    try:
        futures = {client.submit(c.fn, *c.args, pure=False, retries=2): c for c in todo}
        gather_as_completed(client, address, list(futures), lambda fut, row: done(futures[fut], row), kept="cells")
    finally:
        client.close()
