"""`LegServoController`: the leg-direction visual servo of the 2006 paper (eq. 20, 27, 29-32).

The mathematics lives in models.vision_kinematics; this module only chooses the legs, keeps the
last valid directions and holds the command between camera samples. The ^cA_i estimate and the
gain schedule are numeric parameters of the context: one built controller serves many runs.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.containers import namedview
from pydrake.systems.framework import BasicVector, LeafSystem

from legvision.models.constrained_servo import (
    ConstrainedServoLaw,
    ServoLimits,
    servo_problem,
    singularity_measure_and_gradient,
)
from legvision.models.errors import ConfigError, KinematicsError
from legvision.models.gain import GainSchedule
from legvision.models.hexapod import HexapodGeometry
from legvision.models.so3 import skew
from legvision.models.vision_kinematics import leg_errors, leg_velocity_command, servo_twist

# The `servo_status` output: ServoStatus(code, legs_used, gain), code one of STATUS_*.
ServoStatus = namedview("ServoStatus", ["code", "legs_used", "gain"])
STATUS_OK = 0.0
STATUS_TOO_FEW_LEGS = 1.0  # fewer than three valid servoed legs: safe stop
STATUS_SINGULAR = 2.0  # N^T rank-deficient: safe stop
STATUS_BLOCKED = 3.0  # qp law: no admissible twist reduces the error (the constraints): stop
LAWS = ("classic", "qp")
# The `qp_status` output: solve time (s), active constraint rows, share of the requested error rate achieved.
QpStatus = namedview("QpStatus", ["solve_time_s", "active", "progress"])


@dataclass(frozen=True)
class ServoStep:
    """One evaluation of the control law: q_dot (6), E (6, 3) (zeros off the servoed valid legs), tau_c (6), status, legs used, lambda."""

    q_dot: np.ndarray
    E: np.ndarray
    tau_c: np.ndarray
    status: float
    legs_used: int
    gain: float
    solve_time_s: float = 0.0
    active_constraints: int = 0
    progress: float = 1.0


def check_leg_selection(legs) -> tuple[int, ...]:
    """Distinct leg indices in 0..5, at least three (necessary condition 1 of the 2006 paper)."""
    legs = tuple(int(i) for i in legs)
    if len(set(legs)) != len(legs) or any(not 0 <= i <= 5 for i in legs):
        raise ConfigError(f"legs: expected distinct leg indices in 0..5, got {list(legs)}")
    if len(legs) < 3:
        raise ConfigError(f"legs: at least three legs are needed to control the platform (necessary condition 1), got {list(legs)}")
    return legs


def gain_vector(gain) -> np.ndarray:
    """A GainSchedule (or a number: constant lambda) as the controller's `gain` parameter (5)."""
    g = gain if isinstance(gain, GainSchedule) else GainSchedule(float(gain))
    v = np.array([g.gain, float(g.adaptive), g.gain_zero, g.gain_inf, g.slope_zero], dtype=float)
    if not (np.all(np.isfinite(v)) and g.gain > 0):
        raise ConfigError(f"gain must be positive, got {g.gain}")
    return v


def gain_schedule(v: np.ndarray) -> GainSchedule:
    return GainSchedule(float(v[0]), bool(v[1] > 0.5), float(v[2]), float(v[3]), float(v[4]))


def p_CA_vector(p_CA) -> np.ndarray:
    v = np.array(p_CA, dtype=float).reshape(18)
    if not np.all(np.isfinite(v)):
        raise ConfigError("p_CA_estimate must be six finite points")
    return v


