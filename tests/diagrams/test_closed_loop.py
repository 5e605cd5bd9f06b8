"""The closed loop on the multibody plant: short (2 s) runs of the Section VI-B scenario."""
import numpy as np
import pytest

from legvision.diagrams.closed_loop import (check_scenario, fitted_log_slope, scenario_poses, simulate_closed_loop,
                                            tail_errors, transient_log_slope)
from legvision.models.config import load_config, merge_and_validate
from legvision.models.errors import ConfigError, KinematicsError
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rpy


@pytest.fixture(scope="module")
def cfg():
    return load_config(None)


@pytest.fixture(scope="module")
def default_run(cfg):
    return simulate_closed_loop(cfg.with_overrides(["scenario.duration=2.0"]))


def test_noise_free_run_decays_at_minus_two_lambda_and_decouples(default_run):
    r, s = default_run, default_run.summary
    assert r.times[0] == 0.0 and r.times[-1] == pytest.approx(2.0) and len(r.times) == 101
    # E^T E = sum of e_i^T e_i, and it decays as exp(-2 lambda t) (eq. 28) within 5 %.
    np.testing.assert_allclose(r.E_sq, r.leg_error_sq.sum(axis=1))
    slope = np.polyfit(r.times, np.log(r.E_sq), 1)[0]
    assert slope == pytest.approx(-2.0, rel=0.05) and s["fitted_decay_rate"] == pytest.approx(slope)
    # Each leg at the same rate (Fig. 7's decoupling).
    for i in range(6):
        assert np.polyfit(r.times, np.log(r.leg_error_sq[:, i]), 1)[0] == pytest.approx(-2.0, rel=0.1)
    assert r.E_sq[-1] < r.E_sq[0] * np.exp(-3.6)


def test_run_keeps_the_loops_closed_and_legs_in_stroke(cfg, default_run):
    s = default_run.summary
    assert s["constraint_violation_max_m"] < 1e-6
    assert s["stroke_ok"] and cfg.geometry.stroke_min - 1e-6 <= s["leg_length_range_m"][0]
    assert s["safe_stop_samples"] == 0 and s["min_valid_legs"] == 6
    # The platform moves towards the goal: the error shrinks in position and orientation.
    start_error = 1e3 * np.linalg.norm(default_run.start.p - default_run.goal.p)
    assert s["final_position_error_mm"] < 0.25 * start_error  # about exp(-lambda t) = 0.14 after 2 s


