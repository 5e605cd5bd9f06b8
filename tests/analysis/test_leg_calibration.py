"""The four steps of Table I (2005 paper), each against a known answer, then the whole simulated experiments."""
from dataclasses import replace

import numpy as np
import pytest

from legvision.analysis import leg_calibration as lc
from legvision.analysis.mechanism_experiment import run_hexaglide, run_i4
from legvision.models.errors import CalibrationError
from legvision.models.mechanism import hexaglide_like, in_intrinsic_frames, perturbed, rigid_platform_points
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec, unit


def _random_pose(rng, scale=1.0):
    return Pose(rotation_from_rotvec(rng.uniform(-1, 1, 3)), rng.uniform(-scale, scale, 3))


def test_eq4_joint_centre_from_lines_through_it():
    rng = np.random.default_rng(0)
    A = np.array([0.3, -0.2, 1.5])
    u = unit(rng.normal(size=(5, 3)))
    M = A + rng.uniform(-1, 1, (5, 1)) * u  # any point of each line
    est, res = lc.joint_centre(u, M)
    np.testing.assert_allclose(est, A, atol=1e-12)
    np.testing.assert_allclose(res, 0.0, atol=1e-12)
    # two lines 2 mm apart along their common perpendicular: A is midway, 1 mm from each
    off = unit(np.cross(u[0], u[1]))
    _, res2 = lc.joint_centre(u[:2], np.stack([M[0] + 0.002 * off, M[1]]))
    np.testing.assert_allclose(res2, 0.001, atol=1e-9)
    with pytest.raises(CalibrationError, match="N_I >= 2"):
        lc.joint_centre(u[:1], M[:1])


def test_eq5_revolute_axis_and_eq6_actuator_axis():
    rng = np.random.default_rng(1)
    v = unit(rng.normal(size=3))
    u = unit(np.cross(v, rng.normal(size=(4, 3))))
    est = lc.revolute_axis(u)
    assert abs(abs(est @ v) - 1.0) < 1e-12
    w = unit(rng.normal(size=3))
    A_m = rng.normal(size=3)
    np.testing.assert_allclose(lc.actuator_axis(A_m, A_m - 0.07 * w, 0.2, 0.13), w, atol=1e-12)
    with pytest.raises(CalibrationError):
        lc.actuator_axis(A_m, A_m, 0.2, 0.2)


def _truth_and_prior(seed=3):
    rng = np.random.default_rng(seed)
    design, p_EB = hexaglide_like()
    design = replace(design, revolute_axis_B=np.where(np.arange(6)[:, None] < 2, unit(np.array([0.0, 1.0, 0.2])), np.nan))
    truth, t_EB = perturbed(design, p_EB, rng)
    true_B, true_EB, X_oB, X_oE = in_intrinsic_frames(truth, t_EB)
    prior_B, prior_EB, _, _ = in_intrinsic_frames(design, p_EB)
    return rng, (true_B, true_EB, X_oB, X_oE), prior_B, prior_EB


def _camera_data(rng, truth, legs_per_location, n_poses=6):
    """Exact step-1 results and pose sets in random camera frames, built from the truth directly."""
    mech, p_EB, X_oB, X_oE = truth
    locs, views, X_CBs, X_CEs = [], [], [], []
    for legs in legs_per_location:
        X_CB = _random_pose(rng, 2.0)
        idx = list(legs)
        v = np.where(np.isfinite(mech.revolute_axis_B[idx]), X_CB.rotate(np.nan_to_num(mech.revolute_axis_B[idx])), np.nan)
        locs.append(lc.LocationStep1(legs, X_CB.apply(mech.p_BA0[idx]), X_CB.rotate(mech.w_B[idx]), v))
        q, u, X_CE = [], [], []
        for _ in range(n_poses):
            X_design = Pose(rotation_from_rotvec(rng.uniform(-0.1, 0.1, 3)), [0, 0, 0.5] + rng.uniform(-0.04, 0.04, 3))
            X_BE = X_oB.inverse() @ X_design @ X_oE
            B = rigid_platform_points(p_EB, X_BE)
            qk = mech.actuator_positions(B)
            q.append(qk)
            u.append(X_CB.rotate(mech.leg_directions(qk, B))[idx])
            X_CE.append(X_CB @ X_BE)
        views.append(lc.PoseSetViews(legs, np.array(q), np.array(u)))
        X_CBs.append(X_CB)
        X_CEs.append(X_CE)
    return locs, views, X_CBs, X_CEs


PLAN = [(0, 1, 2, 3, 4), (1, 2, 3, 4, 5)]


