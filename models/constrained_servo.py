"""The constrained leg-direction servo: the classic law's least-squares form (eq. 31) as a QP with limits.

At each update the camera twist tau_c minimizes

    ||N^T tau_c + r||^2 + rho ||tau_c||^2,      r = lambda E + dE/dt|_u  (eq. 20 with a moving target)

subject to, over the next period T (q_dot = D_inv tau_c, eq. 13/32):

    every leg inside [q_min + margin, q_max - margin]:   q + T q_dot within the band
    every leg speed inside the actuators' limit:          |q_dot_i| <= v_max
    optionally a singularity distance s (the inverse condition number of N^T or D_inv):
                                                          s + T grad_s . tau_c >= s_min   (linearized)

A leg already inside the margin band (the start at the stop) may stay but not go deeper, and a
singularity distance already below s_min may not decrease: tau_c = 0 is always feasible. Without an
active constraint the minimizer is -(N^T)^+ r, the classic command (eq. 31), up to rho.

The QP is built once with Drake's MathematicalProgram; each update changes its coefficients and
warm starts from the previous solution.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver, SolverOptions

from legvision.models.errors import ConfigError
from legvision.models.vision_kinematics import (
    interaction_matrices_M,
    interaction_matrices_N,
    inverse_differential_kinematics,
    leg_errors,
    stack_rows,
    target_error_rate,
)

SOLVERS = {"osqp": OsqpSolver, "clarabel": ClarabelSolver}
# Below this share of the requested error rate ||r||^2 that the QP can achieve, the law is blocked
# (no admissible twist reduces the error): it stops instead of creeping or oscillating.
BLOCKED_PROGRESS = 1e-2
# A constraint row is reported active when its value is this close (relative to the period's motion) to a bound.
ACTIVE_TOL = 1e-5


@dataclass(frozen=True)
class ServoLimits:
    """The constraints of the QP: stroke [q_min, q_max] with a margin (m), leg speed limit (m/s), the period T (s),
    and the optional lower bound on the singularity distance (0: none)."""

    q_min: float
    q_max: float
    margin: float
    max_speed: float
    period: float
    min_singularity: float = 0.0

    def speed_bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bounds on q_dot (6,): the stroke band reached in one period, and the speed limit; they contain 0."""
        low_band = np.minimum(self.q_min + self.margin, q)
        high_band = np.maximum(self.q_max - self.margin, q)
        low = np.maximum(-self.max_speed, (low_band - q) / self.period)
        high = np.minimum(self.max_speed, (high_band - q) / self.period)
        return low, high


@dataclass(frozen=True)
class QpSolution:
    """tau_c (6), whether it is `blocked` (no progress possible), the active constraint rows, the requested-rate share
    achieved, the solve time (s) and the solver's iterations (None where the solver does not tell)."""

    tau_c: np.ndarray
    blocked: bool
    active: int
    progress: float
    solve_time_s: float
    iterations: int | None


def singularity_distance(N_T: np.ndarray) -> float:
    """sigma_min / sigma_max of a stacked interaction matrix (the measures of `legvision singularity`)."""
    s = np.linalg.svd(N_T, compute_uv=False)
    return float(s[-1] / s[0]) if s[0] > 0 else 0.0


def singularity_measure_and_gradient(measure: str, u_C, u_desired_C, q, p_CA, servoed, h: float = 1e-6):
    """s and ds/dtau_c (6,) for measure "N" (N^T of the servoed legs, eq. 29) or "D_inv" (eq. 13), at u_C, q.

    The gradient follows the first-order motion of the state under tau_c: u_i_dot = M_i^T tau_c (eq. 27),
    q_dot = D_inv tau_c (eq. 13), by central differences along the six unit twists.
    """
    M_T = interaction_matrices_M(u_C, p_CA, q)
    D_inv = inverse_differential_kinematics(u_C, p_CA)

    def value(u, qq):
        if measure == "D_inv":
            return singularity_distance(inverse_differential_kinematics(u, p_CA))
        M = interaction_matrices_M(u[servoed], p_CA[servoed], qq[servoed])
        return singularity_distance(stack_rows(interaction_matrices_N(M, u_desired_C[servoed])))

    def moved(tau, step):
        u = u_C + step * (M_T @ tau)
        return u / np.linalg.norm(u, axis=1, keepdims=True), q + step * (D_inv @ tau)

    grad = np.empty(6)
    for k in range(6):
        tau = np.zeros(6)
        tau[k] = 1.0
        grad[k] = (value(*moved(tau, h)) - value(*moved(tau, -h))) / (2 * h)
    return value(u_C, q), grad


