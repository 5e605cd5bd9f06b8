"""Mechanisms with linear actuators at the base (2005 paper, Sections II, III, V): kinematics, I4 geometry, bar measurement."""
import numpy as np
import pytest

from legvision.models.camera import CameraModel, look_at
from legvision.models.errors import KinematicsError, VisibilityError
from legvision.models.mechanism import frame_from_three_points, hexaglide_like, in_intrinsic_frames, perturbed, rigid_platform_points
from legvision.models.mechanism_i4 import TABLE_II_A_PRIORI, TABLE_II_IDENTIFIED, i4_forward_kinematics, i4_inverse_kinematics, i4_mechanism, i4_plate_points
from legvision.models.mechanism_measurement import bar_axis_from_edges, measure_bar_edges, orient_edges
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec

I4 = TABLE_II_IDENTIFIED


def _random_i4_configs(rng, n):
    return [np.array([0.0, 0.5, 0.75, 0.0]) + rng.uniform(-1, 1, 4) * [0.25, 0.12, 0.08, 0.06] for _ in range(n)]


def test_inverse_kinematics_puts_each_leg_at_its_length_on_its_branch():
    rng = np.random.default_rng(1)
    mech, p_EB = perturbed(*hexaglide_like(), rng)
    for _ in range(5):
        X = Pose(rotation_from_rotvec(rng.uniform(-0.1, 0.1, 3)), [0, 0, 0.5] + rng.uniform(-0.04, 0.04, 3))
        p_BB = rigid_platform_points(p_EB, X)
        q = mech.actuator_positions(p_BB)
        A = mech.joint_centres(q)
        np.testing.assert_allclose(np.linalg.norm(p_BB - A, axis=1), mech.lengths, atol=1e-12)
        assert np.all(np.sign(np.sum((A - p_BB) * mech.w_B, axis=1)) == mech.branch)
        np.testing.assert_allclose(mech.leg_directions(q, p_BB) * mech.lengths[:, None], p_BB - A, atol=1e-12)


def test_unreachable_pose_raises():
    mech, p_EB = hexaglide_like()
    with pytest.raises(KinematicsError):
        mech.actuator_positions(rigid_platform_points(p_EB, Pose(np.eye(3), [0, 0, 2.0])))


def test_i4_forward_kinematics_inverts_inverse_kinematics():
    rng = np.random.default_rng(2)
    for x in _random_i4_configs(rng, 5):
        q = i4_inverse_kinematics(I4, x)
        x_fk = i4_forward_kinematics(I4, q, x + [0.02, -0.02, 0.01, 0.01])
        np.testing.assert_allclose(x_fk, x, atol=1e-10)


def test_i4_geometry_satisfies_eq_23_to_25():
    rng = np.random.default_rng(3)
    mech = i4_mechanism(I4)
    y = np.array([0.0, 1.0, 0.0])
    for x in _random_i4_configs(rng, 5):
        B = i4_plate_points(I4, x)
        q = mech.actuator_positions(B)
        A = mech.joint_centres(q)
        # eq. (23): A_1^0 A_j . x_B = q_j + q0_j, A on the lines y = 0 and y = 2H of the plane z = 0.
        np.testing.assert_allclose(A[:, 0] - mech.p_BA0[0, 0], q + [0.0, I4.q02, I4.q03, I4.q04], atol=1e-12)
        np.testing.assert_allclose(A[:, 1:], [[0, 0], [0, 0], [2 * I4.H, 0], [2 * I4.H, 0]], atol=1e-12)
        # Section V-C 4: ||B1B2|| = ||B3B4|| = 2S for every pose.
        np.testing.assert_allclose([np.linalg.norm(B[1] - B[0]), np.linalg.norm(B[3] - B[2])], 2 * I4.S, atol=1e-12)
        # eq. (25) as a residual with B_j = A_j + L u_j (eq. 12).
        u = mech.leg_directions(q, B)
        for a, b in [(0, 2), (1, 3)]:
            assert abs(-I4.L * u[a] @ y + 2 * (I4.H - I4.S_prime) + I4.L * u[b] @ y) < 1e-12
        # parallelogram bars stay parallel to the equivalent link A_jB_j.
        s, e = mech.bars(q, B)
        np.testing.assert_allclose(np.cross(e - s, u[:, None, :]), 0.0, atol=1e-12)


