"""With noisy edges (h^e1, h^e2 no longer symmetric about the axis), the axis' h_dir is still a unit vector
orthogonal to u: the projection of h^e2 - h^e1 on the plane orthogonal to u (eq. 15-16 read back)."""
import numpy as np

from legvision.models.lines import axis_from_edges, direction_from_edges
from legvision.models.so3 import unit


def test_h_dir_is_the_normalized_projection_of_the_edge_difference_orthogonal_to_u():
    rng = np.random.default_rng(6)
    e1, e2 = unit(rng.normal(size=(50, 3))), unit(rng.normal(size=(50, 3)))
    u, h_dir, _ = axis_from_edges(e1, e2, 0.02)
    u_raw = direction_from_edges(e1, e2)
    P = np.eye(3) - np.einsum("ni,nj->nij", u_raw, u_raw)
    want = unit(np.einsum("nij,nj->ni", P, e2 - e1))
    flip = np.sign(np.sum(u * u_raw, axis=1))[:, None]
    np.testing.assert_allclose(h_dir, flip * want, atol=1e-12)
    np.testing.assert_allclose(np.sum(h_dir * u, axis=1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(h_dir, axis=1), 1.0, atol=1e-12)
