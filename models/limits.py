"""Size limits: refuse a request whose memory estimate exceeds what the machine has available."""
from __future__ import annotations

import os

from legvision.models.errors import ConfigError

# Share of the available memory a single request may plan to use.
MEMORY_SHARE = 0.8


def available_memory_bytes() -> int:
    """MemAvailable of /proc/meminfo (Linux), else the physical memory."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def _size(nbytes: float) -> str:
    for unit, scale in (("TB", 2**40), ("GB", 2**30), ("MB", 2**20)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{nbytes / 2**10:.3g} kB"


def check_fits(nbytes: float, what: str, key: str) -> None:
    """ConfigError naming `key` when `nbytes` exceed MEMORY_SHARE of the available memory."""
    limit = MEMORY_SHARE * available_memory_bytes()
    if nbytes > limit:
        raise ConfigError(f"{key}: {what} need about {_size(nbytes)} of memory, more than the {_size(limit)} "
                          f"this machine has available ({MEMORY_SHARE:.0%} of MemAvailable)")