def test_table_ii_values_are_the_papers():
    assert (TABLE_II_A_PRIORI.L, TABLE_II_IDENTIFIED.L) == (1.0010, 1.0213)
    assert (TABLE_II_A_PRIORI.q04, TABLE_II_IDENTIFIED.q04) == (2.8700, 2.7867)


def test_intrinsic_frames_follow_section_iii_d_and_keep_the_kinematics():
    rng = np.random.default_rng(4)
    mech, p_EB = perturbed(*hexaglide_like(), rng)
    new, new_EB, X_oB, X_oE = in_intrinsic_frames(mech, p_EB)
    np.testing.assert_allclose(new.p_BA0[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(new.p_BA0[1, 1:], 0.0, atol=1e-12)
    assert new.p_BA0[1, 0] > 0 and new.p_BA0[2, 1] > 0 and abs(new.p_BA0[2, 2]) < 1e-12
    np.testing.assert_allclose(new_EB[0], 0.0, atol=1e-12)
    X = Pose(rotation_from_rotvec([0.05, -0.02, 0.1]), [0.01, 0.02, 0.5])
    q_old = mech.actuator_positions(rigid_platform_points(p_EB, X))
    q_new = new.actuator_positions(rigid_platform_points(new_EB, X_oB.inverse() @ X @ X_oE))
    np.testing.assert_allclose(q_new, q_old, atol=1e-12)


def test_frame_from_three_points():
    X = frame_from_three_points(np.array([1.0, 2, 3]), np.array([2.0, 2, 3]), np.array([5.0, 4, 3]))
    np.testing.assert_allclose(X.R, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(X.p, [1, 2, 3])


def _camera():
    return CameraModel(1024, 768, 800.0, 800.0, 511.5, 383.5, look_at([0.0, -2.0, 0.3], [0.0, 0.0, 0.3]))


def test_bar_axis_from_two_image_lines_eq_1_to_3():
    cam = _camera()
    rng = np.random.default_rng(5)
    start_C = np.array([[-0.2, 0.1, 2.0], [0.1, -0.2, 1.8]])
    end_C = np.array([[0.3, -0.1, 2.4], [0.2, 0.25, 2.1]])
    radius = 0.01
    edges = measure_bar_edges(cam, start_C, end_C, radius, 0.0, rng)  # exact lines, random orientations
    oriented = orient_edges(edges, 0.5 * (start_C + end_C))
    u, M = bar_axis_from_edges(oriented, radius, end_C - start_C)
    true_u = (end_C - start_C) / np.linalg.norm(end_C - start_C, axis=1, keepdims=True)
    np.testing.assert_allclose(u, true_u, atol=1e-12)  # eq. (2), sign towards B
    np.testing.assert_allclose(np.cross(M - start_C, true_u), 0.0, atol=1e-12)  # M on the axis
    np.testing.assert_allclose(np.einsum("mij,mj->mi", oriented, M), -radius, atol=1e-12)  # eq. (3), our sign
    np.testing.assert_allclose(np.einsum("mj,mj->m", u, M), 0.0, atol=1e-12)


def test_bar_outside_the_image_is_refused():
    with pytest.raises(VisibilityError):
        measure_bar_edges(_camera(), np.array([[5.0, 0, 2]]), np.array([[6.0, 0, 2]]), 0.01, 0.0, None)


def test_noise_moves_the_lines_and_the_same_seed_repeats_it():
    cam = _camera()
    s, e = np.array([[-0.2, 0.1, 2.0]]), np.array([[0.3, -0.1, 2.4]])
    a = measure_bar_edges(cam, s, e, 0.01, np.deg2rad(0.05), np.random.default_rng(7))
    b = measure_bar_edges(cam, s, e, 0.01, np.deg2rad(0.05), np.random.default_rng(7))
    exact = measure_bar_edges(cam, s, e, 0.01, 0.0, None)
    np.testing.assert_array_equal(a, b)
    angle = np.arccos(np.clip(np.abs(np.sum(a * exact, axis=-1)), -1, 1))
    assert np.all(angle > 0) and np.all(angle <= np.deg2rad(0.05) + 1e-12)
