"""predicted_edges_jacobian: its edges are eq. (15)-(16) (predicted_edges, through models.lines) for the axis through
p along d / |d|, and its derivatives match central differences in p and in d."""
import numpy as np

from legvision.analysis.calibration import predicted_edges, predicted_edges_jacobian
from legvision.analysis.calibration.crlb import crlb_refined
from legvision.models.calibration_problem import extremal_configurations


def test_the_edges_and_their_derivatives(rng):
    radius = 0.02
    p = rng.normal(size=(4, 3)) * 0.1 + [0.0, 0.0, 0.6]
    d = rng.normal(size=(4, 3)) * 0.3  # any length: only the direction counts
    e, de_dp, de_dd = predicted_edges_jacobian(p, d, radius)
    np.testing.assert_allclose(e, predicted_edges(p, d / np.linalg.norm(d, axis=-1, keepdims=True), radius), atol=1e-14)
    h = 1e-6
    for k in range(3):
        step = np.zeros(3)
        step[k] = h
        fd_p = (predicted_edges(p + step, d, radius) - predicted_edges(p - step, d, radius)) / (2 * h)
        fd_d = (predicted_edges(p, d + step, radius) - predicted_edges(p, d - step, radius)) / (2 * h)
        np.testing.assert_allclose(de_dp[..., k], fd_p, atol=1e-7)
        np.testing.assert_allclose(de_dd[..., k], fd_d, atol=1e-7)


def test_no_noise_has_no_bound(cfg):
    """The CRLB scales with sigma^2 of the edges (test_calibration.py); with no noise it is zero."""
    problem = extremal_configurations(cfg.geometry, cfg.camera)
    np.testing.assert_array_equal(crlb_refined(problem, 0.0), np.zeros((6, 3, 3)))
