"""Local stability of the servo loop at the goal: eigenvalues of the platform-pose error dynamics.

The loop model is kinematic: the legs follow the commanded velocities of eq. (32) exactly (the
actuator modes, which are fast, are left out) and the platform moves as the true robot does,
tau_c = D^-1 q_dot (eq. 12-13 with the TRUE ^cA_i). The controller uses the estimated ^cA_hat_i
in D_hat and N_hat^T (eq. 27, 31, 32) and the exact leg directions (noise is not a state).

State: the platform pose X_WE = (exp([w]x) R_goal, p_goal + v), x = (v, w) in m and rad.
 - continuous time: x_dot = f(x); A = df/dx by central differences at the goal; eigenvalues in s^-1.
   With a perfect calibration they are exactly -lambda (six times).
 - sampled, period T (camera rate, zero-order hold on q_dot): x_{k+1} = F(x_k), the legs move by
   T q_dot and the pose follows by forward kinematics; eigenvalues z of dF/dx are converted with
   ln(z)/T, which for the ideal loop is ln(1 - lambda T)/T (not -lambda: -lambda - lambda^2 T/2 - ...).
At the goal the continuous eigenvalues equal -lambda times those of P34 (eq. 34) at the goal:
P34 > 0 (positive symmetric part) implies they all have negative real parts.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import Simulator
from scipy.optimize import linear_sum_assignment

from legvision.analysis.stability import condition_margins, controller_leg_lengths, legs_in_camera, stacked_N_T
from legvision.diagrams.closed_loop import ClosedLoopDiagram, build_closed_loop, new_run_context
from legvision.models.errors import ConfigError, KinematicsError
from legvision.models.camera import CameraModel
from legvision.models.hexapod import HexapodGeometry, forward_kinematics, inverse_kinematics
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec, rotvec_from_rotation
from legvision.models.vision_kinematics import inverse_differential_kinematics, leg_errors, servo_twist


@dataclass(frozen=True)
class ServoLoop:
    """The kinematic closed loop of eq. (31)-(32) towards `goal`.

    Args:
        geometry, camera: the true robot and camera.
        goal: X_WE of the goal.
        p_CA_hat: (6, 3) the controller's ^cA_hat_i (None: the true ones).
        gain: lambda of eq. (28) (1/s).
        legs: the servoed legs (eq. 20 and 29); all six legs are actuated.
        use_joint_sensors: q_i in eq. (27), else q_med.
    """

    geometry: HexapodGeometry
    camera: CameraModel
    goal: Pose
    p_CA_hat: np.ndarray | None = None
    gain: float = 1.0
    legs: tuple = (0, 1, 2, 3, 4, 5)
    use_joint_sensors: bool = True

    def _legs_C(self, X_WE: Pose):
        q, u_W = inverse_kinematics(self.geometry, X_WE)
        X_CW = self.camera.X_CW
        return q, X_CW.rotate(u_W), X_CW.apply(self.geometry.p_WA)

    def leg_velocity_command(self, X_WE: Pose) -> np.ndarray:
        """Eq. (32): q_dot = -lambda D_hat N_hat^T+ E at pose X_WE (6,)."""
        legs = list(self.legs)
        q, u_C, p_CA = self._legs_C(X_WE)
        _, u_d, _ = self._legs_C(self.goal)
        p_hat = p_CA if self.p_CA_hat is None else self.p_CA_hat
        q_hat = q if self.use_joint_sensors else np.full(6, self.geometry.q_median)
        N_T = stacked_N_T(u_C, p_hat, q_hat, u_d, legs)
        E = leg_errors(u_C[legs], u_d[legs]).reshape(-1)
        tau_c = servo_twist(N_T, E, self.gain)
        return inverse_differential_kinematics(u_C, p_hat) @ tau_c

    def platform_velocity(self, X_WE: Pose) -> np.ndarray:
        """(v_WE, omega_W) (6,): how the true robot moves under the command, tau_c = D^-1 q_dot."""
        q, u_C, p_CA = self._legs_C(X_WE)
        tau_c = np.linalg.solve(inverse_differential_kinematics(u_C, p_CA), self.leg_velocity_command(X_WE))
        V, Omega = tau_c[:3], tau_c[3:]
        p_CE = self.camera.X_CW.apply(X_WE.p)
        R_WC = self.camera.X_WC.R
        # The platform moves relative to the camera with -tau_c: dP/dt = -V - Omega x P.
        return np.concatenate([R_WC @ (-V - np.cross(Omega, p_CE)), R_WC @ (-Omega)])

    def pose(self, x: np.ndarray) -> Pose:
        """X_WE at chart coordinates x = (v, w) about the goal."""
        return pose_from_chart(self.goal, x)

    def step(self, X_WE: Pose, period: float) -> Pose:
        """One sample of the sampled loop: q_dot held for `period`, then forward kinematics."""
        q = inverse_kinematics(self.geometry, X_WE)[0] + period * self.leg_velocity_command(X_WE)
        return forward_kinematics(self.geometry, q, seed=X_WE, check_stroke=False).X_WE

    def chart(self, X_WE: Pose) -> np.ndarray:
        """Inverse of `pose`: x = (p - p_goal, rotvec(R R_goal^T))."""
        return chart_from_pose(self.goal, X_WE)


def pose_from_chart(goal: Pose, x: np.ndarray) -> Pose:
    """X_WE = (exp([w]x) R_goal, p_goal + v) at chart coordinates x = (v, w) (m, rad) about `goal`."""
    return Pose(rotation_from_rotvec(x[3:]) @ goal.R, goal.p + x[:3])


def chart_from_pose(goal: Pose, X_WE: Pose) -> np.ndarray:
    """Inverse of `pose_from_chart`: x = (p - p_goal, rotvec(R R_goal^T))."""
    return np.concatenate([X_WE.p - goal.p, rotvec_from_rotation(X_WE.R @ goal.R.T)])


def _central_jacobian(fun, n: int, h: float) -> np.ndarray:
    cols = []
    for k in range(n):
        e = np.zeros(n)
        e[k] = h
        cols.append((fun(e) - fun(-e)) / (2.0 * h))
    return np.stack(cols, axis=1)


def continuous_jacobian(loop: ServoLoop, h: float = 1e-6) -> np.ndarray:
    """A = df/dx at the goal (6x6, 1/s) by central differences of the continuous vector field."""
    return _central_jacobian(lambda x: loop.platform_velocity(loop.pose(x)), 6, h)


def sampled_jacobian(loop: ServoLoop, period: float, h: float = 1e-6) -> np.ndarray:
    """dF/dx at the goal (6x6) of the sampled map x_k -> x_{k+1}, by central differences."""
    return _central_jacobian(lambda x: loop.chart(loop.step(loop.pose(x), period)), 6, h)


def continuous_eigenvalues(loop: ServoLoop) -> np.ndarray:
    """Eigenvalues (s^-1) of the linearized continuous-time error dynamics, sorted by real part."""
    ev = np.linalg.eigvals(continuous_jacobian(loop))
    return ev[np.argsort(-ev.real)]


def sampled_eigenvalues(loop: ServoLoop, period: float) -> tuple[np.ndarray, np.ndarray]:
    """(z, ln(z)/T): eigenvalues of the sampled map and their continuous-time rates (s^-1)."""
    z = np.linalg.eigvals(sampled_jacobian(loop, period))
    rates = np.log(z.astype(complex)) / period
    order = np.argsort(-rates.real)
    return z[order], rates[order]


def simulate(loop: ServoLoop, start: Pose, period: float, duration: float) -> list[Pose]:
    """Poses of the sampled kinematic loop from `start`, one per period (start included)."""
    poses = [start]
    for _ in range(int(round(duration / period))):
        poses.append(loop.step(poses[-1], period))
    return poses


# --- The Drake closed loop (diagrams/closed_loop.py), linearized by finite differences -----------

# Drake linearization defaults: periods left for the fast modes to die out, periods of the measured
# window, and the chart perturbation (m and rad). See docs/stability.md for how they were chosen.
DRAKE_SETTLE_PERIODS = 2
DRAKE_WINDOW_PERIODS = 5
DRAKE_STEP = 1e-4


@dataclass(frozen=True)
class DrakeLinearization:
    """The sampled Drake closed loop linearized at the goal (`drake_loop_linearization`).

    rates: (6,) ln(z)/T (1/s) of the slow modes, sorted by real part (slowest first), with z the
    eigenvalues of the one-period map Phi (z^k = eigenvalues of Phi^k, principal k-th root).
    one_period_rates: the same from the first period alone (t = 0 -> T, fast modes not yet settled).
    per_period_slowest: (settle + window,) slowest rate of each single period X_k X_{k-1}^-1.
    """

    rates: np.ndarray
    z: np.ndarray
    Phi_k: np.ndarray  # (6, 6) map of the chart over the window of k periods
    one_period_rates: np.ndarray
    per_period_slowest: np.ndarray
    period: float
    settle_periods: int
    window_periods: int
    step: float
    wall_time_s: float


def drake_loop_response(loop: ClosedLoopDiagram, run_context, goal: Pose, x: np.ndarray, times) -> np.ndarray:
    """Chart coordinates (len(times), 6) of the platform of a built closed loop started at chart x.

    run_context: a root context of loop.diagram with the run's parameters (new_run_context); it is
    copied, not changed. The state is set from inverse kinematics (ActuatedHexapod.set_initial_pose:
    joints, zero velocities, actuator target = q), the controller's held command is zero, and the
    camera samples at t = 0 (initialization).
    """
    context = run_context.Clone()
    loop.hexapod.set_initial_pose(context, pose_from_chart(goal, x))
    simulator = Simulator(loop.diagram, context)
    simulator.Initialize()
    rows = []
    for t in times:
        simulator.AdvanceTo(float(t))
        rows.append(chart_from_pose(goal, loop.hexapod.platform_pose(context)))
    return np.array(rows)


def drake_linearization_loop(cfg) -> ClosedLoopDiagram:
    """The closed loop `drake_loop_linearization` runs: cfg's, with the geometric camera and no noise."""
    return build_closed_loop(cfg.with_overrides(["noise.amplitude_deg=0"]))


