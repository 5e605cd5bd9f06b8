"""`legvision calibrate` and `simulate` with several cameras (issue 11)."""
import json
from pathlib import Path

import numpy as np

from legvision.models.calibration_file import load_calibration
from legvision.models.config import load_config
from tests.cli.helpers import assert_one_line_error, run

TWO = str(Path(__file__).resolve().parents[2] / "examples" / "configs" / "two_cameras.toml")


def test_calibrate_writes_the_camera_poses_and_they_are_exact_without_noise(tmp_path, capsys):
    code, out, err = run(["calibrate", "--config", TWO, "--noise-deg", "0", "--quiet", "--out", str(tmp_path)], capsys)
    assert code == 0, err
    data = load_calibration(tmp_path / "calibration.json")
    cfg = load_config(TWO)
    assert [c["name"] for c in data["cameras"]] == ["front", "side"]
    X_C0C1 = cfg.camera.X_CW @ cfg.camera_models[1].X_WC
    np.testing.assert_allclose(data["cameras"][1]["R_C0C"], X_C0C1.R, atol=1e-10)
    np.testing.assert_allclose(data["cameras"][1]["p_C0C"], X_C0C1.p, atol=1e-10)
    np.testing.assert_allclose(data["p_CA"], cfg.p_CA_true, atol=1e-10)
    assert json.loads((tmp_path / "summary.json").read_text())["cameras"] == 2


def test_calibration_with_another_camera_count_is_refused(tmp_path, capsys):
    code, _, err = run(["calibrate", "--config", TWO, "--noise-deg", "0", "--quiet", "--out", str(tmp_path / "cal")], capsys)
    assert code == 0, err
    assert_one_line_error("simulate", ["--calibration", str(tmp_path / "cal" / "calibration.json"), "--duration", "0.1"],
                          "holds 2 camera(s), the configuration 1", tmp_path, capsys)
