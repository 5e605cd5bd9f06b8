"""The exit codes are an interface (README, "Robustness"): scripts test for 2, 3, 4 and 130."""
import re
from pathlib import Path

from legvision.models import errors


def test_exit_codes_are_the_readmes():
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    documented = {
        "exit code 2": errors.EXIT_REFUSED, "exit 3": errors.EXIT_DIVERGED, "exits 4": errors.EXIT_BACKEND_LOST,
        "exits 130": errors.EXIT_INTERRUPTED,
    }
    for phrase, code in documented.items():
        assert re.search(rf"\b{phrase}\b", readme), phrase
        assert int(phrase.split()[-1]) == code, phrase
    assert errors.LegvisionError.exit_code == errors.EXIT_REFUSED
    assert errors.BackendLostError.exit_code == errors.EXIT_BACKEND_LOST
    assert all(issubclass(e, errors.LegvisionError) and e.exit_code == 2 for e in
               (errors.ConfigError, errors.KinematicsError, errors.VisibilityError, errors.CalibrationError,
                errors.RecordingError))