def drake_loop_linearization(cfg, p_CA_hat: np.ndarray | None = None, goal: Pose | None = None,
                             settle_periods: int = DRAKE_SETTLE_PERIODS, window_periods: int = DRAKE_WINDOW_PERIODS,
                             step: float = DRAKE_STEP, loop: ClosedLoopDiagram | None = None) -> DrakeLinearization:
    """Eigenvalues of the Drake closed loop's platform-pose error at the goal .

    The loop of diagrams/closed_loop.py (plant, actuation, geometric camera without noise,
    estimator eq. 17, controller eq. 32 with ^cA_hat_i = p_CA_hat) is started from the goal moved
    by +-step along each chart direction (x = (v, w), `pose_from_chart`) and sampled at
    t_j = j T (T = camera period). Central differences give X_j = dx(t_j)/dx(0) (6x6). After
    `settle_periods` the fast modes (PD actuators, held command) have died out and the pose
    error evolves by the slow modes only, so Phi^k = X_{m+k} X_m^-1 (k = window_periods); its
    eigenvalues z^k give rates ln(z^k)/(kT), to compare with ln(1 - lambda T)/T (ideal sampled loop)
    and -lambda (continuous loop). Differences cancel the common motion (sag under gravity).
    loop: `drake_linearization_loop(cfg)`, built once for many calls (default: built here).
    """
    if settle_periods < 1 or window_periods < 1 or not (np.isfinite(step) and step > 0):
        raise ConfigError("settle_periods and window_periods must be >= 1 and step > 0")
    start = time.perf_counter()
    goal = cfg.goal_pose() if goal is None else goal
    p_CA = cfg.p_CA_true if p_CA_hat is None else np.asarray(p_CA_hat, dtype=float).reshape(6, 3)
    noise_free = cfg.with_overrides(["noise.amplitude_deg=0"])
    loop = drake_linearization_loop(cfg) if loop is None else loop
    run_context = new_run_context(loop, noise_free, goal, p_CA)
    period = 1.0 / loop.rate_hz
    n = settle_periods + window_periods
    # Read half a plant step after each camera tick: no event lies there, so floating-point rounding
    # of the tick times cannot move a read across a plant step (the state is the one after that step).
    times = period * np.arange(n + 1) + 0.5 * cfg.simulation.time_step
    X = np.stack([(drake_loop_response(loop, run_context, goal, step * e, times)
                   - drake_loop_response(loop, run_context, goal, -step * e, times))
                  / (2.0 * step) for e in np.eye(6)], axis=2)  # (n + 1, 6, 6): X[j] = dx(t_j)/dx(0)

    def rates_of(M, periods):
        r = np.log(np.linalg.eigvals(M).astype(complex)) / (periods * period)
        return r[np.argsort(-r.real)]

    Phi_k = X[n] @ np.linalg.inv(X[settle_periods])
    rates = rates_of(Phi_k, window_periods)
    per_period = np.array([rates_of(X[j] @ np.linalg.inv(X[j - 1]), 1)[0].real for j in range(1, n + 1)])
    return DrakeLinearization(rates, np.exp(rates * period), Phi_k, rates_of(X[1], 1), per_period, period,
                              settle_periods, window_periods, step, time.perf_counter() - start)


