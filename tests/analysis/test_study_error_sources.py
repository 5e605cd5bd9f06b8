"""The error-sources study: each point against what can be said without the loop."""
import numpy as np
import pytest

from legvision.analysis import studies
from legvision.analysis import study_error_sources as es
from legvision.analysis.stability import condition_matrices
from legvision.models.config import load_config


@pytest.fixture(scope="module")
def cfg():
    return load_config().with_overrides(["scenario.duration=4"])


def test_a_zero_error_is_the_unperturbed_tails_cell(cfg):
    """Magnitude 0 of any source is the tails study's cell at the same lambda T, noise, repetitions and seed."""
    reference = studies.tails_cell(cfg, studies.TailsCell(0.1, 0.05), 2, 0)
    for source in ("encoder-offset", "focal-length"):
        row = es.error_source_cell(cfg, es.ErrorSourceCell(source, 0.0), 0.05, 0.1, 2, 0)
        for key in ("tail_median_position_mm", "tail_max_position_mm", "tail_median_orientation_deg",
                    "calibration_max_component_error_mm_median"):
            assert row[key] == pytest.approx(reference[key], rel=1e-9, abs=1e-12)
        assert row["noise_free"]["final_position_error_mm"] < 1e-4 and row["calibration_bias_mm"] < 1e-9
        assert row["predicted"]["margin_34"] == pytest.approx(1.0, abs=1e-9)  # P34 = I when nothing is off


def test_a_millimetre_of_encoder_offset_is_harmless_and_a_camera_translation_changes_nothing(cfg):
    enc = es.error_source_cell(cfg, es.ErrorSourceCell("encoder-offset", 1.0), 0.05, 0.1, 2, 0)
    assert enc["noise_free"]["final_position_error_mm"] < 1e-3 and enc["noise_free"]["settled"]
    assert 0.95 < enc["predicted"]["margin_34"] < 1.0
    # A translation t: ^cA_hat = ^cA + t moves the reference point of the twist in D_hat and N_hat alike, so
    # P34 = D_hat N_hat^T+ N^T D^+ = I exactly while P35 = D_hat D^+ alone is not the identity.
    moved = es.error_source_cell(cfg, es.ErrorSourceCell("camera-translation", 50.0), 0.05, 0.1, 2, 0)
    assert moved["predicted"]["margin_34"] == pytest.approx(1.0, abs=1e-9)
    assert moved["predicted"]["margin_35"] < 0.99
    assert moved["noise_free"]["final_position_error_mm"] < 1e-4
    assert moved["predicted"]["predicted_final_position_error_mm"] < 1e-6


def test_p34_is_the_identity_for_a_shifted_reference_point(rng, cfg):
    """The algebra behind the translation case, on the matrices of eq. (34)-(36) at a random pose."""
    from legvision.analysis.stability import legs_in_camera
    from legvision.models.so3 import rotation_from_rpy

    g, cam = cfg.geometry, cfg.camera
    R = rotation_from_rpy(rng.uniform(-0.1, 0.1, size=(1, 3)))
    p = g.home_pose().p[None] + [[0.01, -0.02, 0.06]]
    true = legs_in_camera(g, cam, R, p)
    u_d = legs_in_camera(g, cam, R, p + [[0.0, 0.0, 0.02]]).u_C
    P = condition_matrices(true, true.u_C, true.p_CA + rng.normal(size=3) * 0.05, true.q, u_d)
    np.testing.assert_allclose(P["34"][0], np.eye(6), atol=1e-9)
    assert np.abs(P["35"][0] - np.eye(6)).max() > 1e-3


def test_a_turned_camera_biases_the_goal_as_the_equilibrium_predicts_unless_the_goal_is_taught(cfg):
    row = es.error_source_cell(cfg, es.ErrorSourceCell("camera-rotation", 1.0), 0.05, 0.1, 2, 0)
    loop, predicted = row["noise_free"]["final_position_error_mm"], row["predicted"]["predicted_final_position_error_mm"]
    assert loop > 1.0 and predicted == pytest.approx(loop, rel=0.01)
    assert row["noise_free_taught_goal"]["final_position_error_mm"] < 1e-3
    assert row["predicted_taught_goal_final_position_error_mm"] < 1e-6
    # Intrinsics act on the calibration too: a 2 % focal length error moves the calibrated A_i by about 2 % of their
    # ~1 m depth, yet the taught goal is reached.
    focal = es.error_source_cell(cfg, es.ErrorSourceCell("focal-length", 2.0), 0.05, 0.1, 2, 0)
    assert 10.0 < focal["calibration_bias_mm"] < 40.0
    assert focal["noise_free_taught_goal"]["final_position_error_mm"] < 1e-3


def test_perturbations_are_what_the_sources_say(cfg):
    cam = cfg.camera
    enc = es.perturbation_for(cfg, es.ErrorSourceCell("encoder-offset", 2.0), 0)
    np.testing.assert_allclose(np.abs(enc.encoder_offsets), 0.002)
    pp = es.perturbation_for(cfg, es.ErrorSourceCell("principal-point", 10.0), 0).camera
    assert np.hypot(pp.cx - cam.cx, pp.cy - cam.cy) == pytest.approx(10.0)
    turned = es.perturbation_for(cfg, es.ErrorSourceCell("camera-rotation", 2.0), 0).camera
    angle = np.rad2deg(np.arccos((np.trace(cam.X_WC.R.T @ turned.X_WC.R) - 1) / 2))
    assert angle == pytest.approx(2.0) and np.allclose(turned.X_WC.p, cam.X_WC.p)
    moved = es.perturbation_for(cfg, es.ErrorSourceCell("camera-translation", 30.0), 0).camera
    assert np.linalg.norm(moved.X_WC.p - cam.X_WC.p) == pytest.approx(0.03)
