"""The Hexaglide-like example is the design its docstring (and docs/calibrate_mechanism.md) describes."""
import numpy as np

from legvision.models.mechanism import hexaglide_like


def test_hexaglide_like_design():
    mech, p_EB = hexaglide_like()
    flat, p_EB_flat = hexaglide_like(planar=True)
    np.testing.assert_allclose(mech.p_BA0[:, 1], [-0.55, -0.45, -0.05, 0.05, 0.45, 0.55])  # six rails along x
    np.testing.assert_allclose(mech.w_B, np.tile([1.0, 0.0, 0.0], (6, 1)))
    np.testing.assert_allclose(mech.lengths, 0.9)
    # The two middle rails 0.2 m further from the platform, the middle platform joints 0.06 m out of its plane.
    np.testing.assert_allclose(mech.p_BA0[:, 2] - flat.p_BA0[:, 2], [0, 0, -0.2, -0.2, 0, 0], atol=1e-15)
    np.testing.assert_allclose(p_EB[:, 2] - p_EB_flat[:, 2], [0, 0, 0.06, 0.06, 0, 0], atol=1e-15)
    np.testing.assert_allclose(flat.p_BA0[:, 2], 0.0)
    np.testing.assert_allclose(np.linalg.norm(p_EB_flat, axis=1), 0.15)  # joints on a 0.15 m circle
    # The outer pairs (0,1), (4,5) end near each other (6 cm apart), the middle pair's joints opposite across the
    # platform (170 and 10 deg; the source's comment says all three pairs end near each other).
    d = np.linalg.norm(p_EB_flat[:, None] - p_EB_flat[None], axis=-1) + np.diag(np.full(6, np.inf))
    np.testing.assert_array_equal(np.argmin(d, axis=1)[[0, 1, 4, 5]], [1, 0, 5, 4])
    assert np.all(d[[0, 4], [1, 5]] < 0.06)
    assert d[2, 3] > 0.29  # 2 * 0.15 m * sin(80 deg)
    np.testing.assert_array_equal(mech.branch, [-1, 1, -1, 1, -1, 1])  # the two of a pair lean opposite ways