def matched_difference(a: np.ndarray, b: np.ndarray) -> float:
    """Largest |a_i - b_pi(i)| over the pairing pi of two eigenvalue sets that minimizes the total distance."""

    cost = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].max())


# --- What the stability command reports about the linearized loops --------------------------------


def pairs(ev) -> list:
    """Complex eigenvalues as JSON [real, imag] pairs."""
    return [[float(np.real(e)), float(np.imag(e))] for e in ev]


def slowest_rate_curve(geometry: HexapodGeometry, camera: CameraModel, goal: Pose, p_CA: np.ndarray,
                       directions: np.ndarray, radii: np.ndarray, **loop_settings) -> np.ndarray:
    """Per radius r: the worst (largest) real part of the continuous eigenvalues at the goal over the direction
    sets (every ^cA_i moved by r along directions[k, i]); +inf where an estimate makes the loop singular.
    loop_settings: gain, legs, use_joint_sensors of ServoLoop."""
    worst = []
    for r in radii:
        v = -np.inf
        for d in directions:
            try:
                ev = continuous_eigenvalues(ServoLoop(geometry, camera, goal, p_CA_hat=p_CA + r * d, **loop_settings))
                v = max(v, float(ev.real.max()))
            except (KinematicsError, np.linalg.LinAlgError):
                v = np.inf  # singular estimate: no rate
        worst.append(v)
    return np.array(worst)


