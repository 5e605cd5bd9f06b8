"""The constrained servo and the trajectories in the Drake closed loop (docs/constrained_servo.md)."""
import numpy as np
import pytest

from legvision.diagrams.closed_loop import check_scenario, scenario_poses, simulate_closed_loop
from legvision.models.config import load_config
from legvision.models.errors import KinematicsError


def test_qp_law_holds_the_legs_inside_the_band_against_a_goal_at_the_stop():
    """Goal leg 3 at 0.2 mm from q_max, margin 2 mm: the run pushes against the band; the legs never cross it
    (up to the PD tracking of the drive, microns), and the law ends blocked with a zero command, no NaN."""
    cfg = load_config(overrides=["scenario.start_translation=[0, 0, 0.005]", "scenario.goal_translation=[0, 0, 0.1105]",
                                 "scenario.duration=6",
                                 "controller.law=qp", "controller.gain=2"])
    result = simulate_closed_loop(cfg)
    s = result.summary
    g = cfg.geometry
    assert np.all(np.isfinite(result.leg_lengths))
    assert result.leg_lengths.max() <= g.stroke_max - cfg.controller.stroke_margin + 2e-5
    assert s["time_at_stroke_limit_s"] == 0.0 and s["min_stroke_margin_mm"] < 2.1
    assert s["final_servo_status"] == "blocked_by_constraints"
    assert np.allclose(result.leg_velocity_command[-5:], 0.0)
    assert s["max_actual_leg_speed_m_s"] <= cfg.robot.max_leg_speed + 1e-3


def test_qp_law_is_the_classic_one_away_from_the_constraints():
    """Default goal, speed limit out of reach: identical commands to solver tolerance, same decay rate -2 lambda."""
    runs = {}
    for law in ("classic", "qp"):
        cfg = load_config(overrides=[f"controller.law={law}", "scenario.duration=3", "controller.gain=0.5",
                                     "scenario.start_translation=[0, 0, 0.01]"])
        runs[law] = simulate_closed_loop(cfg)
    assert runs["qp"].summary["qp_active_constraint_samples"] == 0
    np.testing.assert_allclose(runs["qp"].leg_velocity_command, runs["classic"].leg_velocity_command, atol=1e-7)
    assert runs["qp"].summary["fitted_decay_rate"] == pytest.approx(-1.0, rel=0.02)


def test_a_path_leaving_the_workspace_is_refused_before_the_run():
    cfg = load_config(overrides=["trajectory.path=geodesic", "trajectory.via_points=[[0, 0, 0.18, 0, 0, 0]]"])
    start, goal = scenario_poses(cfg)
    with pytest.raises(KinematicsError, match=r"leaves the workspace at t = .*: leg \d would need"):
        check_scenario(cfg, start, goal, cfg.controller.legs, cfg.p_CA_true)


def test_trajectory_run_tracks_the_moving_target_better_with_feed_forward():
    errors = {}
    for ff in ("true", "false"):
        cfg = load_config(overrides=["trajectory.path=geodesic", "trajectory.duration=3", "scenario.duration=4",
                                     f"trajectory.feed_forward={ff}", "scenario.start_translation=[0, 0, 0.01]"])
        errors[ff] = simulate_closed_loop(cfg).summary["tracking_rms_position_error_mm"]
    assert errors["true"] < 0.3 * errors["false"]


CONFIGS = __import__("pathlib").Path(__file__).resolve().parents[2] / "examples" / "configs"


@pytest.mark.parametrize("name", ["stroke_limit", "workspace_limit", "trajectory"])
def test_shipped_scenarios_pass_the_check(name):
    cfg = load_config(CONFIGS / f"{name}.toml")
    start, goal = scenario_poses(cfg)
    assert check_scenario(cfg, start, goal, cfg.controller.legs, cfg.p_CA_true) > 0


def test_the_near_singular_path_is_refused_naming_time_and_pose():
    cfg = load_config(CONFIGS / "near_singular_path.toml")
    start, goal = scenario_poses(cfg)
    with pytest.raises(KinematicsError, match=r"near a singularity at t = .* s \(pose .* mm, .* deg\): N\^T of legs \[0, 2, 4\]"):
        check_scenario(cfg, start, goal, cfg.controller.legs, cfg.p_CA_true)
