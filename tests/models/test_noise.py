import numpy as np
import pytest
from scipy import stats

from legvision.models.errors import ConfigError
from legvision.models.measurement import measure_leg_edges
from legvision.models.noise import perturb_unit_vectors
from legvision.models.so3 import unit


def test_rotation_angle_is_uniform_and_axis_isotropic():
    """Section VI-A: angle ~ U[0, amplitude], axis uniform on the sphere."""
    rng = np.random.default_rng(7)
    n = 20000
    amplitude = np.deg2rad(0.5)
    v = np.tile([0.0, 0.0, 1.0], (n, 1))
    w = perturb_unit_vectors(v, amplitude, rng)
    assert np.allclose(np.linalg.norm(w, axis=1), 1.0)
    # A rotation by angle a about axis n deflects e_z by a*sin(n, e_z) (small a); isotropic n gives a mean of pi/4 * E[a].
    deflection = np.arccos(np.clip(w[:, 2], -1, 1))
    assert np.mean(deflection) == pytest.approx(np.pi / 4 * amplitude / 2, rel=0.03)
    assert np.max(deflection) <= amplitude + 1e-12


def test_angle_distribution_through_the_rotvecs():
    from legvision.models.noise import random_rotvecs

    rng = np.random.default_rng(3)
    amplitude = 0.01
    r = random_rotvecs(rng, 20000, amplitude)
    angle = np.linalg.norm(r, axis=1)
    axis = r / angle[:, None]
    assert stats.kstest(angle / amplitude, "uniform").pvalue > 0.01
    # Isotropy: mean ~ 0 and second moment ~ I/3; each coordinate uniform on [-1, 1] (Archimedes).
    assert np.all(np.abs(axis.mean(axis=0)) < 0.03)
    assert np.allclose(axis.T @ axis / len(axis), np.eye(3) / 3, atol=0.015)
    for k in range(3):
        assert stats.kstest((axis[:, k] + 1) / 2, "uniform").pvalue > 1e-3


def test_noise_is_reproducible_and_zero_amplitude_is_exact(cfg):
    X = cfg.geometry.home_pose()
    a = measure_leg_edges(cfg.geometry, cfg.camera, X, np.deg2rad(0.05), np.random.default_rng(1))
    b = measure_leg_edges(cfg.geometry, cfg.camera, X, np.deg2rad(0.05), np.random.default_rng(1))
    c = measure_leg_edges(cfg.geometry, cfg.camera, X, 0.0, None)
    assert np.array_equal(a.edges, b.edges)
    assert not np.allclose(a.edges, c.edges)
    angle = np.arccos(np.clip(np.sum(a.edges * c.edges, axis=-1), -1, 1))
    assert np.all(angle <= np.deg2rad(0.05) + 1e-12)


def test_negative_amplitude_is_refused():
    with pytest.raises(ConfigError):
        perturb_unit_vectors(unit(np.ones((2, 3))), -0.1, np.random.default_rng(0))