class ConstrainedServoLaw:
    """The QP of this module's docstring, built once; `solve` updates it and warm starts from the last solution.

    Args:
        solver: "osqp" or "clarabel" (both ship with Drake).
        regularization: rho relative to the mean squared singular value of N^T (keeps the Hessian positive
            definite; shifts the unconstrained solution by ~rho cond(N^T)^2, far below the solver tolerance).
        warm_start: start each solve from the last solution (False: from zero; for the solver comparison).
    """

    def __init__(self, solver: str = "osqp", regularization: float = 1e-10, warm_start: bool = True):
        if solver not in SOLVERS:
            raise ConfigError(f"QP solver must be one of {', '.join(SOLVERS)}, got {solver!r}")
        self.solver_name = solver
        self._solver = SOLVERS[solver]()
        if not self._solver.available():
            raise ConfigError(f"the QP solver {solver} is not available in this Drake build")
        self._rho = float(regularization)
        self._prog = MathematicalProgram()
        self._x = self._prog.NewContinuousVariables(6, "tau_c")
        self._cost = self._prog.AddQuadraticCost(np.eye(6), np.zeros(6), self._x, is_convex=True)
        self._legs = self._prog.AddLinearConstraint(np.eye(6), -np.ones(6), np.ones(6), self._x)
        self._singular = self._prog.AddLinearConstraint(np.zeros((1, 6)), [-np.inf], [np.inf], self._x)
        self._options = SolverOptions()
        if solver == "osqp":
            # Tight tolerances; polishing off (OSQP 1.x prints a line per solve when it has nothing to polish).
            for name, value in (("eps_abs", 1e-9), ("eps_rel", 1e-9), ("max_iter", 20000), ("verbose", 0), ("polishing", 0)):
                self._options.SetOption(OsqpSolver.id(), name, value)
        self._last = np.zeros(6)
        self._warm_start = bool(warm_start)

    def solve(self, N_T: np.ndarray, r: np.ndarray, D_inv: np.ndarray, q: np.ndarray, limits: ServoLimits,
              singularity: tuple[float, np.ndarray] | None = None) -> QpSolution:
        """min ||N^T tau + r||^2 + rho ||tau||^2 under `limits`; `singularity` = (s, ds/dtau) when bounded."""
        N_T, r = np.asarray(N_T, dtype=float), np.asarray(r, dtype=float)
        scale = float(np.sum(N_T * N_T)) / 6.0
        Q = 2.0 * (N_T.T @ N_T + self._rho * scale * np.eye(6))
        self._cost.evaluator().UpdateCoefficients(Q, 2.0 * N_T.T @ r, float(r @ r))
        low, high = limits.speed_bounds(np.asarray(q, dtype=float))
        self._legs.evaluator().UpdateCoefficients(D_inv, low, high)
        use_singularity = singularity is not None and limits.min_singularity > 0
        if use_singularity:
            s, grad = singularity
            bound = (min(limits.min_singularity, s) - s) / limits.period
            self._singular.evaluator().UpdateCoefficients(np.reshape(grad, (1, 6)), [bound], [np.inf])
        else:
            self._singular.evaluator().UpdateCoefficients(np.zeros((1, 6)), [-np.inf], [np.inf])
        start = time.perf_counter()
        result = self._solver.Solve(self._prog, self._last, self._options)
        elapsed = time.perf_counter() - start
        if not result.is_success():
            # tau = 0 is feasible, so a failure is numerical: stop rather than send an unverified command.
            return QpSolution(np.zeros(6), True, 0, 0.0, elapsed, None)
        tau = np.asarray(result.GetSolution(self._x), dtype=float)
        if self._warm_start:
            self._last = tau
        rr = float(r @ r)
        residual = N_T @ tau + r
        progress = 1.0 - float(residual @ residual) / rr if rr > 0 else 1.0
        q_dot = D_inv @ tau
        tol = ACTIVE_TOL * max(limits.max_speed, 1e-12)
        active = int(np.count_nonzero((q_dot - low < tol) | (high - q_dot < tol)))
        if use_singularity:
            active += int(float(np.dot(grad, tau)) - bound < tol)
        blocked = rr > 0 and progress < BLOCKED_PROGRESS
        details = result.get_solver_details()
        iterations = getattr(details, "iter", None) if self.solver_name == "osqp" else getattr(details, "iterations", None)
        return QpSolution(np.zeros(6) if blocked else tau, blocked, active, progress, elapsed, iterations)


def servo_problem(u_C, u_desired_C, q, p_CA, servoed, gain: float, u_desired_rate_C=None):
    """N^T (3n, 6) of the servoed legs, r = lambda E + dE/dt|_u (3n,) and D_inv (6, 6) of all legs (eq. 13, 20, 27, 29).

    The classic command is tau_c = -(N^T)^+ r (eq. 31); without a target rate r = lambda E.
    """
    E = leg_errors(u_C[servoed], u_desired_C[servoed])
    r = gain * E
    if u_desired_rate_C is not None:
        r = r + target_error_rate(u_C[servoed], u_desired_rate_C[servoed])
    M_T = interaction_matrices_M(u_C[servoed], p_CA[servoed], q[servoed])
    N_T = stack_rows(interaction_matrices_N(M_T, u_desired_C[servoed]))
    return N_T, r.reshape(-1), inverse_differential_kinematics(u_C, p_CA)
