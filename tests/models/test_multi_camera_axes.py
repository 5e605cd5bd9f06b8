"""The tangent basis of the fused leg direction for directions along the camera axes (where the helper vector must
switch: a direction parallel to the helper has no cross product with it)."""
import numpy as np

from legvision.models.multi_camera import _two_orthogonal


def test_two_orthogonal_vectors_for_directions_along_the_axes():
    u = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [-1.0, 0, 0], [0.95, 0.1, np.sqrt(1 - 0.95**2 - 0.01)]])
    t1, t2 = _two_orthogonal(u)
    np.testing.assert_allclose(np.cross(t1, t2), u, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(t1, axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(np.sum(t1 * u, axis=1), 0.0, atol=1e-15)
