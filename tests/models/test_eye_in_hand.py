"""The camera on the platform (eq. 6-9): Jacobians against finite differences, and the servo's decay."""
import numpy as np
import pytest

from legvision.models.eye_in_hand import (
    eye_in_hand_error_interaction,
    eye_in_hand_interaction,
    eye_in_hand_inverse_jacobian,
    eye_in_hand_step,
    platform_camera_pose,
)
from legvision.models.hexapod import inverse_kinematics
from legvision.models.pose import Pose, small_motion
from legvision.models.so3 import rotation_from_rotvec


def _moved(X_WE: Pose, tau_e: np.ndarray, t: float) -> Pose:
    """The platform after moving for t with the twist tau_e = (v, omega) (in E, at E's origin)."""
    return Pose(X_WE.R @ rotation_from_rotvec(t * tau_e[3:]), X_WE.p + t * X_WE.R @ tau_e[:3])


def _legs_in_E(geometry, X_WE):
    q, u_W = inverse_kinematics(geometry, X_WE)
    return q, X_WE.inverse().rotate(u_W)


def test_jacobians_match_finite_differences(cfg, rng):
    g = cfg.geometry
    X = small_motion(cfg.goal_pose(), rng, shift=0.02, angle_deg=4.0)
    q, u_E = _legs_in_E(g, X)
    tau_e = rng.normal(size=6) * np.array([0.05] * 3 + [0.3] * 3)
    h = 1e-6
    (q_plus, u_plus), (q_minus, u_minus) = _legs_in_E(g, _moved(X, tau_e, h)), _legs_in_E(g, _moved(X, tau_e, -h))
    np.testing.assert_allclose(eye_in_hand_inverse_jacobian(u_E, g.p_EB) @ tau_e, (q_plus - q_minus) / (2 * h), atol=1e-8)
    M = eye_in_hand_interaction(u_E, g.p_EB, q)
    np.testing.assert_allclose(M @ tau_e, (u_plus - u_minus) / (2 * h), atol=1e-8)
    u_d = _legs_in_E(g, cfg.goal_pose())[1]
    N = eye_in_hand_error_interaction(M, u_d)
    e_dot = (np.cross(u_plus, u_d) - np.cross(u_minus, u_d)) / (2 * h)
    np.testing.assert_allclose(N @ tau_e, e_dot, atol=1e-8)


def test_servo_step_decays_the_error_at_lambda(cfg, rng):
    """A small step of the servo's own twist reduces every e_i by lambda dt (eq. 28 in E)."""
    g = cfg.geometry
    goal = cfg.goal_pose()
    X = small_motion(goal, rng, shift=0.01, angle_deg=1.0)
    q, u_E = _legs_in_E(g, X)
    u_d = _legs_in_E(g, goal)[1]
    q_dot, E, tau_e = eye_in_hand_step(u_E, u_d, q, g.p_EB, np.ones(6, dtype=bool), 2.0)
    dt = 1e-5
    q_next, u_next = _legs_in_E(g, _moved(X, tau_e, dt))
    E_next = np.cross(u_next, u_d)
    # N^+ with 18 rows: the decay holds for the least-squares part; E lies in N's range near the goal.
    assert np.linalg.norm(E_next) == pytest.approx(np.linalg.norm(E) * (1 - 2.0 * dt), rel=1e-4)
    np.testing.assert_allclose((q_next - q) / dt, q_dot, rtol=1e-3, atol=1e-8)


def test_platform_camera_looks_down_with_a_right_handed_frame():
    X_EC = platform_camera_pose([0.0, 0.0, 0.25])
    np.testing.assert_allclose(X_EC.R @ [0, 0, 1], [0, 0, -1])
    assert np.linalg.det(X_EC.R) == pytest.approx(1.0)


def test_default_platform_camera_is_on_the_platform_axis_and_sees_the_six_legs():
    # [platform_camera] defaults: on z_E above E, looking down. At the (level, centred) home pose its image plane
    # is parallel to the base plane, where projection is affine: the image of the centroid of the A_i (the base centre,
    # on the camera's optical axis) is the centroid of their images, the principal point.
    from legvision.models.camera import observe_legs
    from legvision.models.config import load_config
    from legvision.models.eye_in_hand import platform_camera_model

    cfg = load_config(None)
    g, X = cfg.geometry, cfg.geometry.home_pose()
    np.testing.assert_allclose(g.p_WA.mean(axis=0), 0.0, atol=1e-15)  # the base centre is the world origin
    np.testing.assert_allclose(X.p[:2], 0.0, atol=1e-15)
    X_EC = platform_camera_pose(cfg.platform_camera.offset)
    camera = platform_camera_model(cfg.camera, cfg.platform_camera.focal_px, X @ X_EC)
    pixels = camera.project(camera.X_CW.apply(g.p_WA))
    np.testing.assert_allclose(pixels.mean(axis=0), [camera.cx, camera.cy], atol=1e-9)
    assert observe_legs(g, camera, X, model_occlusions=False).visible.all()