def servo_step(u_C, u_desired_C, q, p_CA, servoed, gain: GainSchedule, u_desired_rate_C=None,
               law: ConstrainedServoLaw | None = None, limits: ServoLimits | None = None,
               singularity_measure: str = "N", q_stroke=None) -> ServoStep:
    """Eq. (20), (27), (29)-(32) on the legs where `servoed` is True; every leg's u_i enters D_inv.

    u_C, u_desired_C, p_CA: (6, 3); q: (6,) joint values (or q_med everywhere, the sensorless
    variant of Section IV-C); servoed: (6,) bool, the selected legs with a valid measurement.
    u_desired_rate_C: (6, 3) du_di/dt of a moving target (feed-forward u_i x du_di/dt), or None.
    law, limits: the constrained QP of models.constrained_servo instead of eq. (31), its stroke band
    applied to the measured leg lengths `q_stroke` (default q). Fewer than three servoed legs, a
    rank-deficient N^T or (qp) no admissible twist that reduces the error give a zero command and a
    status flag.
    """
    E = np.zeros((6, 3))
    zero = np.zeros(6)
    n = int(np.count_nonzero(servoed))
    if n < 3:
        return ServoStep(zero, E, zero, STATUS_TOO_FEW_LEGS, n, 0.0)
    E[servoed] = leg_errors(u_C[servoed], u_desired_C[servoed])
    lam = gain(float(np.max(np.abs(E))))  # ||E||_inf, as ViSP's vpAdaptiveGain(vpColVector)
    N_T, r, D_inv = servo_problem(u_C, u_desired_C, q, p_CA, servoed, lam, u_desired_rate_C)
    try:
        tau_c = servo_twist(N_T, r, 1.0)  # eq. (31) with r = lambda E (+ the target's rate)
    except KinematicsError:
        return ServoStep(zero, E, zero, STATUS_SINGULAR, n, lam)
    if law is None:
        return ServoStep(leg_velocity_command(D_inv, tau_c), E, tau_c, STATUS_OK, n, lam)
    singularity = None
    if limits.min_singularity > 0:
        singularity = singularity_measure_and_gradient(singularity_measure, u_C, u_desired_C, q, p_CA, servoed)
    sol = law.solve(N_T, r, D_inv, q if q_stroke is None else q_stroke, limits, singularity)
    status = STATUS_BLOCKED if sol.blocked else STATUS_OK
    return ServoStep(leg_velocity_command(D_inv, sol.tau_c), E, sol.tau_c, status, n, lam,
                     sol.solve_time_s, sol.active, sol.progress)


def classic_servo_step(u_C, u_desired_C, q, p_CA, servoed, gain: GainSchedule, rcond: float = 1e-9) -> ServoStep:
    """`servo_step` for the classic law without a target rate (eq. 20, 27, 29-32), in fewer array operations: the
    per-sample path of the controller. Equal to servo_step to rounding (the same statuses; q_dot, E, tau_c to
    ~1e-12 relative): with S = [u_di]x, e_i = u_i x u_di = -S u_i (eq. 20) and N_i^T = -[u_di]x M_i^T =
    (1/q_i)[K_i, -K_i [B_i]x], K_i = S (I - u_i u_i^T) = S - (S u_i) u_i^T, B_i = A_i + q_i u_i (eq. 27, 29);
    tau_c = -(N^T)^+ lambda E by the SVD and rank test of models.vision_kinematics.servo_twist (eq. 31);
    q_dot_i = -u_i . (v + omega x A_i), D_inv tau_c of eq. (13) for every leg (eq. 32).
    """
    n = int(np.count_nonzero(servoed))
    zero = np.zeros(6)
    if n < 3:
        return ServoStep(zero, np.zeros((6, 3)), zero, STATUS_TOO_FEW_LEGS, n, 0.0)
    every = n == 6
    u, ud, A, qs = (u_C, u_desired_C, p_CA, q) if every else (u_C[servoed], u_desired_C[servoed], p_CA[servoed], q[servoed])
    S = skew(ud)
    c = (S @ u[:, :, None])[:, :, 0]  # u_di x u_i
    E = -c if every else np.zeros((6, 3))
    if not every:
        E[servoed] = -c
    lam = gain(float(np.abs(c).max()))
    K = S - c[:, :, None] * u[:, None, :]
    N_T = np.empty((n, 3, 6))
    N_T[:, :, :3] = K
    N_T[:, :, 3:] = -K @ skew(A + qs[:, None] * u)
    N_T /= qs[:, None, None]
    U, sv, Vt = np.linalg.svd(N_T.reshape(3 * n, 6), full_matrices=False)
    if sv[-1] < rcond * max(sv[0], 1e-300):
        return ServoStep(zero, E, zero, STATUS_SINGULAR, n, lam)
    tau_c = (Vt.T @ ((U.T @ (lam * c.reshape(-1))) / sv))  # -(N^T)^+ lambda E, E = -c
    w0, w1, w2 = tau_c[3:]
    W = np.array([[0.0, -w2, w1], [w2, 0.0, -w0], [-w1, w0, 0.0]])
    q_dot = -np.add.reduce(u_C * (tau_c[:3] + p_CA @ W.T), axis=1)
    return ServoStep(q_dot, E, tau_c, STATUS_OK, n, lam)