def drake_rate_curve(cfg, direction: np.ndarray, radii: np.ndarray, settle_periods: int = DRAKE_SETTLE_PERIODS,
                     window_periods: int = DRAKE_WINDOW_PERIODS, loop: ClosedLoopDiagram | None = None,
                     progress=None) -> dict:
    """Slowest rate of the Drake loop, of the kinematic sampled loop and the bound -lambda margin(34) at the
    goal, when every ^cA_i moves by r along `direction` (6, 3), for each r of `radii` (m).
    progress(k, n), if given, is called after each radius."""
    g, cam, goal = cfg.geometry, cfg.camera, cfg.goal_pose()
    ctrl = cfg.controller
    legs, gain = list(ctrl.legs), float(ctrl.gain)
    loop = drake_linearization_loop(cfg) if loop is None else loop
    goal_true = legs_in_camera(g, cam, goal.R[None], goal.p[None])
    q_hat = controller_leg_lengths(goal_true, g, ctrl.use_joint_sensors)
    period = 1.0 / float(cfg.camera_settings.rate_hz)
    drake, kinematic, bound = [], [], []
    for k, r in enumerate(radii):
        p_hat = cfg.p_CA_true + r * direction
        drake.append(float(drake_loop_linearization(cfg, p_hat, settle_periods=settle_periods,
                                                    window_periods=window_periods, loop=loop).rates[0].real))
        try:
            servo = ServoLoop(g, cam, goal, p_CA_hat=p_hat, gain=gain, legs=tuple(legs),
                              use_joint_sensors=ctrl.use_joint_sensors)
            kinematic.append(float(sampled_eigenvalues(servo, period)[1][0].real))
        except (KinematicsError, np.linalg.LinAlgError):
            kinematic.append(None)
        bound.append(-gain * float(condition_margins(goal_true, goal_true.u_C, p_hat[None], q_hat, goal_true.u_C, legs)["34"][0]))
        if progress:
            progress(k + 1, len(radii))
    return {"radius_mm": 1e3 * np.asarray(radii), "drake_slowest_rate": drake, "kinematic_sampled_slowest_rate": kinematic,
            "rate_bound_from_goal_margin_34": bound}


