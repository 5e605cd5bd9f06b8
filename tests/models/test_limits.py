"""Memory limits: sizes printed in binary units, a request over the share of available memory refused by key."""
import pytest

from legvision.models import limits
from legvision.models.errors import ConfigError


@pytest.mark.parametrize("nbytes, text", [
    (3 * 2**40, "3 TB"), (1.5 * 2**30, "1.5 GB"), (2**30 - 2**20, "1.02e+03 MB"), (5 * 2**20, "5 MB"), (512.0, "0.5 kB"),
])
def test_sizes_in_binary_units(nbytes, text):
    assert limits._size(nbytes) == text


def test_a_request_over_the_share_of_available_memory_is_refused_by_key(monkeypatch):
    monkeypatch.setattr(limits, "available_memory_bytes", lambda: 10 * 2**30)
    limits.check_fits(0.79 * 10 * 2**30, "the scans", "scan.resolution")
    with pytest.raises(ConfigError, match=r"scan.resolution: the scans need about 8.1 GB of memory, more than the 8 GB"):
        limits.check_fits(0.81 * 10 * 2**30, "the scans", "scan.resolution")


def test_available_memory_is_positive_and_at_most_the_physical_memory():
    import os

    physical = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    assert 0 < limits.available_memory_bytes() <= physical


def test_mem_available_is_read_in_kibibytes(monkeypatch):
    # /proc/meminfo gives its sizes in kB meaning 1024 bytes (proc(5): "kibibytes").
    import io

    meminfo = "MemTotal:       16318412 kB\nMemFree:          1234567 kB\nMemAvailable:    2048 kB\nBuffers:  1 kB\n"
    monkeypatch.setattr(limits, "open", lambda *args, **kwargs: io.StringIO(meminfo), raising=False)
    assert limits.available_memory_bytes() == 2 * 2**20


def test_a_request_of_exactly_the_share_fits(monkeypatch):
    """check_fits refuses what *exceeds* MEMORY_SHARE (80 %) of MemAvailable: the share itself fits, one byte more not."""
    available = 10 * 2**30
    monkeypatch.setattr(limits, "available_memory_bytes", lambda: available)
    share = 0.8 * available  # 8 GiB, an exact binary number
    limits.check_fits(share, "the scans", "scan.resolution")
    with pytest.raises(ConfigError, match="scan.resolution"):
        limits.check_fits(share + 1, "the scans", "scan.resolution")
