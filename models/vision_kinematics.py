"""Vision-based kinematics and the leg-direction servo law in the camera frame (2006 paper, II-D, IV).

Twist convention: tau_c = (V, Omega) is the camera (= base) twist relative to the platform,
expressed in C at the optical centre, the "dual operating mode" of Section II-C. The platform's
spatial twist relative to the camera is therefore -tau_c: a platform point P moves with
dP/dt = -V - Omega x P.
"""
from __future__ import annotations

import numpy as np

from legvision.models.errors import KinematicsError
from legvision.models.so3 import cross, skew


def inverse_differential_kinematics(u_C: np.ndarray, p_CA: np.ndarray) -> np.ndarray:
    """Eq. (13)-(14) in the camera frame: D_inv = -[u_i^T, (A_i x u_i)^T], q_dot = D_inv tau_c.

    Depends only on the leg directions u_i and the attachment points A_i. Shape (..., n, 6).
    """
    return -np.concatenate([u_C, cross(p_CA, u_C)], axis=-1)


def interaction_matrices_M(u_C: np.ndarray, p_CA: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Eq. (27): M_i^T = -(1/q_i)(I - u_i u_i^T)[I, -[A_i + q_i u_i]x], with u_i_dot = M_i^T tau_c.

    u_C, p_CA: (..., n, 3); q: (..., n) or a scalar (q_med for the sensorless variant). Returns (..., n, 3, 6).
    """
    u_C = np.asarray(u_C, dtype=float)
    q = np.broadcast_to(np.asarray(q, dtype=float), u_C.shape[:-1])
    P = np.eye(3) - u_C[..., :, None] * u_C[..., None, :]
    p_CB = p_CA + q[..., None] * u_C
    right = np.concatenate([np.broadcast_to(np.eye(3), P.shape), -skew(p_CB)], axis=-1)
    return -(P @ right) / q[..., None, None]


def interaction_matrices_N(M_T: np.ndarray, u_desired_C: np.ndarray) -> np.ndarray:
    """Section IV-C: N_i^T = -[u_di]x M_i^T, so that e_i_dot = N_i^T tau_c (eq. 29). Shape (..., n, 3, 6)."""
    return -skew(u_desired_C) @ M_T


def stack_rows(blocks: np.ndarray) -> np.ndarray:
    """(..., n, 3, 6) -> (..., 3n, 6): the stacked N^T of eq. (29)."""
    return blocks.reshape(blocks.shape[:-3] + (-1, blocks.shape[-1]))


def leg_errors(u_C: np.ndarray, u_desired_C: np.ndarray) -> np.ndarray:
    """Eq. (20): e_i = u_i x u_di (geodesic error). Shape (..., n, 3)."""
    return cross(u_C, u_desired_C)


def target_error_rate(u_C: np.ndarray, u_desired_rate_C: np.ndarray) -> np.ndarray:
    """The part of de_i/dt due to a moving target (eq. 20 differentiated at fixed u_i): u_i x du_di/dt. (..., n, 3).

    With it the error dynamics are E_dot = N^T tau_c + dE/dt|_u, and tau_c = -(N^T)^+ (lambda E + dE/dt|_u)
    restores E_dot = -lambda E about the moving target (the feed-forward term).
    """
    return np.cross(u_C, u_desired_rate_C)


def adaptive_gain(error_norm: float, gain_zero: float, gain_inf: float, slope_zero: float) -> float:
    """ViSP's vpAdaptiveGain: lambda(x) = (l0 - linf) exp(-l0' x / (l0 - linf)) + linf.

    gain_zero = lambda(0), gain_inf = lambda(inf), slope_zero = -lambda'(0) > 0.
    """
    if gain_zero == gain_inf:
        return gain_zero
    a = gain_zero - gain_inf
    return a * np.exp(-slope_zero * error_norm / a) + gain_inf


def servo_twist(N_T: np.ndarray, E: np.ndarray, gain: float, rcond: float = 1e-9) -> np.ndarray:
    """Eq. (31): tau_c = -lambda (N^T)^+ E, with N^T (3n, 6) and E (3n,)."""
    U, s, Vt = np.linalg.svd(N_T, full_matrices=False)
    if s[-1] < rcond * max(s[0], 1e-300) or N_T.shape[0] < 6:
        raise KinematicsError(
            f"the interaction matrix N^T has rank < 6 (smallest singular value {s[-1]:.2e}): "
            "singular configuration of the control law, or fewer than three legs"
        )
    return -gain * (Vt.T @ ((U.T @ E) / s))


def leg_velocity_command(D_inv: np.ndarray, tau_c: np.ndarray) -> np.ndarray:
    """Eq. (32): q_dot = D_inv tau_c (eq. 12 in the camera frame)."""
    return D_inv @ tau_c


def platform_twist_from_camera_twist(tau_c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(omega, v_O): the platform's spatial twist relative to C (at C's origin), which is -tau_c."""
    return -np.asarray(tau_c[3:]), -np.asarray(tau_c[:3])
