"""Eq. (13), (25)-(27), (29)-(32) of the 2006 paper against finite differences and a kinematic loop."""
import numpy as np
import pytest

from legvision.models.hexapod import forward_kinematics, inverse_kinematics, leg_lengths
from legvision.models.vision_kinematics import (
    adaptive_gain,
    interaction_matrices_M,
    interaction_matrices_N,
    inverse_differential_kinematics,
    leg_errors,
    leg_velocity_command,
    platform_twist_from_camera_twist,
    servo_twist,
    stack_rows,
)
from tests.models.helpers import random_reachable_poses


def camera_frame_state(cfg, X_WE):
    """Platform pose in C, leg lengths, u_C and A_C at X_WE."""
    X_CW = cfg.camera.X_CW
    q, u_W = inverse_kinematics(cfg.geometry, X_WE)
    return X_CW @ X_WE, q, X_CW.rotate(u_W), X_CW.apply(cfg.geometry.p_WA)


def moved(X_CE, tau_c, dt):
    """Platform pose in C after the camera moves with twist tau_c for dt (platform moves with -tau_c)."""
    w, v_O = platform_twist_from_camera_twist(tau_c)
    return X_CE.moved_by_spatial_twist(w, v_O, dt)


def legs_in_camera(cfg, X_CE):
    X_WE = cfg.camera.X_WC @ X_CE
    q, u_W = inverse_kinematics(cfg.geometry, X_WE)
    return q, cfg.camera.X_CW.rotate(u_W)


@pytest.fixture
def pose(cfg, rng):
    return random_reachable_poses(cfg.geometry, rng, 1)[0]


def test_D_inv_rows_are_the_derivative_of_leg_lengths(cfg, pose):
    """Eq. (12)-(13): q_dot = D_inv tau_c with D_inv from u_i and A_i only."""
    X_CE, q, u_C, p_CA = camera_frame_state(cfg, pose)
    D = inverse_differential_kinematics(u_C, p_CA)
    eps = 1e-6
    for k in range(6):
        tau = np.zeros(6)
        tau[k] = 1.0
        qp, _ = legs_in_camera(cfg, moved(X_CE, tau, eps))
        qm, _ = legs_in_camera(cfg, moved(X_CE, tau, -eps))
        assert np.allclose((qp - qm) / (2 * eps), D[:, k], atol=1e-7)


def test_M_is_the_derivative_of_u_and_has_rank_two(cfg, pose):
    """Eq. (25)-(27): u_i_dot = M_i^T tau_c; M_i^T is 3x6 of rank 2."""
    X_CE, q, u_C, p_CA = camera_frame_state(cfg, pose)
    M = interaction_matrices_M(u_C, p_CA, q)
    assert M.shape == (6, 3, 6)
    eps = 1e-6
    for k in range(6):
        tau = np.zeros(6)
        tau[k] = 1.0
        _, up = legs_in_camera(cfg, moved(X_CE, tau, eps))
        _, um = legs_in_camera(cfg, moved(X_CE, tau, -eps))
        assert np.allclose((up - um) / (2 * eps), M[:, :, k], atol=1e-7)
    for i in range(6):
        s = np.linalg.svd(M[i], compute_uv=False)
        assert s[1] > 1e-3 and s[2] < 1e-12


def test_N_is_the_derivative_of_the_error(cfg, pose):
    """Eq. (29): E_dot = N^T tau_c with N_i^T = -[u_di]x M_i^T."""
    goal = cfg.goal_pose()
    X_CE, q, u_C, p_CA = camera_frame_state(cfg, pose)
    _, _, u_d, _ = camera_frame_state(cfg, goal)
    N_T = stack_rows(interaction_matrices_N(interaction_matrices_M(u_C, p_CA, q), u_d))
    eps = 1e-6
    rnd = np.random.default_rng(0).normal(size=6)
    _, up = legs_in_camera(cfg, moved(X_CE, rnd, eps))
    _, um = legs_in_camera(cfg, moved(X_CE, rnd, -eps))
    dE = (leg_errors(up, u_d) - leg_errors(um, u_d)).reshape(-1) / (2 * eps)
    assert np.allclose(dE, N_T @ rnd, atol=1e-7)


def test_servo_law_drives_the_kinematic_loop_to_the_goal_at_rate_lambda(cfg):
    """Eq. (31)-(32) in a kinematic loop (ideal actuation, small steps): E^T E decays like exp(-2 lambda t)."""
    g = cfg.geometry
    goal = cfg.goal_pose()
    X_CW = cfg.camera.X_CW
    p_CA = X_CW.apply(g.p_WA)
    _, u_goal_W = inverse_kinematics(g, goal)
    u_d = X_CW.rotate(u_goal_W)
    X = g.home_pose()
    q = leg_lengths(g, X)
    lam, dt, steps = 1.0, 1e-3, 3000
    E_sq = []
    for _ in range(steps):
        _, u_W = inverse_kinematics(g, X)
        u_C = X_CW.rotate(u_W)
        E = leg_errors(u_C, u_d).reshape(-1)
        E_sq.append(E @ E)
        N_T = stack_rows(interaction_matrices_N(interaction_matrices_M(u_C, p_CA, q), u_d))
        q_dot = leg_velocity_command(inverse_differential_kinematics(u_C, p_CA), servo_twist(N_T, E, lam))
        q = q + dt * q_dot
        X = forward_kinematics(g, q, seed=X, check_stroke=False).X_WE
    t = np.arange(steps) * dt
    slope = np.polyfit(t[500:], np.log(E_sq[500:]), 1)[0]
    assert slope == pytest.approx(-2 * lam, rel=0.02)
    assert E_sq[-1] < E_sq[0] * np.exp(-2 * lam * 2.5)


def test_adaptive_gain_limits():
    assert adaptive_gain(0.0, 4.0, 1.0, 30.0) == pytest.approx(4.0)
    assert adaptive_gain(1e3, 4.0, 1.0, 30.0) == pytest.approx(1.0)
    h = 1e-7
    slope = (adaptive_gain(h, 4.0, 1.0, 30.0) - adaptive_gain(0.0, 4.0, 1.0, 30.0)) / h
    assert slope == pytest.approx(-30.0, rel=1e-4)


def test_servo_twist_refuses_too_few_legs(cfg):
    from legvision.models.errors import KinematicsError

    with pytest.raises(KinematicsError):
        servo_twist(np.random.default_rng(0).normal(size=(3, 6)), np.ones(3), 1.0)
