"""Calibration between cameras from the legs (analysis/inter_camera.py)."""
import numpy as np
import pytest

from legvision.analysis.inter_camera import (calibrate_cameras, camera_pose_errors, camera_pose_from_legs,
                                             crlb_cameras, measured_edges, multi_camera_configurations)
from legvision.models.camera import CameraModel, look_at
from legvision.models.errors import CalibrationError
from legvision.models.hexapod import table_de_stewart
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec


@pytest.fixture(scope="module")
def problem():
    cameras = [CameraModel(1024, 768, 1024.0, 1024.0, 511.5, 383.5, look_at(p, (0.0, 0.0, 0.2)))
               for p in ((1.0, 0.0, 0.35), (0.0, 1.0, 0.35))]
    return multi_camera_configurations(table_de_stewart(), cameras)


def test_absolute_orientation_recovers_a_known_pose():
    rng = np.random.default_rng(2)
    X = Pose(rotation_from_rotvec([0.3, -1.2, 0.4]), np.array([0.2, -0.5, 0.9]))
    p_Ck = rng.normal(size=(6, 3))
    p_C0 = X.apply(p_Ck)
    Y = camera_pose_from_legs(p_C0, p_Ck)
    np.testing.assert_allclose(Y.R, X.R, atol=1e-12)
    np.testing.assert_allclose(Y.p, X.p, atol=1e-12)
    # Two shared points and a few directions still fix it; one point and no direction does not.
    u_Ck = rng.normal(size=(4, 3))
    p_C0[2:] = p_Ck[2:] = np.nan
    Y = camera_pose_from_legs(p_C0, p_Ck, X.rotate(u_Ck), u_Ck)
    np.testing.assert_allclose(Y.R, X.R, atol=1e-12)
    p_C0[1] = np.nan
    with pytest.raises(CalibrationError, match="do not fix the rotation"):
        camera_pose_from_legs(p_C0, p_Ck)


def test_noise_free_legs_give_the_camera_poses_exactly(problem):
    est = calibrate_cameras(problem, problem.exact_edges, 0.0)
    np.testing.assert_allclose(est.p_C0A, problem.p_C0A_true, atol=1e-10)
    assert np.abs(camera_pose_errors(est.X_C0C, problem.X_C0C_true)).max() < 1e-10
    # The per-camera step alone already did: eq. (39) and the absolute orientation are exact without noise.
    assert np.abs(camera_pose_errors(est.initial_X_C0C, problem.X_C0C_true)).max() < 1e-10
    np.testing.assert_allclose(est.per_camera_p_CA[1], problem.cameras[1].X_CW.apply(problem.geometry.p_WA), atol=1e-10)


def test_joint_bundle_starts_from_a_wrong_pose_and_its_bound_beats_one_camera(problem):
    """From a perturbed start the bundle returns to the truth; two cameras bound A_i tighter than camera 0 alone."""
    from legvision.analysis.calibration import crlb_linear, rms_point_error_bound
    from legvision.analysis.inter_camera import _MultiCameraModel, _initial_directions, _levenberg_marquardt

    amplitude = np.deg2rad(0.05)
    truth = problem.X_C0C_true
    wrong = rotation_from_rotvec([0.02, -0.01, 0.015]) @ truth[1].R
    model = _MultiCameraModel(problem.exact_edges, problem.visible, problem.geometry.leg_radius, 1e-4, [np.eye(3), wrong])
    x = np.concatenate([problem.p_C0A_true.ravel() + 0.002, np.zeros(3), truth[1].p + 0.01])
    up = problem.cameras[0].X_CW.rotate([0.0, 0.0, 1.0])
    U = _initial_directions(problem.exact_edges, problem.visible, np.stack([np.eye(3), wrong]), up)
    x, U, _, cost, _, _ = _levenberg_marquardt(model, x, U, None, np.zeros(problem.n, bool), 100)
    assert cost < 1e-16
    assert np.abs(camera_pose_errors(model.poses(x), truth)).max() < 1e-9
    A_crlb, pose_crlb = crlb_cameras(problem, amplitude)
    assert rms_point_error_bound(A_crlb) < 0.5 * rms_point_error_bound(crlb_linear(problem.camera_problem(0), amplitude))
    assert pose_crlb.shape == (1, 6, 6) and np.all(np.linalg.eigvalsh(pose_crlb[0]) > 0)


def test_noisy_calibration_is_near_its_bound(problem):
    """A few noisy repetitions: errors of the order of the CRLB (the 20 % figure is in docs/multi_camera.md)."""
    amplitude = np.deg2rad(0.05)
    A_crlb, pose_crlb = crlb_cameras(problem, amplitude)
    rng = np.random.default_rng(0)
    est = calibrate_cameras(problem, measured_edges(problem, amplitude, rng), amplitude)
    err = camera_pose_errors(est.X_C0C, problem.X_C0C_true)[0]
    assert np.sum((est.p_C0A - problem.p_C0A_true) ** 2) < 25 * np.trace(A_crlb, axis1=1, axis2=2).sum()
    assert np.sum(err**2) < 25 * np.trace(pose_crlb[0])
    assert 0.3 < est.variance_factor < 3.0  # the residuals have the size the weights assume
