"""The one progress mechanism: a tqdm bar on stderr, drawn only when stderr is a terminal (and not --quiet)."""
from __future__ import annotations

import sys

from tqdm import tqdm


def progress_bar(total: int | None, desc: str, enabled: bool = True, initial: int = 0, unit: str = "it") -> tqdm:
    """A tqdm bar of `total` steps (None: a stream of unknown length); silent when `enabled` is false or stderr
    is not a terminal (logs, CI, pipes)."""
    return tqdm(total=total, desc=desc, initial=initial, unit=unit, file=sys.stderr, dynamic_ncols=True,
                disable=not (enabled and sys.stderr.isatty()))


def progress_callback(desc: str, enabled: bool = True, unit: str = "it"):
    """report(k, n=None) for the analysis functions' progress arguments: the progress_bar moved to k done of n
    (n None for a stream whose length is not known ahead), closed when k reaches n."""
    bar = None

    def report(k: int, n: int | None = None) -> None:
        nonlocal bar
        if bar is None:
            bar = progress_bar(n, desc, enabled, unit=unit)
        bar.update(k - bar.n)
        if n is not None and k >= n:
            bar.close()

    return report
