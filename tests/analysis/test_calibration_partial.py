"""Calibration with partially visible configurations (eq. 39 per leg): mask, noise stream, estimators, CRLBs.

With the self-occlusion model on (docs/occlusion.md) a configuration where leg j is hidden still
serves the other legs. Also: with every leg visible the numbers are those of the code before the
mask, bit for bit.
"""
import dataclasses
import hashlib

import numpy as np
import pytest

from legvision.analysis import calibration as cal
from legvision.analysis.campaign import run_campaign, run_repetition
from legvision.models.camera import observe_legs
from legvision.models.errors import CalibrationError
from legvision.models.measurement import measure_leg_edges

# Output of the calibration code at commit 1c7d76f (before the visibility mask), default configuration,
# 0.05 deg, seed 7: kinematic_edges(default_rng(7)) as a SHA-256 of its bytes, campaign repetition 3
# (linear and refined) and both CRLBs, as float.hex() strings (bit for bit).
EDGES_SHA256 = "3eeb92bc6d32208b4e3af9b8cae855ffcf2916ece6b088fea6070234d1fac1b8"
REFERENCE = {
    "lin_p_CA": [
        "0x1.46d540669dac0p-6", "0x1.e664a686c9f9dp-3", "0x1.8c0546b0a6a11p-1",
        "-0x1.47acbef9509f9p-6", "0x1.e60a0bdb3b24fp-3", "0x1.8c0f83ab41b7ap-1",
        "0x1.c8768361e960ep-3", "0x1.6693c2afff4a3p-3", "0x1.308c5a2aea549p+0",
        "0x1.f1262697e491dp-3", "0x1.70975c9479be5p-3", "0x1.278ba45a0a9b3p+0",
        "-0x1.f2cabbb13d675p-3", "0x1.71cd49e6ca95ep-3", "0x1.289c68d7ece08p+0",
        "-0x1.c7eb5bb370da4p-3", "0x1.661b9ecb0e017p-3", "0x1.3015bd6f1fdb6p+0",
    ],
    "lin_std": [
        "0x1.48b5f56a677e2p-15", "0x1.0299f50de9236p-12", "0x1.8c57aebca385dp-11",
        "0x1.5b7e454b5325cp-15", "0x1.10faeea254741p-12", "0x1.a2be7f9c2a33dp-11",
        "0x1.65249aa63137cp-12", "0x1.2b3983a3c1249p-12", "0x1.d214d2f9c6413p-10",
        "0x1.761a39a1337ebp-12", "0x1.2b1434ad7d18bp-12", "0x1.ba692fabdb3cep-10",
        "0x1.99612f2f687ebp-12", "0x1.47273ceb8b336p-12", "0x1.e4499602f445bp-10",
        "0x1.8d80630eb7fd6p-12", "0x1.4d0b5664b5aaep-12", "0x1.0347e29ee5177p-9",
    ],
    "ref_p_CA": [
        "0x1.47aef4d489067p-6", "0x1.e6efb6b73626ap-3", "0x1.8c9868b03da8bp-1",
        "-0x1.481c4d46535e3p-6", "0x1.e6a611ba86478p-3", "0x1.8c8add913f5eep-1",
        "0x1.c9166c4cbf926p-3", "0x1.6714fb0704ab9p-3", "0x1.30f2fa30dda34p+0",
        "0x1.f21bb300c52e9p-3", "0x1.7149e570ece95p-3", "0x1.281b56aa6813fp+0",
        "-0x1.f20570151d3d7p-3", "0x1.715a4f7605d13p-3", "0x1.28235f0ddda48p+0",
        "-0x1.c91fc0f0289b7p-3", "0x1.66ff4faa06e38p-3", "0x1.30ed19160e094p+0",
    ],
    "ref_std": [
        "0x1.b8775d42a68aap-16", "0x1.b4777b252d426p-15", "0x1.2a531a5531d84p-13",
        "0x1.b86b90f9e8cc5p-16", "0x1.b44ff9d1f7efep-15", "0x1.2a54e95081449p-13",
        "0x1.20b0de2a6dd99p-15", "0x1.b703b8d55bd9cp-15", "0x1.4195441584031p-13",
        "0x1.473544d99cc08p-15", "0x1.add162f9201e0p-15", "0x1.44eb0893993b9p-13",
        "0x1.47440f657cf9bp-15", "0x1.adf4ce8f9b73ep-15", "0x1.4507e08ae068bp-13",
        "0x1.209fb3d69bdd7p-15", "0x1.b6e8006515892p-15", "0x1.41943f6f40445p-13",
    ],
    "ref_dq": [
        "0x1.206567ceb7cc4p-18", "-0x1.20743a6d75b02p-15", "0x1.c1fde3e637d2fp-15",
        "-0x1.441cce7cd9f09p-13", "-0x1.0abc1eeed8abfp-14", "-0x1.5d8252e4b304fp-15",
    ],
    "crlb_lin": [
        "0x1.e0c24ebc064c0p-30", "0x1.672528a2c3654p-29", "0x1.2d9c640e46702p-26",
        "0x1.672528a2c3686p-29", "0x1.297c82ca83c21p-24", "0x1.a7fbca5dec598p-23",
        "0x1.2d9c640e46710p-26", "0x1.a7fbca5dec58ep-23", "0x1.5dd6e5a75b4b4p-21",
        "0x1.e0c24ebcc0b60p-30", "-0x1.672528a4d51aep-29", "-0x1.2d9c640edb8d5p-26",
        "-0x1.672528a4d51dap-29", "0x1.297c82c9f7610p-24", "0x1.a7fbca5ce033ep-23",
        "-0x1.2d9c640edb8e6p-26", "0x1.a7fbca5ce0339p-23", "0x1.5dd6e5a6533a9p-21",
        "0x1.14fd1170a595ap-23", "0x1.c195ea3c7a3e2p-24", "0x1.61cdef2fd1856p-21",
        "0x1.c195ea3c7a3d1p-24", "0x1.8477ef3463b37p-24", "0x1.16285fa03443cp-21",
        "0x1.61cdef2fd185dp-21", "0x1.16285fa03444dp-21", "0x1.d7bc1a52b33aep-19",
        "0x1.3010190980dc4p-23", "0x1.cb8969ac03dd1p-24", "0x1.662904581c8a9p-21",
        "0x1.cb8969ac0408ep-24", "0x1.84dd199cc790ap-24", "0x1.0e4d180dbadddp-21",
        "0x1.662904581c85ap-21", "0x1.0e4d180dbac02p-21", "0x1.a976b32221a64p-19",
        "0x1.301018f6fefa0p-23", "-0x1.cb896987481e6p-24", "-0x1.6629044142054p-21",
        "-0x1.cb896987481dap-24", "0x1.84dd197a66c00p-24", "0x1.0e4d17f74108cp-21",
        "-0x1.6629044142058p-21", "0x1.0e4d17f741096p-21", "0x1.a976b305f4684p-19",
        "0x1.14fd1175382e2p-23", "-0x1.c195ea461bcf6p-24", "-0x1.61cdef316f294p-21",
        "-0x1.c195ea461bcf3p-24", "0x1.8477ef3df77e9p-24", "0x1.16285fa308a22p-21",
        "-0x1.61cdef316f28fp-21", "0x1.16285fa308a20p-21", "0x1.d7bc1a4efce34p-19",
    ],
    "crlb_ref": [
        "0x1.934b23b3cc054p-31", "-0x1.bf7d1979431d6p-32", "0x1.07a37a6010729p-29",
        "-0x1.bf7d1977b90f0p-32", "0x1.8bfaf29b69021p-29", "0x1.513549cc9aa62p-29",
        "0x1.07a37a6065b4ep-29", "0x1.513549cb44e9bp-29", "0x1.720031573ac87p-26",
        "0x1.934b23b7f472bp-31", "0x1.bf7d1974285e1p-32", "-0x1.07a37a65a0b97p-29",
        "0x1.bf7d196e6b9dfp-32", "0x1.8bfaf2a326496p-29", "0x1.513549e491a5cp-29",
        "-0x1.07a37a6760050p-29", "0x1.513549defe93bp-29", "0x1.72003160ece48p-26",
        "0x1.5a5b66df43bd0p-30", "0x1.0037d88d27991p-30", "0x1.fafc86fde5ebcp-31",
        "0x1.0037d88d6af4cp-30", "0x1.9080e5e66be34p-29", "-0x1.3803b1ab56d7cp-33",
        "0x1.fafc86ef2d80ep-31", "-0x1.3803b2158d842p-33", "0x1.addfa1ff145b9p-26",
        "0x1.bd6327b7b83bdp-30", "0x1.2d8ea46893a8bp-31", "0x1.2b5eb8ac5c45fp-28",
        "0x1.2d8ea469dd5a1p-31", "0x1.8062e77ed0531p-29", "0x1.115d71b3a1af9p-29",
        "0x1.2b5eb8ac22d14p-28", "0x1.115d71b2cfea3p-29", "0x1.b7514037181d9p-26",
        "0x1.bd6327c3c6e4bp-30", "-0x1.2d8ea472a33b2p-31", "-0x1.2b5eb8ba659e3p-28",
        "-0x1.2d8ea47609ea5p-31", "0x1.8062e77f1dec2p-29", "0x1.115d71bbb41fap-29",
        "-0x1.2b5eb8b9f9854p-28", "0x1.115d71b71a0edp-29", "0x1.b7514045dd691p-26",
        "0x1.5a5b66e158baap-30", "-0x1.0037d8945dc6ep-30", "-0x1.fafc86a1a6123p-31",
        "-0x1.0037d8947d654p-30", "0x1.9080e5f06735fp-29", "-0x1.3803b28788fcfp-33",
        "-0x1.fafc86943027ep-31", "-0x1.3803b32dfac47p-33", "0x1.addfa1fb1d0c9p-26",
    ],
}