def drake_linearization_report(cfg, p_CA_hat: np.ndarray, kinematic: dict, goal_margin_34: float,
                               settle_periods: int = DRAKE_SETTLE_PERIODS, window_periods: int = DRAKE_WINDOW_PERIODS,
                               loop: ClosedLoopDiagram | None = None) -> dict:
    """The Drake closed loop linearized at the goal with the true ^cA_i and with `p_CA_hat`, beside the kinematic
    sampled loop's rates (`kinematic`: {"perfect": rates, "estimate": rates}), the ideal sampled rate
    ln(1 - lambda T)/T and the bound -lambda margin(34): the stability command's JSON entries."""
    gain = float(cfg.controller.gain)
    loop = drake_linearization_loop(cfg) if loop is None else loop
    runs = {name: drake_loop_linearization(cfg, p, settle_periods=settle_periods, window_periods=window_periods, loop=loop)
            for name, p in (("perfect", None), ("estimate", p_CA_hat))}
    T = runs["perfect"].period
    ideal = float(np.log(1.0 - gain * T) / T) if gain * T < 1 else None
    return {
        "linearized_eigenvalues_drake": pairs(runs["estimate"].rates),
        "linearized_eigenvalues_drake_perfect_calibration": pairs(runs["perfect"].rates),
        "linearized_drake": {
            "method": (
                f"Drake closed loop (build_closed_loop, no noise) started at the goal moved by +-{runs['perfect'].step:g} "
                f"(m, rad) along each chart direction, state from IK (set_initial_pose); platform pose read {settle_periods} "
                f"and {settle_periods + window_periods} camera periods later (half a plant step after the tick); "
                f"Phi^{window_periods} = X_{settle_periods + window_periods} X_{settle_periods}^-1 from central "
                f"differences; rates ln(eig)/({window_periods} T), 1/s"
            ),
            "settle_periods": settle_periods,
            "window_periods": window_periods,
            "step": runs["perfect"].step,
            "period_s": T,
            "ideal_sampled_rate": ideal,
            "continuous_design_rate": -gain,
            "max_abs_difference_from_kinematic_sampled": matched_difference(runs["estimate"].rates, kinematic["estimate"]),
            "max_abs_difference_from_kinematic_sampled_perfect_calibration":
                matched_difference(runs["perfect"].rates, kinematic["perfect"]),
            "max_relative_difference_from_ideal_sampled_perfect_calibration":
                None if ideal is None else float(np.max(np.abs(runs["perfect"].rates - ideal)) / abs(ideal)),
            "slowest_rate": float(runs["estimate"].rates[0].real),
            "slowest_rate_perfect_calibration": float(runs["perfect"].rates[0].real),
            "rate_bound_from_goal_margin_34": -gain * goal_margin_34,
            "one_period_rates": pairs(runs["estimate"].one_period_rates),
            "one_period_rates_perfect_calibration": pairs(runs["perfect"].one_period_rates),
            "per_period_slowest_rate": runs["estimate"].per_period_slowest,
            "per_period_slowest_rate_perfect_calibration": runs["perfect"].per_period_slowest,
            "wall_time_s": sum(r.wall_time_s for r in runs.values()),
        },
    }
