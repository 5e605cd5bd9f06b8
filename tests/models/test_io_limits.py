"""read_text's size limit (JSON and TOML inputs): a file of exactly MAX_INPUT_BYTES (64 MiB) is read, one byte
more is refused unread."""
import pytest

from legvision.models import io
from legvision.models.errors import ConfigError


def test_the_size_limit_is_64_mib_inclusive(tmp_path):
    assert io.MAX_INPUT_BYTES == 64 * 1024 * 1024  # the documented limit (a calibration file is ~2 kB)
    at_limit = tmp_path / "at_limit.json"
    with open(at_limit, "wb") as f:
        f.write(b'{"a": 1}')
        f.truncate(io.MAX_INPUT_BYTES)  # zero bytes after the JSON: read, then refused as not valid JSON
    with pytest.raises(ConfigError, match="not valid JSON"):
        io.read_json(at_limit, "calibration")
    over = tmp_path / "over.json"
    with open(over, "wb") as f:
        f.truncate(io.MAX_INPUT_BYTES + 1)  # sparse: nothing is written, nothing must be read
    with pytest.raises(ConfigError, match="larger than 64 MB"):
        io.read_json(over, "calibration")


def test_a_json_file_round_trips_numpy_values_and_non_finite_numbers_become_null(tmp_path):
    import numpy as np

    path = io.write_json_atomic(tmp_path / "d.json", {"a": np.arange(3), "b": np.float64(0.5), "c": np.int64(7),
                                                      "d": np.bool_(True), "e": float("nan"), "f": (1, np.inf)})
    assert io.read_json(path, "data") == {"a": [0, 1, 2], "b": 0.5, "c": 7, "d": True, "e": None, "f": [1, None]}
