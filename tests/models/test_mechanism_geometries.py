"""The example mechanisms are the geometries their docstrings state (models/mechanism_planar.py,
models/mechanism_translational.py): checked through their kinematics, not their arrays."""
import numpy as np

from legvision.models.mechanism_planar import PLANE_NORMAL, planar_4prr
from legvision.models.mechanism_translational import BAR_HALF_SPACING, linear_delta, orthoglide_like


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
