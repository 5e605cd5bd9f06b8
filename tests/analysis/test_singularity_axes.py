"""The N N^T shortcut of the scans for legs along the camera axes, where the helper vector of the tangent basis
must switch (a leg parallel to the helper would have no basis)."""
import numpy as np

from legvision.analysis import singularity as sg
from legvision.analysis.stability import stacked_N_T


def test_n_gram_for_legs_along_each_camera_axis_is_that_of_eq_29(cfg):
    rng = np.random.default_rng(5)
    u = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [-1.0, 0, 0], [0.6, 0.8, 0], [0, 0.6, 0.8]])
    p_CA = rng.normal(size=(6, 3))
    q = rng.uniform(0.35, 0.48, size=6)
    N_T = stacked_N_T(u[None], p_CA[None], q[None], u[None], range(6))
    want = np.swapaxes(N_T, 1, 2) @ N_T
    got = sg.n_gram_at_convergence(u[None], p_CA, q[None], range(6))
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
