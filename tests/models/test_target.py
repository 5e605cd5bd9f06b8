"""The target on the platform: configuration checks, visibility, the bearing noise and PnP."""
import numpy as np
import pytest

from legvision.models.errors import ConfigError, KinematicsError, VisibilityError
from legvision.models.pose import small_motion
from legvision.models.so3 import angle_between
from legvision.models.target import MIN_TARGET_POINTS, check_target_visible, observe_target, target_points, target_pose


def test_target_points_need_four_finite_non_collinear_triples(cfg):
    assert target_points(cfg.target.points).shape == (6, 3)
    with pytest.raises(ConfigError, match="at least 4"):
        target_points([0.0, 0.0, 0.1] * 3)
    with pytest.raises(ConfigError, match="triples"):
        target_points([0.0] * 13)
    with pytest.raises(ConfigError, match="collinear"):
        target_points(np.outer(np.arange(4.0), [0.0, 0.0, 0.01]).reshape(-1))


def _assert_pnp_recovers(cfg, X_WE, p_ET, atol):
    """PnP on the exact pixels of p_ET (all visible) gives X_CE = X_CW X_WE."""
    pixels, visible = observe_target(cfg.camera, X_WE, p_ET)
    assert visible.all()
    X_CE = target_pose(pixels, p_ET, cfg.camera)
    truth = cfg.camera.X_CW @ X_WE
    np.testing.assert_allclose(X_CE.R, truth.R, atol=atol)
    np.testing.assert_allclose(X_CE.p, truth.p, atol=atol)
    return pixels


def test_pnp_recovers_the_pose_from_exact_pixels(cfg, rng):
    p_ET = target_points(cfg.target.points)
    for _ in range(3):
        _assert_pnp_recovers(cfg, small_motion(cfg.goal_pose(), rng, shift=0.03, angle_deg=5.0), p_ET, 1e-9)


def test_four_target_points_are_enough_and_three_are_not(cfg):
    """MIN_TARGET_POINTS = 4 (docs: "PnP needs at least 4 target points"): four points are accepted and give the pose
    from exact pixels, three are refused before OpenCV sees them."""
    assert MIN_TARGET_POINTS == 4
    four = target_points(cfg.target.points)[:4]
    assert target_points(four.ravel()).shape == (4, 3)
    with pytest.raises(ConfigError, match="at least 4 target points, got 3"):
        target_points(four[:3].ravel())
    pixels = _assert_pnp_recovers(cfg, cfg.goal_pose(), four, 1e-8)
    with pytest.raises(KinematicsError, match="PnP needs at least 4 points, got 3"):
        target_pose(pixels[:3], four[:3], cfg.camera)


def test_bearing_noise_stays_within_the_amplitude(cfg, rng):
    p_ET = target_points(cfg.target.points)
    X_WE = cfg.goal_pose()
    exact, _ = observe_target(cfg.camera, X_WE, p_ET)
    noisy, _ = observe_target(cfg.camera, X_WE, p_ET, np.deg2rad(0.1), rng)
    Kinv = np.linalg.inv(cfg.camera.K)
    def rays(px):
        r = np.c_[px, np.ones(len(px))] @ Kinv.T
        return r / np.linalg.norm(r, axis=1, keepdims=True)

    angles = np.rad2deg(angle_between(rays(exact), rays(noisy)))
    assert np.all(angles <= 0.1 + 1e-9) and np.all(angles > 0)


def test_a_target_behind_the_camera_is_reported(cfg):
    behind = np.array([[5.0, 0.0, 0.0], [5.0, 0.1, 0.0], [5.0, 0.0, 0.1], [5.0, 0.1, 0.1]])
    with pytest.raises(VisibilityError, match=r"cannot see target points \[0, 1, 2, 3\] at the goal"):
        check_target_visible(cfg.camera, cfg.goal_pose(), behind, "goal")