def test_joint_velocities_are_smooth(default_run):
    q_dot = default_run.leg_velocity_command[1:]  # from the first command on
    jumps = np.abs(np.diff(q_dot, axis=0)).max(axis=0)
    assert np.all(jumps < 0.05 * np.abs(q_dot).max(axis=0))  # no chatter: small sample-to-sample changes
    # Each leg velocity keeps its sign (exponential convergence, no oscillation).
    assert np.all(np.abs(np.diff(np.sign(q_dot[q_dot.shape[0] // 10:]), axis=0)).max(axis=0) == 0)


def test_summary_has_the_documented_keys(default_run):
    keys = {"final_position_error_mm", "final_orientation_error_deg", "final_error_norm_sq", "fitted_decay_rate",
            "gain", "noise_deg", "duration_s", "wall_time_s", "real_time_factor", "constraint_violation_max_m",
            "stroke_ok", "tail_mean_position_error_mm", "tail_mean_orientation_error_deg", "tail_max_position_error_mm",
            "tail_max_orientation_error_deg"}
    assert keys <= set(default_run.summary)
    for name in ("leg_edges", "leg_edges_pixels", "leg_directions", "camera_twist", "constraint_violation"):
        assert len(default_run.signals[name]) == len(default_run.times)


def test_tail_errors_average_only_the_last_thirty_percent():
    # Sample k at t = k s (k = 0..10) sits k mm from the goal along x, turned k/10 deg about z: the tail is t >= 7 s.
    goal = Pose(np.eye(3), np.array([0.1, 0.2, 0.3]))
    times = np.arange(11.0)
    poses = [Pose(rotation_from_rpy(np.deg2rad([0.0, 0.0, k / 10])), goal.p + [1e-3 * k, 0.0, 0.0]) for k in range(11)]
    tail = tail_errors(times, poses, goal)
    assert tail["tail_start_s"] == 7.0
    assert tail["tail_mean_position_error_mm"] == pytest.approx(8.5) and tail["tail_max_position_error_mm"] == pytest.approx(10.0)
    assert tail["tail_mean_orientation_error_deg"] == pytest.approx(0.85)
    assert tail["tail_max_orientation_error_deg"] == pytest.approx(1.0)


def test_sensorless_three_legs_and_noisy_variants_converge(cfg):
    variant = cfg.with_overrides(["controller.legs=[0, 2, 4]", "controller.use_joint_sensors=false",
                                  "noise.amplitude_deg=0.01", "noise.seed=5"])
    r = simulate_closed_loop(variant.with_overrides(["scenario.duration=1.5"]))
    assert np.all(r.leg_error_sq[:, [1, 3, 5]] == 0)
    assert r.E_sq[-1] < 0.2 * r.E_sq[0]
    again = simulate_closed_loop(variant.with_overrides(["scenario.duration=0.2"]))
    np.testing.assert_array_equal(again.signals["leg_edges"], r.signals["leg_edges"][: len(again.times)])


def test_fitted_log_slope_recovers_a_known_rate():
    t = np.linspace(0, 3, 50)
    assert fitted_log_slope(t, 4.0 * np.exp(-1.7 * t)) == pytest.approx(-1.7)
    assert fitted_log_slope(t, np.zeros_like(t)) is None
    t = np.linspace(0, 10, 500)
    with_floor = np.exp(-2.0 * t) + 1e-4  # a decay that meets a noise floor after ~4.6 s
    assert transient_log_slope(t, with_floor) == pytest.approx(-2.0, rel=0.05)
    assert fitted_log_slope(t, with_floor) > -1.5


def test_bad_scenarios_raise_a_clear_error(cfg):
    start, goal = scenario_poses(cfg)
    p_CA = cfg.camera.X_CW.apply(cfg.geometry.p_WA)
    with pytest.raises(KinematicsError, match="outside the workspace"):
        check_scenario(cfg, start, start @ type(start)(np.eye(3), [0, 0, 0.3]), range(6), p_CA)
    with pytest.raises(ConfigError, match="at least three"):
        simulate_closed_loop(cfg.with_overrides(["controller.legs=[0, 1]"]))
    # All legs parallel (B_i right above A_i): translation along them is invisible to N^T; the start
    # (all legs at q_min) is checked first and is parallel too.
    parallel = merge_and_validate({"robot": {"platform_radius": 0.27, "platform_half_angle_deg": 55.75},
                                   "scenario": {"goal_rotation_deg": [0.0, 0.0, 0.0]}})
    with pytest.raises(KinematicsError, match="singular start"):
        simulate_closed_loop(parallel.with_overrides(["scenario.duration=0.1"]))


def test_rendered_camera_feeds_the_same_loop(cfg):
    """--camera rendered: the VTK camera + edge tracker in place of LegCamera, 0.2 s (3 frames)."""
    pytest.importorskip("legvision.diagrams.rendered_camera")
    r = simulate_closed_loop(cfg.with_overrides(["scenario.duration=0.2"]), camera="rendered")
    assert r.summary["camera_rate_hz"] == cfg.camera_settings.rendered_rate_hz
    assert r.summary["min_valid_legs"] >= 3 and r.summary["safe_stop_samples"] == 0
    assert r.E_sq[-1] < r.E_sq[0]


def test_sampled_decay_rate_matches_the_discrete_time_prediction():
    """The command is held for T = 1/rate: e_(k+1) = (1 - lambda T) e_k, so log E^T E falls by
    2 ln(1 - lambda T) per sample; at 10 Hz and lambda = 1 that is -2.107/s instead of -2."""
    cfg10 = merge_and_validate({"camera": {"rate_hz": 10.0}, "scenario": {"duration": 3.0}})
    r = simulate_closed_loop(cfg10)
    T = 0.1
    late = r.times >= 1.5  # near the goal, where eq. (29) is linear in the twist
    slope = np.polyfit(r.times[late], np.log(r.E_sq[late]), 1)[0]
    assert slope == pytest.approx(2 * np.log(1 - T) / T, rel=0.01)
    assert abs(slope + 2.0) > 0.08  # distinguishable from the continuous-time -2 lambda
