"""The measured edges: exact without noise (no random stream needed), zeros for legs not seen, and a noise stream
that does not depend on which legs are seen."""
import dataclasses

import numpy as np

from legvision.models import measurement


def test_legs_not_seen_measure_zero_and_the_others_are_unchanged_by_the_mask(cfg, monkeypatch):
    X = cfg.geometry.home_pose()
    seen_all = measurement.measure_leg_edges(cfg.geometry, cfg.camera, X, np.deg2rad(0.1), np.random.default_rng(4))
    exact = measurement.observe_legs

    def two_hidden(*args, **kwargs):
        obs = exact(*args, **kwargs)
        visible = obs.visible.copy()
        visible[[1, 4]] = False
        return dataclasses.replace(obs, visible=visible)

    monkeypatch.setattr(measurement, "observe_legs", two_hidden)
    obs = measurement.measure_leg_edges(cfg.geometry, cfg.camera, X, np.deg2rad(0.1), np.random.default_rng(4))
    assert np.all(obs.edges[[1, 4]] == 0.0)
    keep = [0, 2, 3, 5]
    np.testing.assert_array_equal(obs.edges[keep], seen_all.edges[keep])
    np.testing.assert_allclose(np.linalg.norm(obs.edges[keep], axis=-1), 1.0, atol=1e-12)


def test_without_noise_the_edges_are_the_exact_ones_and_no_stream_is_used(cfg):
    X = cfg.geometry.home_pose()
    obs = measurement.measure_leg_edges(cfg.geometry, cfg.camera, X, 0.0, None)
    np.testing.assert_array_equal(obs.edges, measurement.observe_legs(cfg.geometry, cfg.camera, X).edges)
    one = measurement.measure_leg_edges(cfg.geometry, cfg.camera, X, 1.0, np.random.default_rng(0))
    assert not np.allclose(one.edges, obs.edges)  # an amplitude of 1 rad is noise, not a special case
