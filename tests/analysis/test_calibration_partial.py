"""Calibration with partially visible configurations (eq. 39 per leg): mask, noise stream, estimators, CRLBs.

With the self-occlusion model on (docs/occlusion.md) a configuration where leg j is hidden still
serves the other legs. Also: with every leg visible the masked code gives the full-visibility numbers.
"""
import dataclasses

import numpy as np
import pytest

from legvision.analysis import calibration as cal
from legvision.analysis import campaign
from legvision.analysis.calibration import bundle
from legvision.analysis.campaign import run_campaign, run_repetition
from legvision.models.camera import observe_legs
from legvision.models.errors import CalibrationError
from legvision.models.measurement import measure_leg_edges

@pytest.fixture(scope="module")
def full(cfg):
    return cal.extremal_configurations(cfg.geometry, cfg.camera)


@pytest.fixture(scope="module")
def occluded_cfg(cfg):
    return dataclasses.replace(cfg, camera=dataclasses.replace(cfg.camera, model_occlusions=True))


@pytest.fixture(scope="module")
def partial(occluded_cfg):
    return cal.extremal_configurations(occluded_cfg.geometry, occluded_cfg.camera)


def test_with_every_leg_seen_the_masked_code_gives_the_full_visibility_numbers(full, monkeypatch):
    """Two code paths in one run: the partial-visibility code (eq. 39's masked rows and degrees of freedom, the
    bundle's residual weights, its partial start and masked dof, the masked CRLB models) with a mask that hides
    nothing gives the numbers of the full-visibility code, far below their own standard deviations."""
    amp = np.deg2rad(0.05)
    methods = ("linear", "refined")
    reference = {m: run_repetition(full, m, amp, 7, 3) for m in methods}
    reference_crlb = (cal.crlb_linear(full, amp), cal.crlb_refined(full, amp))
    everything = np.ones((full.n, 6), bool)
    monkeypatch.setattr(bundle, "partial_mask", lambda visible: everything)  # never the full-visibility shortcut
    monkeypatch.setattr(campaign, "partial_mask", lambda visible: everything)
    for m in methods:
        masked = run_repetition(full, m, amp, 7, 3)
        std = reference[m]["p_CA_std"]
        assert np.max(np.abs(masked["p_CA"] - reference[m]["p_CA"]) / std) < 1e-6
        np.testing.assert_allclose(masked["p_CA_std"], std, rtol=1e-9)
        if m == "refined":
            np.testing.assert_allclose(masked["joint_offsets_m"], reference[m]["joint_offsets_m"], rtol=0, atol=1e-12)
    for masked, ref in zip((cal.crlb_linear(full, amp), cal.crlb_refined(full, amp)), reference_crlb):
        np.testing.assert_allclose(masked, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


def test_mask_is_the_camera_visibility_and_hidden_edges_are_zero(partial, occluded_cfg):
    g, cam = occluded_cfg.geometry, occluded_cfg.camera
    assert partial.n == 64 and not partial.skipped  # every extremal configuration sees at least one leg
    seen = partial.seen
    assert 0 < (~seen).sum() and seen.any(axis=1).all()
    for k, X in enumerate(partial.X_WE):
        obs = observe_legs(g, cam, X)
        assert np.array_equal(seen[k], obs.visible)
        np.testing.assert_array_equal(partial.exact_edges[k][seen[k]], obs.edges[seen[k]])
    assert np.all(partial.exact_edges[~seen] == 0.0)
    np.testing.assert_array_equal(partial.leg_observations, seen.sum(axis=0))


def test_noise_stream_does_not_depend_on_visibility(partial, full, occluded_cfg):
    amp = np.deg2rad(0.05)
    on = cal.kinematic_edges(partial, amp, np.random.default_rng(3))
    off = cal.kinematic_edges(full, amp, np.random.default_rng(3))
    seen = partial.seen
    assert np.array_equal(on[seen], off[seen]) and np.all(on[~seen] == 0.0)
    rng = np.random.default_rng(3)  # the one measurement function gives the same draws (zeros where hidden)
    seq = np.stack([measure_leg_edges(occluded_cfg.geometry, occluded_cfg.camera, X, amp, rng).edges for X in partial.X_WE])
    assert np.all(seq[~seen] == 0.0) and np.array_equal(seq[seen], on[seen])


def test_masked_eq39_is_the_least_squares_of_the_seen_rows(partial, occluded_cfg):
    R = occluded_cfg.geometry.leg_radius
    edges = cal.kinematic_edges(partial, np.deg2rad(0.05), np.random.default_rng(11))
    seen = partial.seen
    garbage = edges.copy()
    garbage[~seen] = np.random.default_rng(0).normal(size=garbage[~seen].shape)  # hidden content must not matter
    est = cal.estimate_linear(garbage, R, seen)
    for i in range(6):
        H = edges[seen[:, i], i].reshape(-1, 3)
        A, *_ = np.linalg.lstsq(H, -R * np.ones(len(H)), rcond=None)
        s2 = np.sum((H @ A + R) ** 2) / (len(H) - 3)
        np.testing.assert_allclose(est.p_CA[i], A, rtol=0, atol=1e-12)
        np.testing.assert_allclose(est.p_CA_cov[i], s2 * np.linalg.inv(H.T @ H), rtol=1e-8)
    batch_A, _ = cal.estimate_linear_batch(np.stack([garbage, garbage]), R, np.stack([seen, seen]))
    np.testing.assert_allclose(batch_A[1], est.p_CA, rtol=0, atol=1e-12)


def test_a_leg_seen_in_one_configuration_only_is_refused_by_name(partial, occluded_cfg):
    seen = partial.seen.copy()
    seen[:, 3] = False
    seen[5, 3] = True
    with pytest.raises(CalibrationError, match="leg 3"):
        cal.estimate_linear(partial.exact_edges, occluded_cfg.geometry.leg_radius, seen)
    frozen = partial.exact_edges.copy()  # leg 3 seen everywhere, but always along the same direction
    frozen[:, 3] = partial.exact_edges[0, 3]
    with pytest.raises(CalibrationError, match="leg 3"):
        cal.check_leg_observability(frozen, np.ones((partial.n, 6), bool))
    cal.check_leg_observability(partial.exact_edges, partial.seen)  # the real mask is fine


def test_noise_free_refined_with_hidden_legs_recovers_everything(partial, occluded_cfg):
    g = occluded_cfg.geometry
    edges = partial.exact_edges.copy()
    edges[~partial.seen] = [0.3, 0.4, 0.5]  # hidden: anything
    est = cal.estimate_refined(edges, partial.q, g.leg_radius, 0.0, p_WA_design=g.p_WA, visible=partial.seen)
    assert np.abs(est.p_CA - partial.p_CA_true).max() < 1e-9
    assert np.abs(est.extra["joint_offsets"]).max() < 1e-9
    np.testing.assert_allclose(est.extra["X_CW"]["p"], occluded_cfg.camera.X_CW.p, atol=1e-9)


def test_linear_crlb_of_a_leg_uses_only_the_configurations_seeing_it(partial):
    amp = np.deg2rad(0.05)
    bound = cal.crlb_linear(partial, amp)
    for i in (2, 5):  # the legs hidden most often
        sub = partial.subset(partial.seen[:, i])
        assert sub.n == partial.leg_observations[i] and sub.seen[:, i].all()
        np.testing.assert_allclose(cal.crlb_linear(sub, amp)[i], bound[i], rtol=1e-6)


@pytest.mark.parametrize("method", ["linear", "refined"])
def test_hidden_legs_cost_information(partial, full, method):
    amp = np.deg2rad(0.05)
    masked, unmasked = cal.crlb(method, partial, amp), cal.crlb(method, full, amp)
    for i in range(6):  # CRLB(mask) - CRLB(all seen) is positive semi-definite
        assert np.linalg.eigvalsh(masked[i] - unmasked[i]).min() > -1e-12 * np.trace(unmasked[i])
    hidden = partial.leg_observations < 64
    assert np.all(np.trace(masked[hidden], axis1=1, axis2=2) > np.trace(unmasked[hidden], axis1=1, axis2=2))


def test_campaign_uses_every_configuration_and_reports_leg_counts(partial):
    s = run_campaign(partial, "linear", 0.05, 40, seed=2, progress=False).summary
    assert s["configurations_used"] == partial.n
    assert s["leg_observations_used"] == partial.seen.sum(axis=0).tolist()
    assert 0.6 < s["rms_over_crlb"] < 1.4  # efficient on the masked problem (40 x 18 components)
