"""Revolute joints at A_j (eq. 5) and at B_j (Section IV-D 2) in a spatial mechanism, end to end (models/mechanism_joints.py)."""
import numpy as np
import pytest

from legvision.analysis import leg_calibration as lc
from legvision.analysis.mechanism_experiment import run
from legvision.models.mechanism_joints import HOME, hexaglide_with_revolute_joints, joint_residuals, project_pose
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec


def test_projected_poses_keep_the_legs_in_their_joint_planes():
    mech, p_EB, v_EB = hexaglide_with_revolute_joints()
    assert np.allclose(joint_residuals(mech, p_EB, v_EB, HOME), 0.0, atol=1e-12)  # the design is assembled at home
    X = Pose(rotation_from_rotvec([0.01, -0.02, 0.02]), HOME.p + [0.01, -0.01, 0.01])
    assert np.max(np.abs(joint_residuals(mech, p_EB, v_EB, X))) > 1e-3
    Y = project_pose(X, lambda P: joint_residuals(mech, p_EB, v_EB, P))
    p_BB = Y.apply(p_EB)
    u = mech.leg_directions(mech.actuator_positions(p_BB), p_BB)
    assert abs(u[0] @ mech.revolute_axis_B[0]) < 1e-12 and abs(u[3] @ Y.rotate(v_EB[3])) < 1e-12
    assert np.linalg.norm(Y.p - X.p) < 0.03  # a nearby pose, not an arbitrary one


def test_step1_orients_the_revolute_axis_along_w_cross_u():
    rng = np.random.default_rng(0)
    w, v = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.6, 0.8])
    u_plane = np.array([np.cos(a) * w + np.sin(a) * np.cross(v, w) for a in rng.uniform(0.4, 1.2, 6)])
    A = np.array([0.2, -0.1, 1.5])
    views = [lc.LockedActuatorViews(q, u_plane[:, None], (A + q * w + 0.3 * u_plane)[:, None]) for q in (0.0, 0.2)]
    leg = lc.step1_leg(views, revolute=True)
    assert np.allclose(leg.v_C, v, atol=1e-9)  # eq. (5), and its sign: det(w, u, v) > 0
    # The bars seen the other way round (u -> -u): the same rule turns v over with them.
    flipped = lc.step1_leg([lc.LockedActuatorViews(p.q, -p.u_C, p.M_C) for p in views], revolute=True)
    assert np.allclose(flipped.v_C, -v, atol=1e-9)


@pytest.mark.parametrize("seed", [0])
def test_noise_free_revolute_joints_at_A_and_B_recovered_end_to_end(seed):
    res = run("hexaglide-revolute", 0.0, seed, 1, 4, 12)
    assert res["revolute_legs_A"] == [1] and res["revolute_legs_B"] == [4]
    assert res["max_parameter_error_mm"] < 1e-3          # 1e-6 m
    assert res["max_axis_component_error_mrad"] < 1e-3   # 1e-6 (unit vectors)
    assert res["max_A_axis_error_mrad"] < 1e-3 and res["max_B_axis_error_mrad"] < 1e-3  # 1e-6 rad
    assert res["pose_error_max_mm"] < 1e-3


def test_noisy_revolute_axes_are_identified_within_milliradians():
    res = run("hexaglide-revolute", np.deg2rad(0.0007), 0, 1, 3, 10)
    assert 1e-3 < res["max_A_axis_error_mrad"] < 30 and 1e-3 < res["max_B_axis_error_mrad"] < 60


def test_universal_axes_act_on_the_orientation_only_when_they_differ_from_the_design():
    from legvision.models.mechanism_joints import delta_with_universal_joints, perturbed_axes

    mech, p_EB, (a, b) = delta_with_universal_joints()
    none = np.full((3, 3), np.nan)
    for p in ([0.0, 0.0, 0.0], [0.1, -0.05, 0.08]):  # the design only translates: zero residual at R = I
        assert np.allclose(joint_residuals(mech, p_EB, none, Pose(np.eye(3), p), (a, b)), 0.0, atol=1e-15)
    rng = np.random.default_rng(4)
    a2, b2 = perturbed_axes(a, rng), perturbed_axes(b, rng)
    turns = []
    for p in ([0.0, 0.0, 0.0], [0.1, -0.05, 0.08]):
        Y = project_pose(Pose(np.eye(3), p), lambda X: joint_residuals(mech, p_EB, none, X, (a2, b2)))
        turns.append(Y.R)
    angle = np.arccos(np.clip((np.trace(turns[0].T @ turns[1]) - 1) / 2, -1, 1))
    assert 1e-4 < angle < 0.05  # the end-effector turns (a little) as it moves


@pytest.mark.parametrize("seed", [1])
def test_noise_free_universal_joint_axes_recovered_end_to_end(seed):
    res = run("delta-universal", 0.0, seed, 1, 4, 12)
    assert res["universal_legs"] == [1, 2, 3]
    assert res["max_parameter_error_mm"] < 1e-3
    assert res["max_universal_A_axis_error_mrad"] < 1e-3 and res["max_universal_B_axis_error_mrad"] < 1e-3  # 1e-6 rad