def test_step2_recovers_the_base_frame_parameters_from_scalar_products():
    rng, truth, prior_B, _ = _truth_and_prior()
    true_B = truth[0]
    locs, _, _, _ = _camera_data(rng, truth, PLAN)
    est = lc.step2_base_frame(locs, prior_B)
    assert np.max(np.abs(prior_B.p_BA0 - true_B.p_BA0)) > 1e-3  # the start is really off
    np.testing.assert_allclose(est.p_BA0, true_B.p_BA0, atol=1e-9)
    np.testing.assert_allclose(est.w_B, true_B.w_B, atol=1e-9)
    np.testing.assert_allclose(est.revolute_axis_B[:2], true_B.revolute_axis_B[:2], atol=1e-9)
    assert np.all(np.isnan(est.revolute_axis_B[2:]))


def test_step3_recovers_the_lengths_without_step2():
    rng, truth, prior_B, _ = _truth_and_prior()
    true_B = truth[0]
    locs, views, _, _ = _camera_data(rng, truth, PLAN)
    L = lc.step3_lengths(locs, views, prior_B.lengths)
    assert np.max(np.abs(prior_B.lengths - true_B.lengths)) > 1e-3
    np.testing.assert_allclose(L, true_B.lengths, atol=1e-9)


def test_step4_recovers_the_platform_joints_and_eq20_eq22_the_camera_transforms():
    rng, truth, prior_B, prior_EB = _truth_and_prior()
    true_B, true_EB = truth[:2]
    locs, views, X_CBs, X_CEs = _camera_data(rng, truth, PLAN)
    p_EB = lc.step4_platform_points(locs, views, true_B.lengths, prior_EB)
    np.testing.assert_allclose(p_EB, true_EB, atol=1e-9)
    for loc, pv, X_CB, X_CE in zip(locs, views, X_CBs, X_CEs):
        est_CB = lc.camera_to_base(loc, pv, true_B)
        np.testing.assert_allclose(est_CB.R, X_CB.R, atol=1e-9)
        np.testing.assert_allclose(est_CB.p, X_CB.p, atol=1e-9)
        for est, true in zip(lc.camera_to_end_effector(loc, pv, true_B.lengths, p_EB), X_CE):
            np.testing.assert_allclose(est.R, true.R, atol=1e-9)
            np.testing.assert_allclose(est.p, true.p, atol=1e-9)


def test_eq20_transform_from_rays_needs_three_points():
    rng = np.random.default_rng(5)
    X = _random_pose(rng)
    p_F = rng.normal(size=(4, 3))
    p_C = X.apply(p_F) + [0, 0, 5.0]
    X_true = Pose(X.R, X.p + [0, 0, 5.0])
    est = lc.transform_from_rays(p_F, p_C)
    np.testing.assert_allclose(est.R, X_true.R, atol=1e-10)
    np.testing.assert_allclose(est.p, X_true.p, atol=1e-10)
    with pytest.raises(CalibrationError, match="condition 21"):
        lc.transform_from_rays(p_F[:2], p_C[:2])


def test_step1_needs_two_actuator_positions():
    views = lc.LockedActuatorViews(0.1, np.ones((3, 1, 3)), np.zeros((3, 1, 3)))
    with pytest.raises(CalibrationError, match="two actuator positions"):
        lc.step1_leg([views])


def _param_errors(result):
    return max(abs(p["identified"] - p["truth"]) for p in result["parameters"].values())


def test_noise_free_i4_every_step_recovers_table_ii():
    r = run_i4(0.0, seed=0)
    assert _param_errors(r) < 1e-6
    assert max(abs(p["a_priori"] - p["truth"]) for p in r["parameters"].values()) > 0.05
    assert r["joint_centre_rms_mm"] < 1e-6


def test_noise_free_i4_with_two_camera_locations():
    assert _param_errors(run_i4(0.0, seed=1, camera_locations=2)) < 1e-6


def test_noise_free_hexaglide_two_camera_locations():
    r = run_hexaglide(0.0, seed=0, camera_locations=2)
    assert _param_errors(r) < 1e-6  # positions in m, axis components unitless (1e-6 rad)
    assert r["pose_error_max_mm"] < 1e-3 and r["pose_error_max_mrad"] < 1e-3


def test_noisy_i4_within_millimetres_and_displacement_gaps_improve():
    r = run_i4(np.deg2rad(0.0007), seed=0)
    # Measured 1.06 mm joint-centre RMS (the paper: about 1 mm) and 2.52 mm largest parameter error (README);
    # the bounds leave 2x on the RMS and 20 % on the parameters.
    assert 0.5 < r["joint_centre_rms_mm"] < 2.1
    assert r["max_parameter_error_mm"] < 3.0
    assert abs(r["displacement_gap_mean_um_after"]) < abs(r["displacement_gap_mean_um_before"])
    assert r["displacement_gap_std_mm_after"] < r["displacement_gap_std_mm_before"]
