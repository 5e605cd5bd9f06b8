"""The one progress mechanism: a tqdm bar on stderr, drawn only when stderr is a terminal (and not --quiet)."""
from __future__ import annotations

import sys

from tqdm import tqdm


def progress_bar(total: int, desc: str, enabled: bool = True, initial: int = 0, unit: str = "it") -> tqdm:
    """A tqdm bar of `total` steps; silent when `enabled` is false or stderr is not a terminal (logs, CI, pipes)."""
    return tqdm(total=total, desc=desc, initial=initial, unit=unit, file=sys.stderr, dynamic_ncols=True,
                disable=not (enabled and sys.stderr.isatty()))
