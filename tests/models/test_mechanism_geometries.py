"""The example mechanisms are the geometries their docstrings and docs/calibrate_mechanism.md state
(models/mechanism_planar.py, models/mechanism_translational.py, models/mechanism_i4.py): checked through their
kinematics and the bars the camera sees, not their arrays."""
import numpy as np

from legvision.models.mechanism_i4 import TABLE_II_A_PRIORI, i4_mechanism
from legvision.models.mechanism_planar import PLANE_NORMAL, planar_4prr
from legvision.models.mechanism_translational import BAR_HALF_SPACING, linear_delta, orthoglide_like
from legvision.models.so3 import unit


def test_planar_4prr_lies_in_its_plane_with_four_rails_on_a_square():
    mech, p_EB = planar_4prr()
    for points in (mech.p_BA0, p_EB, mech.w_B):
        np.testing.assert_array_equal(points @ PLANE_NORMAL, 0.0)
    np.testing.assert_allclose(np.linalg.norm(mech.w_B, axis=1), 1.0)
    np.testing.assert_allclose(mech.w_B, [[1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]], atol=0)  # +x, +y, -x, -y
    # Each rail on a side of the 1.4 m square: its line is 0.7 m from the centre.
    distance = np.linalg.norm(np.cross(mech.p_BA0, mech.w_B), axis=1)
    np.testing.assert_allclose(distance, 0.7, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(p_EB, axis=1), 0.12)


def test_linear_delta_has_three_vertical_rails_120_degrees_apart():
    mech, p_EB = linear_delta()
    np.testing.assert_allclose(mech.w_B, np.tile([0, 0, 1.0], (3, 1)))
    np.testing.assert_allclose(np.linalg.norm(mech.p_BA0, axis=1), 0.35)
    cosines = mech.p_BA0 @ mech.p_BA0.T / 0.35**2
    np.testing.assert_allclose(cosines[np.triu_indices(3, 1)], -0.5, atol=1e-12)  # 120 deg apart
    np.testing.assert_allclose(np.cross(p_EB, mech.p_BA0), 0.0, atol=1e-15)  # platform joints at the same angles
    # Small sides 2b, tangent to the circle.
    spans = mech.bar_offsets_B[:, 0] - mech.bar_offsets_B[:, 1]
    np.testing.assert_allclose(np.linalg.norm(spans, axis=1), 2 * BAR_HALF_SPACING)
    np.testing.assert_allclose(np.sum(spans * mech.p_BA0, axis=1), 0.0, atol=1e-15)
    _check_bars(mech, p_EB, mech.actuator_positions(p_EB), length=0.55, small_side=0.06)  # legs 0.55 m, sides 0.06 m


def test_orthoglide_like_is_isotropic_at_e_zero_with_each_leg_along_its_actuator():
    mech, p_EB = orthoglide_like()
    q_iso = 0.25
    u = mech.leg_directions(np.full(3, q_iso), p_EB)  # E = 0: B_j = p_EB
    np.testing.assert_allclose(u, mech.w_B, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(p_EB - mech.joint_centres(np.full(3, q_iso)), axis=1), mech.lengths)
    np.testing.assert_allclose(mech.actuator_positions(p_EB), q_iso, atol=1e-12)
    np.testing.assert_allclose(mech.w_B @ mech.w_B.T, np.eye(3))  # three orthogonal actuators
    spans = mech.bar_offsets_B[:, 0] - mech.bar_offsets_B[:, 1]
    np.testing.assert_allclose(np.linalg.norm(spans, axis=1), 2 * BAR_HALF_SPACING)
    # Legs 0.40 m; at E = 0 each carriage (A_j) is 0.40 m behind its platform joint, 0.25 m ahead of the actuator zero.
    A = mech.joint_centres(np.full(3, q_iso))
    np.testing.assert_allclose(np.linalg.norm(p_EB - A, axis=1), 0.40, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(A - mech.joint_centres(np.zeros(3)), axis=1), 0.25, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(p_EB, axis=1), 0.04)
    _check_bars(mech, p_EB, np.full(3, q_iso), length=0.40, small_side=0.06)


def _check_bars(mech, p_BB, q, length, small_side):
    """The camera's two bars of each parallelogram leg: parallel to the equivalent link, of its length, their ends
    `small_side` apart, the equivalent link A_j -> B_j midway between them (Section III-B)."""
    start, end = mech.bars(q, p_BB)
    A = mech.joint_centres(q)
    bar = end - start
    np.testing.assert_allclose(np.linalg.norm(bar, axis=-1), length, atol=1e-12)
    np.testing.assert_allclose(bar, np.broadcast_to((p_BB - A)[:, None], bar.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(start[:, 0] - start[:, 1], axis=-1), small_side, atol=1e-15)
    np.testing.assert_allclose(start.mean(axis=1), A, atol=1e-15)


def test_i4_legs_are_parallelograms_with_small_sides_of_a_tenth_of_a_metre_along_the_actuators():
    # docs/calibrate_mechanism.md: small sides 2b = 0.1 m along x_B, the camera sees A_j +- b x_B -> B_j +- b x_B.
    p = TABLE_II_A_PRIORI
    mech = i4_mechanism(p)
    q = np.array([0.30, 0.25, 0.35, 0.20])
    p_BB = mech.joint_centres(q) + p.L * unit(np.array([[0.3, 0.4, 0.8], [-0.3, 0.4, 0.8], [0.3, -0.4, 0.8], [-0.3, -0.4, 0.8]]))
    _check_bars(mech, p_BB, q, length=p.L, small_side=0.1)
    start, _ = mech.bars(q, p_BB)
    np.testing.assert_allclose(unit(start[:, 0] - start[:, 1]), np.tile([1.0, 0.0, 0.0], (4, 1)), atol=1e-15)