class LegServoController(LeafSystem):
    """The control law q_dot = -lambda D_inv (N^T)^+ E (eq. 32), sampled at the camera rate.

    Args:
        p_CA_estimate: (6, 3) default of the `p_CA_estimate` parameter: the attachment points ^cA_i
            in C (true or calibrated).
        geometry: the hexapod (q_med = (q_min + q_max)/2 for the sensorless variant).
        gain: default of the `gain` parameter: a GainSchedule (or a number: constant lambda).
        legs: the servoed legs (at least three); the others are observed, not servoed, but their
            u_i still enter D_inv.
        use_joint_sensors: False uses q_med instead of q_i in eq. (27) (the `leg_lengths` input is
            then ignored).
        rate_hz: update rate (the camera's); the command is held between updates.
        latency_s: the update happens latency_s after each camera sample (0 < latency < period),
            so that it uses the sample taken at the same tick rather than the previous one.
        law: "classic" (eq. 31) or "qp" (the constrained least squares of models.constrained_servo,
            docs/constrained_servo.md).
        limits: the qp law's ServoLimits (stroke band, leg speed, singularity bound); its period is
            replaced by the controller's. The band acts on the encoders' leg lengths.
        qp_solver, singularity_measure: the qp law's Drake solver and singularity measure ("N" or "D_inv").

    Inputs `leg_directions` (18), `leg_validity` (6), `desired_leg_directions` (18), `leg_lengths`
    (6) and, optional, `desired_leg_direction_rates` (18: du_di/dt of a moving target, for the
    feed-forward term; unconnected = a fixed target). Outputs (held state): `leg_velocity_command`
    (6, m/s), `servo_error` (18 = E of eq. 20, zeros for legs not servoed or not valid),
    `camera_twist` (6, tau_c of eq. 31), `servo_status` (3: ServoStatus code (STATUS_*), legs used,
    lambda) and `qp_status` (3: QpStatus; 0, 0, 1 for the classic law). The QP's warm start (its
    last solution) is a solver hint kept in the law object, not in the context: it changes the
    solve time, not the command beyond the solver's tolerance. A leg whose measurement is
    invalid keeps its last valid direction in D_inv (the desired one before any valid sample) and
    leaves E and N. Context parameters: `set_p_CA_estimate`, `set_gain`.
    """

    def __init__(self, p_CA_estimate, geometry: HexapodGeometry, gain=1.0, legs=range(6),
                 use_joint_sensors: bool = True, rate_hz: float = 50.0, latency_s: float = 1e-3,
                 law: str = "classic", limits: ServoLimits | None = None, qp_solver: str = "osqp",
                 singularity_measure: str = "N"):
        super().__init__()
        self._p_CA_index = self.DeclareNumericParameter(BasicVector(p_CA_vector(p_CA_estimate)))
        self._gain_index = self.DeclareNumericParameter(BasicVector(gain_vector(gain)))
        self._selected = np.zeros(6, dtype=bool)
        self._selected[list(check_leg_selection(legs))] = True
        self._use_joint_sensors = bool(use_joint_sensors)
        self._q_med = np.full(6, geometry.q_median)
        self.period = 1.0 / float(rate_hz)
        if not 0.0 < latency_s < self.period:
            raise ConfigError(f"controller latency must lie in (0, {self.period}) s, got {latency_s}")
        if law not in LAWS:
            raise ConfigError(f"controller law must be one of {', '.join(LAWS)}, got {law!r}")
        if law == "qp" and limits is None:
            raise ConfigError("the qp law needs its limits (stroke band, leg speed)")
        self._law = ConstrainedServoLaw(qp_solver) if law == "qp" else None
        self._limits = None if limits is None else ServoLimits(limits.q_min, limits.q_max, limits.margin,
                                                               limits.max_speed, self.period, limits.min_singularity)
        self._singularity_measure = singularity_measure
        self._directions_port = self.DeclareVectorInputPort("leg_directions", 18)
        self._validity_port = self.DeclareVectorInputPort("leg_validity", 6)
        self._desired_port = self.DeclareVectorInputPort("desired_leg_directions", 18)
        self._lengths_port = self.DeclareVectorInputPort("leg_lengths", 6)
        self._rates_port = self.DeclareVectorInputPort("desired_leg_direction_rates", 18)
        self._command_index = self.DeclareDiscreteState(6)
        self._error_index = self.DeclareDiscreteState(18)
        self._twist_index = self.DeclareDiscreteState(6)
        self._status_index = self.DeclareDiscreteState(3)
        self._qp_index = self.DeclareDiscreteState(np.array([0.0, 0.0, 1.0]))
        self._last_u_index = self.DeclareDiscreteState(18)  # zeros = no valid sample yet
        self.DeclareStateOutputPort("leg_velocity_command", self._command_index)
        self.DeclareStateOutputPort("servo_error", self._error_index)
        self.DeclareStateOutputPort("camera_twist", self._twist_index)
        self.DeclareStateOutputPort("servo_status", self._status_index)
        self.DeclareStateOutputPort("qp_status", self._qp_index)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, latency_s, self._update)

    def set_p_CA_estimate(self, context, p_CA_estimate) -> None:
        """Set this run's ^cA_i estimate (6, 3) in `context` (this system's own context)."""
        context.get_mutable_numeric_parameter(self._p_CA_index).SetFromVector(p_CA_vector(p_CA_estimate))

    def set_gain(self, context, gain) -> None:
        """Set this run's gain schedule (a GainSchedule or a number) in `context`."""
        context.get_mutable_numeric_parameter(self._gain_index).SetFromVector(gain_vector(gain))

    def p_CA_estimate(self, context) -> np.ndarray:
        return context.get_numeric_parameter(self._p_CA_index).get_value().reshape(6, 3).copy()

    def gain(self, context) -> GainSchedule:
        return gain_schedule(context.get_numeric_parameter(self._gain_index).get_value())

    def _update(self, context, discrete_state):
        u = self._directions_port.Eval(context).reshape(6, 3)
        valid = self._validity_port.Eval(context) > 0.5
        u_d = self._desired_port.Eval(context).reshape(6, 3)
        last = context.get_discrete_state(self._last_u_index).get_value().reshape(6, 3)
        if valid.all():
            u_used = u
        else:
            known = np.where(np.any(last != 0.0, axis=1)[:, None], last, u_d)
            u_used = np.where(valid[:, None], u, known)
        q = self._lengths_port.Eval(context) if self._use_joint_sensors else self._q_med
        p_CA = context.get_numeric_parameter(self._p_CA_index).get_value().reshape(6, 3)
        rates = self._rates_port.Eval(context).reshape(6, 3) if self._rates_port.HasValue(context) else None
        if self._law is None and rates is None:
            step = classic_servo_step(u_used, u_d, q, p_CA, self._selected & valid, self.gain(context))
        else:
            q_stroke = None
            if self._law is not None and not self._use_joint_sensors:
                q_stroke = self._lengths_port.Eval(context)  # the band needs the encoders even without eq. (27)'s q_i
            step = servo_step(u_used, u_d, q, p_CA, self._selected & valid, self.gain(context), rates,
                              self._law, self._limits, self._singularity_measure, q_stroke)
        discrete_state.set_value(self._command_index, step.q_dot)
        discrete_state.set_value(self._error_index, step.E.reshape(18))
        discrete_state.set_value(self._twist_index, step.tau_c)
        discrete_state.set_value(self._status_index, np.array([step.status, step.legs_used, step.gain]))
        if self._law is not None:
            discrete_state.set_value(self._qp_index, np.array([step.solve_time_s, step.active_constraints, step.progress]))
        discrete_state.set_value(self._last_u_index, u_used.reshape(18))
