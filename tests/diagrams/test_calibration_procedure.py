"""The calibration procedure in the Drake diagram gives the kinematic path's edges (same seed)."""
import dataclasses

import numpy as np
import pytest

from legvision.analysis import calibration as cal
from legvision.diagrams.calibration_procedure import record_extremal_edges
from legvision.systems.extremal_leg_command import ExtremalLegCommand


@pytest.fixture(scope="module")
def few(cfg):
    """The first 8 extremal configurations (Gray order): a short drive for a fast test."""
    return cal.extremal_configurations(cfg.geometry, cfg.camera).subset(slice(0, 8))


def test_schedule_commands_each_configuration_towards_its_stroke_limits():
    at_max = np.array([[0] * 6, [1, 0, 0, 0, 0, 0], [1, 1, 0, 0, 0, 0]], dtype=bool)
    cmd = ExtremalLegCommand(at_max, dwell_s=1.0, delay_s=0.1, v_max=0.2)
    assert [cmd.configuration_at(t) for t in (0.0, 0.09, 0.1, 1.09, 1.1, 50.0)] == [0, 0, 1, 1, 2, 2]
    ctx = cmd.CreateDefaultContext()
    ctx.SetTime(0.5)
    np.testing.assert_allclose(cmd.get_output_port(0).Eval(ctx), [0.2, -0.2, -0.2, -0.2, -0.2, -0.2])


def test_diagram_and_kinematic_paths_give_the_same_edges(cfg, few):
    amp_deg, seed = 0.05, 77
    edges, q, poses = record_extremal_edges(cfg, few, amp_deg, seed)
    kinematic = cal.kinematic_edges(few, np.deg2rad(amp_deg), np.random.default_rng(seed))
    noise = np.abs(kinematic - few.exact_edges).max()
    assert noise > 1e-4  # the noise is there ...
    assert np.abs(edges - kinematic).max() < 0.1 * noise  # ... and it is the same draw, up to the settling error
    np.testing.assert_allclose(q, few.q, atol=3e-5)  # the encoders read the stroke limits
    for X, X_fk in zip(poses, few.X_WE):
        np.testing.assert_allclose(X.p, X_fk.p, atol=3e-5)


def test_diagram_path_noise_free_calibration(cfg, few):
    edges, q, _ = record_extremal_edges(cfg, few, 0.0, 0)
    est = cal.estimate_linear(edges, cfg.geometry.leg_radius)
    assert np.abs(est.p_CA - few.p_CA_true).max() < 2e-4


def test_diagram_path_with_hidden_legs_matches_the_kinematic_path(cfg):
    """Self-occlusion on: the first 8 configurations hide legs 2 and 5 in some of them; the LegCamera's
    zeros and the kinematic path's marks agree, the seen edges are the same draw, and eq. (39) uses them."""
    occluded = dataclasses.replace(cfg, camera=dataclasses.replace(cfg.camera, model_occlusions=True))
    few = cal.extremal_configurations(occluded.geometry, occluded.camera).subset(slice(0, 8))
    assert not few.seen.all()
    amp_deg, seed = 0.05, 5
    edges, q, _ = record_extremal_edges(occluded, few, amp_deg, seed)
    kinematic = cal.kinematic_edges(few, np.deg2rad(amp_deg), np.random.default_rng(seed))
    noise = np.abs(kinematic - few.exact_edges).max()
    assert np.all(edges[~few.seen] == 0.0) and np.all(kinematic[~few.seen] == 0.0)
    assert np.abs(edges - kinematic).max() < 0.1 * noise
    exact, _, _ = record_extremal_edges(occluded, few, 0.0, 0)
    est = cal.estimate_linear(exact, cfg.geometry.leg_radius, few.seen)
    assert np.abs(est.p_CA - few.p_CA_true).max() < 2e-4
