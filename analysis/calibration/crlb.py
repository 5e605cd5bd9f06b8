"""Cramer-Rao lower bounds of the linear and the bundle parameterizations (Gaussian noise of the covariance of Section VI-A)."""
from __future__ import annotations

import numpy as np

from legvision.analysis.calibration.bundle import (
    _is_fast,
    analytic_normal_blocks,
    central_difference_normal_blocks,
    _BundleModel,
    _global_covariance,
    _jacobians,
    _normal_blocks,
    _PerLegModel,
    _schur,
)
from legvision.models.calibration_problem import CalibrationProblem, noise_sigma
from legvision.models.hexapod import inverse_kinematics


def crlb_refined(problem: CalibrationProblem, amplitude_rad: float, implementation: str = "fast") -> np.ndarray:
    """CRLB (6, 3, 3) of ^cA_i for the bundle parameterization at the true parameters (implementation: see estimate_refined)."""
    if amplitude_rad == 0.0:
        return np.zeros((6, 3, 3))
    g, X_CW = problem.geometry, problem.camera.X_CW
    X_CE = [X_CW @ X for X in problem.X_WE]
    p_CA = problem.p_CA_true
    # Express everything with E := C at configuration 0: B in that frame, poses relative to it.
    B = X_CE[0].apply(g.p_EB)
    rel = [X @ X_CE[0].inverse() for X in X_CE]
    R = np.stack([X.R for X in rel])
    t = np.stack([X.p for X in rel])
    model = _BundleModel(problem.exact_edges, problem.q, g.leg_radius, noise_sigma(amplitude_rad), visible=problem.visible)
    x = np.concatenate([p_CA.ravel(), B.ravel(), np.zeros(6)])
    fixed = np.zeros(problem.n, dtype=bool)
    fixed[0] = True
    r = model.residual(x, R, t)
    fast = _is_fast(implementation)
    normal = analytic_normal_blocks if fast else central_difference_normal_blocks
    U, V, W, _, _ = normal(model, x, R, t, r, fixed)
    S, _ = _schur(U, V, W, fixed, fast=fast)
    return _global_covariance(S)


def crlb_linear(problem: CalibrationProblem, amplitude_rad: float) -> np.ndarray:
    """CRLB (6, 3, 3) of ^cA_i when each leg's direction is free in each configuration (eq. 37-39 model)."""
    if amplitude_rad == 0.0:
        return np.zeros((6, 3, 3))
    model = _PerLegModel(problem.exact_edges, problem.geometry.leg_radius, noise_sigma(amplitude_rad), problem.visible)
    U_C = np.stack([problem.camera.X_CW.rotate(inverse_kinematics(problem.geometry, X)[1]) for X in problem.X_WE])
    x = problem.p_CA_true.ravel()
    fixed = np.zeros(problem.n, dtype=bool)
    r = model.residual(x, U_C, None)
    J_g, J_l = _jacobians(model, x, U_C, None)
    U, V, W, _, _ = _normal_blocks(J_g, J_l, r, fixed)
    S, _ = _schur(U, V, W, fixed, fast=False)  # as before issue 16, bit for bit (computed once per campaign)
    return _global_covariance(S)


def crlb(method: str, problem: CalibrationProblem, amplitude_rad: float) -> np.ndarray:
    return crlb_linear(problem, amplitude_rad) if method == "linear" else crlb_refined(problem, amplitude_rad)


def rms_point_error_bound(cov: np.ndarray) -> float:
    """sqrt(mean_i trace(cov_i)): the RMS of ||A_i_hat - A_i|| an estimator with covariance cov reaches."""
    return float(np.sqrt(np.mean(np.trace(cov, axis1=-2, axis2=-1))))
