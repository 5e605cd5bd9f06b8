"""Condition (35) and (36) of the 2006 paper computed another way: D_inv from finite differences of the leg
lengths under a camera twist, not from eq. (13); away from perfect calibration, where the margins are not
identities."""
import numpy as np
import pytest

from legvision.analysis import stability as st
from legvision.models.config import load_config


def _fd_inverse_jacobian(A_C: np.ndarray, B_C: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """d q / d tau_c (6x6) by central differences: the platform points move with dB/dt = -V - Omega x B (the
    twist convention of models/vision_kinematics.py), the base points A stay."""
    def lengths(tau):
        V, W = tau[:3], tau[3:]
        return np.linalg.norm(B_C + (-V - np.cross(W, B_C)) - A_C, axis=1)

    return np.stack([(lengths(h * e) - lengths(-h * e)) / (2 * h) for e in np.eye(6)], axis=1)


def _sym_min_eig(P: np.ndarray) -> float:
    return float(np.linalg.eigvalsh(0.5 * (P + P.T))[0])


@pytest.mark.parametrize("error_mm", [40.0, 120.0])
def test_condition_35_is_estimated_times_true_inverse_against_finite_differences(error_mm):
    cfg = load_config()
    g, cam = cfg.geometry, cfg.camera
    rng = np.random.default_rng(11)
    R, p = st.sample_reachable_poses(g, st.default_box(g), 5, rng)
    true = st.legs_in_camera(g, cam, R, p)
    p_CA_hat = true.p_CA + 1e-3 * error_mm * st.perturbation_directions(rng, 1)[0]
    u_d = np.broadcast_to(true.u_C[0], true.u_C.shape)
    margins = st.condition_margins(true, true.u_C, p_CA_hat, true.q, u_d)
    for k in range(len(p)):
        B_C = true.p_CA[k] + true.q[k][:, None] * true.u_C[k]
        D = _fd_inverse_jacobian(true.p_CA[k], B_C)
        # The controller's model: legs through ^cA_hat_i along the measured u_i, with the encoder lengths.
        D_hat = _fd_inverse_jacobian(p_CA_hat[k], p_CA_hat[k] + true.q[k][:, None] * true.u_C[k])
        expected = _sym_min_eig(D_hat @ np.linalg.inv(D))  # eq. (35): D_hat D^+, in that order
        assert margins["35"][k] == pytest.approx(expected, abs=1e-6)
        swapped = _sym_min_eig(np.linalg.inv(D) @ D_hat)
        assert abs(swapped - expected) > 1e-3  # the order matters here, so the check above can fail


def test_conditions_hold_at_small_and_fail_at_large_calibration_error():
    """Below the robustness radius (about 100 mm, docs/stability.md) (35)-(36) hold at every sampled pose, far above
    it they fail somewhere: the margins are not constants."""
    cfg = load_config()
    g, cam = cfg.geometry, cfg.camera
    rng = np.random.default_rng(4)
    R, p = st.sample_reachable_poses(g, st.default_box(g), 40, rng)
    true = st.legs_in_camera(g, cam, R, p)
    goal = cfg.goal_pose()
    u_d = np.broadcast_to(st.legs_in_camera(g, cam, goal.R[None], goal.p[None]).u_C, true.u_C.shape)
    directions = st.perturbation_directions(rng, 8)
    small = st.worst_margin_for_error(true, true.u_C, true.q, u_d, directions, 0.02)
    large = st.worst_margin_for_error(true, true.u_C, true.q, u_d, directions, 0.4)
    assert 0.0 < small["35"] < 1.0 - 1e-3 and 0.0 < small["36"] < 1.0 - 1e-3
    assert min(large["35"], large["36"]) < 0.0
