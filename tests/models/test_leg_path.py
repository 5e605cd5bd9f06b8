"""Paths and desired leg directions (models.leg_path): SE(3) exp/log, the timed geodesics against finite
differences, du_d/dt, and the refusal of paths that leave the workspace."""
import numpy as np
import pytest

from legvision.models.errors import KinematicsError
from legvision.models.hexapod import inverse_kinematics
from legvision.models.leg_path import (
    PosePath,
    check_path,
    desired_directions_and_rates,
    path_from_offsets,
    se3_exp,
    se3_log,
)
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec, rotvec_from_rotation
from tests.models.helpers import random_reachable_poses


def test_se3_log_inverts_exp_and_exp_is_a_constant_body_twist(rng):
    for _ in range(5):
        xi = np.r_[rng.normal(size=3) * 0.1, rng.normal(size=3) * 0.8]
        assert np.allclose(se3_log(se3_exp(xi)), xi, atol=1e-12)
        # d/ds exp(s xi) = exp(s xi) xi^: the origin moves with R(s) rho.
        s, h = 0.37, 1e-6
        dp = (se3_exp((s + h) * xi).p - se3_exp((s - h) * xi).p) / (2 * h)
        assert np.allclose(dp, se3_exp(s * xi).R @ xi[:3], atol=1e-8)


@pytest.fixture
def path(cfg, rng):
    start, via, goal = random_reachable_poses(cfg.geometry, rng, 3)
    return PosePath((start, via, goal), (0.0, 1.5, 4.0))


def test_path_passes_its_poses_at_their_times_and_stops_there(path):
    for X, t in zip(path.poses, path.times):
        Y, w, v = path.state(t)
        assert np.allclose(Y.R, X.R, atol=1e-12) and np.allclose(Y.p, X.p, atol=1e-12)
        assert np.allclose(w, 0.0) and np.allclose(v, 0.0)


def test_path_velocity_is_the_derivative_of_its_pose(path):
    h = 1e-6
    for t in (0.4, 1.2, 2.0, 3.7):
        X, w, v = path.state(t)
        Xp, Xm = path.state(t + h)[0], path.state(t - h)[0]
        assert np.allclose((Xp.p - Xm.p) / (2 * h), v, atol=1e-7)
        assert np.allclose(rotvec_from_rotation(Xp.R @ Xm.R.T) / (2 * h), w, atol=1e-7)


def test_desired_direction_rates_are_the_derivative_of_the_directions(cfg, path):
    g, cam, h = cfg.geometry, cfg.camera, 1e-6
    for t in (0.7, 2.9):
        u, u_dot = desired_directions_and_rates(g, cam, *path.state(t))
        up = cam.X_CW.rotate(inverse_kinematics(g, path.state(t + h)[0])[1])
        um = cam.X_CW.rotate(inverse_kinematics(g, path.state(t - h)[0])[1])
        assert np.allclose(u, cam.X_CW.rotate(inverse_kinematics(g, path.state(t)[0])[1]), atol=1e-12)
        assert np.allclose((up - um) / (2 * h), u_dot, atol=1e-7)


def test_offsets_split_the_duration_by_length_and_reach_the_goal(cfg):
    start = cfg.geometry.home_pose()
    p = path_from_offsets(start, [[0, 0, 0.05, 0, 0, 0], [0, 0, 0.10, 0, 0, 0]], duration=6.0)
    assert p.times == pytest.approx((0.0, 3.0, 6.0))
    goal = start @ Pose(np.eye(3), [0, 0, 0.10])
    assert np.allclose(p.state(7.0)[0].p, goal.p)


def test_check_path_accepts_the_default_geodesic_and_refuses_one_leaving_the_stroke(cfg):
    g = cfg.geometry
    start = g.home_pose()
    p_CA = cfg.p_CA_true
    ok = path_from_offsets(start, [[0, 0, 0.10, 15, 0, 0]], duration=5.0)
    report = check_path(g, cfg.camera, ok, range(6), p_CA, 1e-3)
    assert report.min_stroke_margin_m == pytest.approx(0.0, abs=1e-9)  # the start is at q_min
    # Through a via-point 18 cm up: every leg would exceed q_max = 0.485 m on the way.
    high = path_from_offsets(start, [[0, 0, 0.18, 0, 0, 0], [0, 0, 0.10, 15, 0, 0]], duration=5.0)
    with pytest.raises(KinematicsError, match=r"leaves the workspace at t = .* s \(pose .*\): leg \d would need 0\.4[89]"):
        check_path(g, cfg.camera, high, range(6), p_CA, 1e-3)
    with pytest.raises(KinematicsError, match="near a singularity"):
        check_path(g, cfg.camera, ok, range(6), p_CA, 0.9)
