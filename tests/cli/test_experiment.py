"""`legvision simulate --scenario experiment` (Section VI-E) end to end, `study friction` on a tiny grid, bad input."""
import json
import subprocess
import sys

import numpy as np
import pytest

from legvision.analysis import friction_study
from legvision.cli.main import main
from legvision.models.config import load_config, rear_legs, scenario_overrides
from legvision.models.hexapod import inverse_kinematics


def test_the_experiment_preset_runs_end_to_end(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "--scenario", "experiment", "--duration", "1.0", "--noise-deg", "0", "--no-html",
                 "--quiet", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["scenario"] == "experiment" and summary["camera_rate_hz"] == 15.0
    assert summary["position_loop"] == "analog" and summary["setpoint_rate_hz"] == 50.0
    assert summary["adaptive_gain"] is True and summary["coulomb_friction_n"] > 0
    assert "convergence_time_s" in summary and summary["convergence_time_s"] is None  # 1 s is too short to settle
    assert summary["samples"] == 16 and summary["final_position_error_mm"] > 1.0
    assert (out / "leg_direction_errors.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"  # Fig. 12
    with np.load(out / "signals.npz") as signals:  # the setpoints moved only by the 50 Hz steps of the drive
        assert signals["leg_setpoints"].shape == (16, 6)


def test_the_experiment_goal_stretches_the_two_rear_legs():
    """Fig. 11: from all legs retracted to the two legs farthest from the camera stretched out. The default camera
    looks from +x, so those are the two legs whose base joints have the most negative x."""
    cfg = load_config()
    rear = rear_legs(cfg.geometry, cfg.camera)
    assert set(rear) == set(np.argsort(cfg.geometry.p_WA[:, 0])[:2].tolist())
    experiment = cfg.with_overrides(scenario_overrides(cfg, "experiment"))
    q_goal, _ = inverse_kinematics(cfg.geometry, experiment.goal_pose())  # the forward kinematics, round trip
    expected = np.full(6, cfg.geometry.stroke_min)
    expected[list(rear)] = cfg.geometry.stroke_max - 0.02
    np.testing.assert_allclose(q_goal, expected, atol=1e-9)
    q_start, _ = inverse_kinematics(cfg.geometry, experiment.start_pose())
    np.testing.assert_allclose(q_start, cfg.geometry.stroke_min, atol=1e-9)


@pytest.mark.parametrize("command,key", [(["simulate", "--scenario", "experiment"], "friction.coulomb_n"),
                                         (["simulate"], "friction.viscous_ns_per_m"),
                                         (["study", "friction"], "friction.coulomb_n")])
def test_negative_friction_is_refused_with_one_line(command, key, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "legvision.cli.main", *command, "--set", f"{key}=-1",
                           "--out", str(tmp_path / "o")], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and key in lines[0] and "non-negative" in lines[0], proc.stderr
    assert not (tmp_path / "o").exists()


def test_friction_study_on_a_tiny_grid_compares_and_resumes(tmp_path):
    cfg = friction_study.experiment_config(load_config()).with_overrides([("noise", "amplitude_deg", 0.0)])
    result = friction_study.run_study(cfg, seeds=1, seed=0, duration=0.5, cells_dir=tmp_path)
    assert [(r["friction"], r["schedule"]) for r in result["rows"]] == [
        (f, s) for f in friction_study.FRICTIONS for s in friction_study.SCHEDULES]
    rows = {(r["friction"], r["schedule"]): r for r in result["rows"]}
    # Without noise, friction, constant gains: lambda_0 (high) removes more of the error than lambda_inf (low).
    assert (rows["none", "constant-high"]["final_position_error_mm"]
            < rows["none", "constant-low"]["final_position_error_mm"])
    assert set(result["comparison"]) >= {"adaptive_vs_constant-low", "adaptive_vs_constant-high"}
    text = friction_study.markdown(result)
    assert text.count("\n| ") == 2 + len(result["rows"])
    stamps = {p.name: p.stat().st_mtime_ns for p in tmp_path.iterdir()}
    again = friction_study.run_study(cfg, seeds=1, seed=0, duration=0.5, cells_dir=tmp_path)
    assert again["rows"] == json.loads(json.dumps(result["rows"]))
    assert {p.name: p.stat().st_mtime_ns for p in tmp_path.iterdir()} == stamps


def test_study_friction_refuses_zero_seeds(tmp_path, capsys):
    code = main(["study", "friction", "--seeds", "0", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "--seeds" in err and len(err.strip().splitlines()) == 1
