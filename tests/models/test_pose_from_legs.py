"""Pose from the observed legs and the encoders (eq. 11 read backwards), and the joint targets (eq. 2)."""
import numpy as np
import pytest

from legvision.models.errors import KinematicsError
from legvision.models.hexapod import inverse_kinematics
from legvision.models.pose import Pose, small_motion
from legvision.models.pose_from_legs import fit_rigid_transform, joint_targets, platform_pose_from_legs
from legvision.models.so3 import rotation_from_rotvec


def test_rigid_fit_recovers_a_random_pose(rng):
    X = Pose(rotation_from_rotvec(rng.normal(size=3)), rng.normal(size=3))
    p_E = rng.normal(size=(6, 3))
    fit = fit_rigid_transform(p_E, X.apply(p_E))
    np.testing.assert_allclose(fit.R, X.R, atol=1e-12)
    np.testing.assert_allclose(fit.p, X.p, atol=1e-12)
    assert np.linalg.det(fit.R) == pytest.approx(1.0)


def test_rigid_fit_refuses_collinear_points():
    line = np.outer(np.arange(4.0), [1.0, 2.0, 3.0])
    with pytest.raises(KinematicsError, match="collinear"):
        fit_rigid_transform(line, line)


def test_pose_from_legs_and_joint_targets_are_exact_with_the_true_model(cfg, rng):
    g = cfg.geometry
    X_WE = small_motion(cfg.goal_pose(), rng, shift=0.02, angle_deg=3.0)
    q, u_W = inverse_kinematics(g, X_WE)
    X_CE_true = cfg.camera.X_CW @ X_WE
    valid = np.array([True, False, True, True, False, True])  # four legs are enough
    X_CE = platform_pose_from_legs(cfg.camera.X_CW.rotate(u_W), q, cfg.p_CA_true, g.p_EB, valid)
    np.testing.assert_allclose(X_CE.R, X_CE_true.R, atol=1e-12)
    np.testing.assert_allclose(X_CE.p, X_CE_true.p, atol=1e-12)
    np.testing.assert_allclose(joint_targets(X_CE, cfg.p_CA_true, g.p_EB), q, atol=1e-12)


def test_a_wrong_model_gives_joint_targets_off_by_about_the_model_error(cfg, rng):
    """The Section I-1 argument: the joint targets of the goal seen through a wrong model are not the goal's."""
    g = cfg.geometry
    q, u_W = inverse_kinematics(g, cfg.goal_pose())
    dA, dB = rng.normal(size=(2, 6, 3))
    error = 2e-3
    p_CA = cfg.p_CA_true + error * dA / np.linalg.norm(dA, axis=1, keepdims=True)
    p_EB = g.p_EB + error * dB / np.linalg.norm(dB, axis=1, keepdims=True)
    X_CE = platform_pose_from_legs(cfg.camera.X_CW.rotate(u_W), q, p_CA, p_EB)
    offset = np.abs(joint_targets(X_CE, p_CA, p_EB) - q).max()
    assert 1e-4 < offset < 2 * 2 * error
