"""kinematic_edges is documented as identical (same draws, same rotations) to measure_leg_edges called on each
configuration in turn with the same generator; hidden edges are zeros; no noise gives the exact edges."""
import numpy as np

from legvision.models.calibration_problem import extremal_configurations, kinematic_edges
from legvision.models.measurement import measure_leg_edges


def test_the_vectorized_noise_is_measure_leg_edges_configuration_by_configuration(cfg):
    problem = extremal_configurations(cfg.geometry, cfg.camera)
    amplitude = np.deg2rad(0.5)
    edges = kinematic_edges(problem, amplitude, np.random.default_rng(7))
    rng = np.random.default_rng(7)
    for k, X in enumerate(problem.X_WE):
        obs = measure_leg_edges(cfg.geometry, cfg.camera, X, amplitude, rng)
        seen = problem.visible[k]
        np.testing.assert_array_equal(obs.visible, seen)
        np.testing.assert_allclose(edges[k][seen], obs.edges[seen], atol=1e-14)
    assert not np.allclose(edges[problem.visible], problem.exact_edges[problem.visible])  # the noise is there
    np.testing.assert_array_equal(kinematic_edges(problem, 0.0, None), problem.exact_edges)
