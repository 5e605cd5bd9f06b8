"""`legvision simulate`: outputs exist and parse; user errors give one line and exit code 2."""
import json

import numpy as np
import pytest

from legvision.cli.main import main
from legvision.models.calibration_file import save_calibration
from legvision.models.config import load_config


def test_outputs_exist_and_parse(tmp_path, capsys):
    out = tmp_path / "run"
    # lambda = 1: the leg-speed limit of diagrams/actuation.py binds only for the first 0.24 s.
    assert main(["simulate", "--duration", "0.8", "--gain", "1", "--out", str(out), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    summary = json.loads((out / "summary.json").read_text())
    assert printed == summary
    assert summary["gain"] == 1.0 and summary["duration_s"] == 0.8 and summary["noise_deg"] == 0.0
    assert summary["fitted_decay_rate"] == pytest.approx(-2.0, rel=0.1)
    for name in ("leg_errors.png", "joint_velocities.png", "trajectories.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    html = (out / "meshcat_recording.html").read_text()
    assert "<html" in html.lower() and "meshcat" in html.lower()
    with np.load(out / "signals.npz") as signals:
        assert signals["leg_edges"].shape == (41, 36) and signals["platform_p"].shape == (41, 3)


def test_calibration_file_and_flags(tmp_path, capsys):
    cfg = load_config(None)
    p_CA = cfg.camera.X_CW.apply(cfg.geometry.p_WA) + np.array([1e-3, 0.0, 0.0])
    calibration = save_calibration(tmp_path / "cal.json", p_CA, "test", 0.0, 0, 64)
    out = tmp_path / "run"
    args = ["simulate", "--duration", "0.3", "--calibration", str(calibration), "--legs", "1,3,5",
            "--no-joint-sensors", "--noise-deg", "0.02", "--seed", "3", "--camera-rate", "25", "--no-html", "--out", str(out)]
    assert main(args) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["calibrated_p_CA"] and s["p_CA_estimate_error_max_mm"] == pytest.approx(1.0)
    assert s["legs"] == [1, 3, 5] and s["use_joint_sensors"] is False and s["seed"] == 3 and s["noise_deg"] == 0.02
    assert s["camera_rate_hz"] == 25.0 and s["samples"] == 8  # 0.3 s at 25 Hz: t = 0, 0.04, ..., 0.28
    assert not (out / "meshcat_recording.html").exists()


@pytest.mark.parametrize("args, message", [
    (["--legs", "0,1"], "at least three legs"),
    (["--legs", "0,1,x"], "--legs"),
    (["--goal-translation", "0,0,0.3"], "outside the workspace"),
    (["--goal-rotation-deg", "0,0"], "--goal-rotation-deg"),
    (["--gain", "-1"], "gain"),
    (["--calibration", "/nonexistent/cal.json"], "cannot read calibration"),
    (["--seed", "-1"], "seed"),
    (["--duration", "0"], "duration"),
    (["--camera-rate", "0"], "rate_hz"),
])
def test_user_errors_give_one_line_and_exit_2(tmp_path, capsys, args, message):
    out = tmp_path / "run"
    assert main(["simulate", "--duration", "0.1", "--no-html", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and err[0].startswith("legvision simulate: error:")
    assert not out.exists()


def test_output_folder_must_be_writable(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    for out in (blocker, blocker / "sub"):
        assert main(["simulate", "--duration", "0.1", "--no-html", "--out", str(out)]) == 2
        assert "--out" in capsys.readouterr().err
    assert blocker.read_text() == "not a folder"


def test_singular_goal_from_a_config_file(tmp_path, capsys):
    config = tmp_path / "parallel.toml"
    config.write_text("[robot]\nplatform_radius = 0.27\nplatform_half_angle_deg = 55.75\n"
                      "[scenario]\ngoal_rotation_deg = [0.0, 0.0, 0.0]\n")
    assert main(["simulate", "--config", str(config), "--out", str(tmp_path / "run")]) == 2
    assert "singular start" in capsys.readouterr().err  # parallel legs: the start (checked first) is singular too
