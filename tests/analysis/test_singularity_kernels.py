"""The compiled scan kernels (analysis/singularity_kernels.py) against numpy: eigvalsh, and the scan's numpy path
(camera_leg_directions, d_inv_gram, n_gram_at_convergence) they replace."""
import numpy as np
import pytest

from legvision.analysis import singularity as sg
from legvision.analysis.singularity_kernels import d_inv_scan, extreme_eigenvalues, n_scan
from legvision.analysis.stability import default_box


def random_rotations(rng, n):
    Q, R = np.linalg.qr(rng.normal(size=(n, 6, 6)))
    return Q * np.sign(np.diagonal(R, axis1=1, axis2=2))[:, None, :]


def test_extreme_eigenvalues_equal_eigvalsh_with_repeated_zero_and_graded_spectra(rng):
    n = 3000
    spectra = rng.uniform(0.0, 1.0, size=(n, 6)) * 10.0 ** rng.integers(-3, 4, size=(n, 1))
    spectra[:500, :3] = spectra[:500, :1]  # triple eigenvalue at the bottom
    spectra[500:1000, 3:] = spectra[500:1000, 5:]  # triple at the top
    spectra[1000:1500, :2] = 0.0  # rank 4
    spectra[1500:2000] *= np.logspace(-12, 0, 6)  # graded: s_min / s_max down to 1e-6
    spectra[2000] = 0.0
    spectra[2001] = 3.0  # a multiple of the identity
    Q = random_rotations(rng, n)
    G = Q @ (spectra[:, :, None] * np.swapaxes(Q, 1, 2))
    G = 0.5 * (G + np.swapaxes(G, 1, 2))
    lo, hi = extreme_eigenvalues(G)
    ev = np.linalg.eigvalsh(G)
    scale = np.abs(ev).max(axis=1, keepdims=True)[:, 0] + 1e-300
    assert np.max(np.abs(lo - ev[:, 0]) / scale) < 1e-14
    assert np.max(np.abs(hi - ev[:, -1]) / scale) < 1e-14
    assert lo[2000] == hi[2000] == 0.0 and lo[2001] == pytest.approx(3.0, rel=1e-14) and hi[2001] == pytest.approx(3.0, rel=1e-14)


@pytest.mark.parametrize("legs", [range(6), [0, 2, 5]])
def test_scan_kernels_equal_the_numpy_path(cfg, legs):
    g, cam = cfg.geometry, cfg.camera
    R, p, _ = sg.pose_grid(default_box(g), 4)
    leg_map, p_CA = sg.camera_leg_map(g, cam), cam.X_CW.apply(g.p_WA)
    q, u_C = sg.camera_leg_directions(leg_map, R, p)
    for kernel, G in ((lambda: d_inv_scan(leg_map, p_CA, R, p), sg.d_inv_gram(u_C, p_CA)),
                      (lambda: n_scan(leg_map, p_CA, R, p, np.array(list(legs))),
                       sg.n_gram_at_convergence(u_C, p_CA, q, legs))):
        q_k, lo, hi = kernel()
        ev = np.linalg.eigvalsh(G)
        np.testing.assert_allclose(q_k, q, rtol=1e-14)
        np.testing.assert_allclose(lo, ev[:, 0], rtol=0, atol=1e-14 * ev[:, -1].max())
        np.testing.assert_allclose(hi, ev[:, -1], rtol=1e-14)


def test_scan_measures_agree_with_the_numpy_gram_and_eigvalsh(cfg):
    """scan_measures' values (kernels) against gram_extremes of the numpy Gram matrices, on a pose grid."""
    g, cam = cfg.geometry, cfg.camera
    R, p, _ = sg.pose_grid(default_box(g), 4)
    values, reachable, _ = sg.scan_measures(g, cam, R, p, measures=("D_inv_camera", "N_camera"), chunk=1000)
    leg_map, p_CA = sg.camera_leg_map(g, cam), cam.X_CW.apply(g.p_WA)
    q, u_C = sg.camera_leg_directions(leg_map, R, p)
    for m, G in (("D_inv_camera", sg.d_inv_gram(u_C, p_CA)), ("N_camera", sg.n_gram_at_convergence(u_C, p_CA, q, range(6)))):
        s_min, s_max = sg.gram_extremes(G)
        np.testing.assert_allclose(values[f"{m}_s_min"], s_min, rtol=1e-9)
        np.testing.assert_allclose(values[f"{m}_inverse_condition"], s_min / s_max, rtol=1e-9)
    assert np.array_equal(reachable, sg.within_stroke(g, q))