def _hex(a):
    return [float(v).hex() for v in np.asarray(a).ravel()]


@pytest.fixture(scope="module")
def full(cfg):
    return cal.extremal_configurations(cfg.geometry, cfg.camera)


@pytest.fixture(scope="module")
def occluded_cfg(cfg):
    return dataclasses.replace(cfg, camera=dataclasses.replace(cfg.camera, model_occlusions=True))


@pytest.fixture(scope="module")
def partial(occluded_cfg):
    return cal.extremal_configurations(occluded_cfg.geometry, occluded_cfg.camera)


def test_fully_visible_numbers_are_unchanged_bit_for_bit(full):
    amp = np.deg2rad(0.05)
    e = cal.kinematic_edges(full, amp, np.random.default_rng(7))
    assert hashlib.sha256(np.ascontiguousarray(e).tobytes()).hexdigest() == EDGES_SHA256
    lin = run_repetition(full, "linear", amp, 7, 3)
    ref = run_repetition(full, "refined", amp, 7, 3)
    got = {"lin_p_CA": lin["p_CA"], "lin_std": lin["p_CA_std"], "ref_p_CA": ref["p_CA"], "ref_std": ref["p_CA_std"],
           "ref_dq": ref["joint_offsets_m"], "crlb_lin": cal.crlb_linear(full, amp), "crlb_ref": cal.crlb_refined(full, amp)}
    for key, value in got.items():
        assert _hex(value) == REFERENCE[key], key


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
    rng = np.random.default_rng(3)  # the one measurement function gives the same draws (NaN where hidden)
    seq = np.stack([measure_leg_edges(occluded_cfg.geometry, occluded_cfg.camera, X, amp, rng).edges for X in partial.X_WE])
    assert np.all(np.isnan(seq[~seen])) and np.array_equal(seq[seen], on[seen])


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
