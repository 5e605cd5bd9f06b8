"""Eq. (39)'s covariance from its statistical definition: s^2 (H^T H)^-1 with s^2 = RSS / (rows - 3), the
residual variance of a 3-parameter least-squares fit, recomputed per leg with numpy's lstsq."""
import numpy as np
import pytest

from legvision.analysis.calibration import estimate_linear_batch, extremal_configurations, kinematic_edges
from legvision.models.config import load_config


@pytest.mark.parametrize("hide", [False, True])
def test_linear_covariance_is_the_residual_variance_times_the_inverse_normal_matrix(hide):
    cfg = load_config()
    problem = extremal_configurations(cfg.geometry, cfg.camera)
    edges = kinematic_edges(problem, np.deg2rad(0.05), np.random.default_rng(2))
    visible = np.ones(edges.shape[:2], dtype=bool)
    if hide:  # some legs hidden in some configurations: fewer rows for those legs
        visible[::3, 1] = False
        visible[5:20, 4] = False
    R = cfg.geometry.leg_radius
    p_CA, cov = estimate_linear_batch(edges, R, visible if hide else None)
    for i in range(6):
        H = edges[visible[:, i], i].reshape(-1, 3)  # the rows of eq. (39) for leg i
        A, rss, rank, _ = np.linalg.lstsq(H, np.full(len(H), -R), rcond=None)
        assert rank == 3
        np.testing.assert_allclose(p_CA[i], A, rtol=0, atol=1e-12)
        s2 = rss[0] / (len(H) - 3)
        np.testing.assert_allclose(cov[i], s2 * np.linalg.inv(H.T @ H), rtol=1e-9)
