"""Result files written atomically: a crash or Ctrl-C never leaves a half-written file."""
from __future__ import annotations

import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from legvision.models.errors import ConfigError

# Input files (JSON, TOML) larger than this are refused before reading (a calibration file is ~2 kB).
MAX_INPUT_BYTES = 64 * 2**20


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if np.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def to_json_text(data: Any) -> str:
    """JSON text of `data` (numpy arrays and scalars converted, NaN/inf as null)."""
    return json.dumps(_jsonable(data), indent=2, sort_keys=False) + "\n"


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """Write `data` to `path` through a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file normal permissions
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_text_atomic(path: str | Path, text: str) -> Path:
    return write_bytes_atomic(path, text.encode())


def write_json_atomic(path: str | Path, data: Any) -> Path:
    return write_text_atomic(path, to_json_text(data))


def new_figure(**kwargs):
    """A matplotlib Figure outside pyplot (no backend to choose, no global figure list): draw on it, then
    `save_figure_atomic`. kwargs: those of matplotlib.figure.Figure (figsize, layout, ...)."""
    from matplotlib.figure import Figure

    return Figure(**kwargs)


def save_figure_atomic(fig, path: str | Path, dpi: int = 110) -> Path:
    """Save a matplotlib figure (`new_figure`) as PNG atomically."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    return write_bytes_atomic(path, buf.getvalue())


def read_text(path: str | Path, what: str) -> str:
    """The text of the input file `path`; ConfigError naming the file (and `what` it should be) if it cannot be
    read, is larger than MAX_INPUT_BYTES or is not UTF-8 text."""
    path = Path(path)
    try:
        if path.stat().st_size > MAX_INPUT_BYTES:
            raise ConfigError(f"corrupt {what} {path}: larger than {MAX_INPUT_BYTES // 2**20} MB")
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {path}: {exc.strerror}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"corrupt {what} {path}: not UTF-8 text (byte {exc.start}); save it as UTF-8") from None


def read_json(path: str | Path, what: str) -> Any:
    """The JSON in `path` (read_text's checks); ConfigError naming the file if it is not valid JSON or is
    nested too deeply."""
    text = read_text(path, what)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"corrupt {what} {path}: not valid JSON ({exc.msg}, line {exc.lineno})") from None
    except RecursionError:
        raise ConfigError(f"corrupt {what} {path}: nested too deeply") from None
