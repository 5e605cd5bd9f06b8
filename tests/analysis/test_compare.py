"""analysis.compare: the model-error draw, the sweep settings and the run statistics (no simulation)."""
import numpy as np
import pytest

from legvision.analysis.compare import (
    MODEL_PARTS,
    ErrorSetting,
    convergence_time,
    error_settings,
    parse_controllers,
    path_conditioning,
    perturbed_model,
    run_statistics,
)
from legvision.diagrams.closed_loop import scenario_poses
from legvision.diagrams.compare_loop import CONTROLLERS, DEFAULT_CONTROLLERS, true_model
from legvision.models.errors import ConfigError
from legvision.models.hexapod import inverse_jacobian_about, inverse_kinematics
from legvision.models.pose import Pose, pose_between


@pytest.mark.parametrize("name", CONTROLLERS)
def test_model_error_moves_each_point_of_the_controllers_model_by_its_size(cfg, name):
    exact, moved = true_model(cfg), perturbed_model(cfg, name, 2e-3, seed=3)
    for part in ("p_CA", "p_EB", "p_ET"):
        distance = np.linalg.norm(getattr(moved, part) - getattr(exact, part), axis=1)
        np.testing.assert_allclose(distance, 2e-3 if part in MODEL_PARTS[name] else 0.0, atol=1e-15)
    # Same directions for every size: 5 mm is 2.5 times 2 mm.
    bigger = perturbed_model(cfg, name, 5e-3, seed=3)
    part = MODEL_PARTS[name][0]
    np.testing.assert_allclose(getattr(bigger, part) - getattr(exact, part), 2.5 * (getattr(moved, part) - getattr(exact, part)))


def test_settings_and_controller_lists():
    assert error_settings([0.05], [2.0]) == [ErrorSetting(0, 0), ErrorSetting(0.05, 0), ErrorSetting(0, 2.0)]
    with pytest.raises(ConfigError, match="--noise-deg"):
        error_settings([-1.0], [])
    assert parse_controllers(None) == list(DEFAULT_CONTROLLERS)
    assert parse_controllers("pbvs,leg_servo,pbvs") == ["pbvs", "leg_servo"]
    with pytest.raises(ConfigError, match="unknown controller 'bogus'"):
        parse_controllers("leg_servo,bogus")


def test_statistics_of_a_known_decay():
    times = np.linspace(0.0, 10.0, 101)
    goal = Pose.identity()
    poses = [Pose(np.eye(3), [0.1 * np.exp(-t), 0.0, 0.0]) for t in times]  # 100 mm * exp(-t), no rotation
    q_dot = np.outer(np.exp(-times), [0.02, -0.05, 0, 0, 0, 0])
    stats, position_mm, _ = run_statistics(times, poses, goal, q_dot, np.zeros_like(times))
    np.testing.assert_allclose(position_mm, 100.0 * np.exp(-times), rtol=1e-12)
    assert stats["final_position_error_mm"] == pytest.approx(100.0 * np.exp(-10.0))
    assert stats["tail_max_position_error_mm"] == pytest.approx(100.0 * np.exp(-7.0))  # last 30 %: t >= 7
    assert stats["peak_leg_speed_m_s"] == pytest.approx(0.05)
    # Within 1 mm from t = ln(100) = 4.6 s on: the first sample after that.
    assert stats["convergence_time_s"] == pytest.approx(4.7)
    assert convergence_time(times, np.full(101, 2.0), np.zeros(101)) is None


def test_path_conditioning_of_the_robot_matches_eq5_in_the_base_frame(cfg):
    """D's conditioning does not depend on the frame the twist is written in: eq. (8) in E = eq. (5) in W."""
    start, goal = scenario_poses(cfg)
    worst = 1.0
    for f in np.linspace(0.0, 1.0, 21):
        X = pose_between(start, goal, f)
        _, u_W = inverse_kinematics(cfg.geometry, X)
        s = np.linalg.svd(inverse_jacobian_about(u_W, X.apply(cfg.geometry.p_EB), X.p), compute_uv=False)
        worst = min(worst, s[-1] / s[0])
    conditioning = path_conditioning(cfg)
    assert conditioning["robot_D"] == pytest.approx(worst, rel=1e-9)
    assert all(0.0 < v <= 1.0 for v in conditioning.values())
