"""The sampled leg-direction servo (eq. 32, 2006 paper) on a kinematic robot, vectorized over many runs at once.

For the studies that run the closed loop thousands of times (noise, calibration errors, goals) where the
plant's dynamics do not matter. Each run is the Drake loop of diagrams/closed_loop.py with the
multibody plant replaced by its kinematics:

- camera (systems/leg_camera.py): the exact edges of eq. (15)-(16) at the sampled pose, then the noise of
  Section VI-A drawn from the run's own Generator in the LegCamera's order (12 edges per sample, first
  sample at t = 0), so a run and the Drake run with the same seed see the same noise draws;
- estimator (systems/leg_direction_estimator.py): eq. (17) with the base's up axis as sign reference;
- controller (systems/leg_servo_controller.py): eq. (20), (27), (29)-(32) on the servoed valid legs,
  q_i from the encoders (or q_med), the last valid direction of an unseen leg kept in D_inv;
- actuation (systems/leg_velocity_actuation.py): the same speed limit and stroke clamp. The legs follow
  their integrated target exactly, and the platform pose is the forward kinematics of the leg lengths.
  The controller updates 1 ms after each sample and the plant's discrete steps fall at multiples of its
  step dt after that, so the command of sample k drives the whole period: q_{k+1} = q_k + T q_dot_k
  (T = camera period, a multiple of dt), as in the Drake diagram.

`LoopPerturbation` (error-sources study, docs/studies.md) makes the loop see what its controller does not know:
encoder offsets on the q_i of eq. (27), a camera that images the legs through other intrinsics or from another
pose than cfg.camera (moved after calibration), an uncompensated radial distortion. The legs are imaged by the
real camera, the noise of Section VI-A rotates those edges, and the controller reads the image lines through the
nominal camera (`perceived_edges`).

What is left out is the multibody dynamics: the PD tracking lag of the legs (~1e-7 m at 2 cm/s), the
ball constraints' compliance and the platform's sag under gravity (docs/plant.md). docs/performance.md
gives the measured agreement with the Drake loop and where the dynamics matter.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from legvision.diagrams.closed_loop import scenario_poses
from legvision.models.camera import MIN_AXIS_DISTANCE_FACTOR, CameraModel
from legvision.models.errors import ConfigError
from legvision.models.hexapod import forward_kinematics_batch, inverse_kinematics_batch
from legvision.models.lens import Lens
from legvision.models.so3 import skew
from legvision.models.vision_kinematics import adaptive_gain
from legvision.systems.leg_direction_estimator import MIN_EDGE_CROSS
from legvision.systems.leg_servo_controller import check_leg_selection

SINGULAR_RCOND = 1e-9  # models.vision_kinematics.servo_twist: N^T is rank-deficient below this s_min / s_max
EDGE_SAMPLES = 9  # points along each leg's image edge that the tracker fits a line to under lens distortion


@dataclass(frozen=True)
class LoopPerturbation:
    """What the real robot and camera do that the controller's model does not (all default to nothing).

    encoder_offsets (6,) m: the encoders read q_i + offset_i (the q_i of eq. 27); camera: the real camera (other
    intrinsics, or moved after calibration), the controller keeping cfg.camera; distortion: the real lens'
    plumb-bob (k1, k2, p1, p2, k3), not compensated; taught_goal: the desired directions are those the real camera
    measures at the goal (teach by showing) instead of eq. (2) at the goal pose in the nominal camera.
    """

    encoder_offsets: tuple = (0.0,) * 6
    camera: CameraModel | None = None
    distortion: tuple = (0.0,) * 5
    taught_goal: bool = False

    @property
    def changes_image(self) -> bool:
        return self.camera is not None or any(self.distortion)


def perceived_edges(edges, p_CA, p_CB, camera: CameraModel, nominal: CameraModel, distortion=(0.0,) * 5,
                    samples: int = EDGE_SAMPLES):
    """The edge normals (..., 6, 2, 3) the controller computes from the image of the real `camera`.

    edges: normals in the real camera's frame (eq. 15-16, noise included); p_CA, p_CB (..., 6, 3) the legs' ends in
    that frame. Image line l = K^-T h (real K); with a distortion, the tracker's straight line through the distorted
    images of `samples` points of each edge between the projections of A_i and B_i (total least squares, normal
    oriented as the undistorted line's); then h = K_nominal^T l (models.camera.line_from_pixels).
    """
    lines = camera.line_to_pixels(edges)  # (..., 6, 2, 3), (l0, l1) unit
    if any(distortion):
        s = np.linspace(0.0, 1.0, samples)[:, None]
        axis = camera.project(p_CA[..., None, :] + s * (p_CB - p_CA)[..., None, :])  # (..., 6, S, 2)
        n, c = lines[..., None, :2], lines[..., None, 2:]  # (..., 6, 2, 1, 2), (..., 6, 2, 1, 1)
        a = axis[..., None, :, :]
        on_edge = a - (np.sum(n * a, axis=-1, keepdims=True) + c) * n  # feet on the edge line (..., 6, 2, S, 2)
        pts = Lens(camera.K, tuple(float(v) for v in distortion)).distort(on_edge)
        centre = pts.mean(axis=-2, keepdims=True)
        d = pts - centre
        scatter = np.einsum("...si,...sj->...ij", d, d)
        normal = np.linalg.eigh(np.where(np.isfinite(scatter), scatter, np.eye(2)))[1][..., 0]  # least-variance axis
        normal = normal * np.where(np.sum(normal * lines[..., :2], axis=-1) < 0, -1.0, 1.0)[..., None]
        fitted = np.concatenate([normal, -np.sum(normal * centre[..., 0, :], axis=-1, keepdims=True)], axis=-1)
        lines = np.where(np.isfinite(fitted), fitted, lines)
    return nominal.line_from_pixels(lines)


@dataclass
class BatchedLoopResult:
    """Per run r and camera sample k: E^T E (R, n), encoder lengths (R, n, 6), the final pose and the goal."""

    times: np.ndarray  # (n,)
    E_sq: np.ndarray  # (R, n)
    leg_lengths: np.ndarray  # (R, n, 6)
    final_R_WE: np.ndarray  # (R, 3, 3)
    final_p_WE: np.ndarray  # (R, 3)
    goal_R_WE: np.ndarray  # (R, 3, 3)
    goal_p_WE: np.ndarray  # (R, 3)
    safe_stop_samples: np.ndarray  # (R,) samples with fewer than three servoed valid legs or N^T singular
    wall_time_s: float

    @property
    def runs(self) -> int:
        return len(self.E_sq)

    def final_position_error_m(self) -> np.ndarray:
        return np.linalg.norm(self.final_p_WE - self.goal_p_WE, axis=1)

    def final_orientation_error_rad(self) -> np.ndarray:
        c = (np.trace(np.swapaxes(self.goal_R_WE, 1, 2) @ self.final_R_WE, axis1=1, axis2=2) - 1.0) / 2.0
        return np.arccos(np.clip(c, -1.0, 1.0))

    def tail_E_sq(self, share: float = 0.25) -> np.ndarray:
        """Mean E^T E over the last `share` of the samples (the noise floor once converged), per run."""
        return self.E_sq[:, -max(1, int(round(share * self.E_sq.shape[1]))):].mean(axis=1)


def _cross(a, b):
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)


def _camera_edges(p_CA, u_C, radius):
    """Eq. (4), (15)-(16) for (R, 6) axes: edges (R, 6, 2, 3) and the axis distance h (R, 6)."""
    m = _cross(p_CA, u_C)
    h = np.sqrt(_dot(m, m))
    h_dir = m / h[..., None]
    cos, sin = (np.sqrt(h**2 - radius**2) / h)[..., None], (radius / h)[..., None]
    side = _cross(u_C, h_dir)
    return np.stack([-cos * h_dir - sin * side, cos * h_dir - sin * side], axis=-2), h


def _visible(camera, p_CA, p_CB, h, radius):
    """models.camera.segments_visible for (R, 6) legs (h: the axis distance, from the edges)."""
    ok = h > MIN_AXIS_DISTANCE_FACTOR * radius
    start = camera.in_image(camera.project(np.broadcast_to(p_CA, p_CB.shape)))
    return ok & start & camera.in_image(camera.project(p_CB))


def _rotvec_rotate(w, v):
    """exp([w]x) v for rotation vectors w and vectors v (..., 3): Rodrigues' formula of models.so3.rotation_from_rotvec."""
    theta = np.sqrt(_dot(w, w))[..., None]
    small = theta < 1e-12
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0, np.sin(safe) / safe)
    b = np.where(small, 0.5, (1.0 - np.cos(safe)) / safe**2)
    wv = _cross(w, v)
    return v + a * wv + b * _cross(w, wv)


def _noisy(edges, amplitude, rngs):
    """The noise of Section VI-A (models.noise.perturb_unit_vectors) on the 12 edges of each run, run r drawing
    from rngs[r] exactly what the LegCamera draws (random_rotvecs: 12 axes from normal(size=(12, 3)), then 12
    angles from uniform(0, amplitude)); standard_normal and amplitude * random() give the same numbers."""
    if amplitude == 0.0:
        return edges
    axes, angles = np.empty((len(rngs), 36)), np.empty((len(rngs), 12))
    for r, rng in enumerate(rngs):
        axes[r] = rng.standard_normal(36)
        angles[r] = rng.random(12)
    axes = axes.reshape(edges.shape)
    w = axes * (amplitude * angles.reshape(edges.shape[:-1]) / np.sqrt(_dot(axes, axes)))[..., None]
    return _rotvec_rotate(w, edges)


def _directions(edges, up_C):
    """Eq. (17) with the A_i -> B_i sign (up_C: the base's up axis in the controller's camera frame): u (..., 6, 3)
    and where the two edges are not parallel (..., 6)."""
    c = _cross(edges[..., 0, :], edges[..., 1, :])
    norm = np.sqrt(_dot(c, c))
    u = c / np.where(norm > 0, norm, 1.0)[..., None]
    return u * np.where(_dot(u, up_C) < 0, -1.0, 1.0)[..., None], norm > MIN_EDGE_CROSS


def measured_directions(g, real, nominal, distortion, u_R, p_RA, p_RB, up_C):
    """Noise-free eq. (17) through the real camera as the controller reads it (perceived_edges), for legs of
    directions u_R and ends p_RA, p_RB (..., 6, 3) in the real camera's frame: u (..., 6, 3), and valid (..., 6)
    where the leg is seen and its edges are not parallel."""
    exact, h = _camera_edges(np.broadcast_to(p_RA, u_R.shape), u_R, g.leg_radius)
    edges = perceived_edges(exact, np.broadcast_to(p_RA, p_RB.shape), p_RB, real, nominal, distortion)
    u, valid = _directions(edges, up_C)
    return u, valid & _visible(real, p_RA, p_RB, h, g.leg_radius)


def _servo(u, u_d, q, A_hat, servoed, gain, skew_u_d=None):
    """Eq. (20), (27), (29)-(32) for R runs (systems/leg_servo_controller.servo_step): q_dot (R, 6), E (R, 6, 3), stop (R,).

    N_i^T = -[u_di]x M_i^T = (1/q_i)[K_i, -K_i [B_i]x] with K_i = [u_di]x (I - u_i u_i^T) and B_i = A_i + q_i u_i
    (eq. 27); the rows of K [B]x are the rows of K crossed with B. Legs outside `servoed` (R, 6) get zero rows in
    E and N^T, which leaves the least-squares solution of eq. (31) that of the servoed legs alone.
    """
    runs = len(u)
    E = np.where(servoed[..., None], _cross(u, u_d), 0.0)
    K = (skew(u_d) if skew_u_d is None else skew_u_d) - _cross(u_d, u)[..., :, None] * u[..., None, :]  # (R, 6, 3, 3)
    B = (A_hat + q[..., None] * u)[..., None, :]
    scale = np.where(servoed, 1.0 / q, 0.0)[..., None, None]
    N_T = (np.concatenate([K, -_cross(K, np.broadcast_to(B, K.shape))], axis=-1) * scale).reshape(runs, 18, 6)
    N = np.swapaxes(N_T, 1, 2)
    G = N @ N_T
    few = servoed.sum(axis=1) < 3
    E[few] = 0.0  # servo_step reports no error without three legs
    stop = few | _rank_deficient(G)
    G[stop] = np.eye(6)
    lam = gain(np.max(np.abs(E), axis=(1, 2)))
    tau = -lam[:, None] * np.linalg.solve(G, N @ E.reshape(runs, 18, 1))[..., 0]
    tau[stop] = 0.0
    D_inv = -np.concatenate([u, _cross(A_hat, u)], axis=-1)  # eq. (13)
    return (D_inv @ tau[..., None])[..., 0], E, stop


def _rank_deficient(G):
    """(R,) s_min < SINGULAR_RCOND s_max for the matrices with N N^T = G (R, 6, 6), as servo_twist tests N^T.

    eigvalsh only where the cheap sufficient test fails: lambda_min >= det / trace^5 (every other eigenvalue is
    at most the trace, itself at least lambda_max).
    """
    trace = np.trace(G, axis1=1, axis2=2)
    safe = np.linalg.det(G) / np.maximum(trace, 1e-300) ** 5 >= SINGULAR_RCOND**2 * trace
    out = np.zeros(len(G), bool)
    if not safe.all():
        ev = np.linalg.eigvalsh(G[~safe])
        out[~safe] = ev[:, 0] < SINGULAR_RCOND**2 * np.maximum(ev[:, -1], 1e-300)
    return out


def _speed_limited(q_dot, max_speed):
    """systems/leg_velocity_actuation.speed_limited for each run: one scale factor per run."""
    largest = np.max(np.abs(q_dot), axis=1, keepdims=True)
    return np.where(largest > max_speed, q_dot * (max_speed / np.maximum(largest, 1e-300)), q_dot)


def _gain_array(schedule):
    """The GainSchedule evaluated on an array of ||E||_inf."""
    if not schedule.adaptive:
        return lambda x: np.full_like(x, schedule.gain)
    return lambda x: adaptive_gain(x, schedule.gain_zero, schedule.gain_inf, schedule.slope_zero)


def simulate_batched_loop(cfg, seeds, p_CA_estimates=None, goals=None, duration: float | None = None,
                          max_leg_speed: float | None = None, *,
                          perturbation: LoopPerturbation | None = None) -> BatchedLoopResult:
    """R runs of the kinematic loop (module docstring) from the Section VI-B start, all at once.

    seeds (R,): each run's camera noise seed (the LegCamera's `seed`); p_CA_estimates (R, 6, 3) the ^cA_i
    each run's controller uses (default: the true ones); goals: R Pose (default cfg.goal_pose());
    duration: default cfg.scenario.duration; max_leg_speed: default cfg.robot.max_leg_speed (the drive's). Noise
    amplitude, gain, legs, joint sensors and rate from cfg. perturbation: LoopPerturbation (None: none); the
    default ^cA_i estimates are then the true ones in the nominal camera.
    """
    g, cam = cfg.geometry, cfg.camera
    pert = LoopPerturbation() if perturbation is None else perturbation
    real = cam if pert.camera is None else pert.camera
    perturbed_image = pert.changes_image
    offsets = np.asarray(pert.encoder_offsets, float).reshape(6)
    if cam.model_occlusions:
        raise ConfigError("the batched loop does not model self-occlusions (camera.model_occlusions); use the Drake loop")
    seeds = [int(s) for s in np.atleast_1d(seeds)]
    runs = len(seeds)
    if runs < 1:
        raise ConfigError("the batched loop needs at least one run (seed)")
    duration = float(cfg.scenario.duration if duration is None else duration)
    max_leg_speed = float(cfg.robot.max_leg_speed if max_leg_speed is None else max_leg_speed)
    T, dt = 1.0 / cfg.camera_settings.rate_hz, cfg.simulation.time_step
    steps = int(round(T / dt))
    if steps < 2 or abs(steps * dt - T) > 1e-9 * T:
        raise ConfigError(f"the batched loop needs the camera period ({T:g} s) to be a multiple (>= 2) of the plant step ({dt:g} s)")
    X_CW, X_RW = cam.X_CW, real.X_CW  # the controller's camera frame, the real camera's
    p_CA, p_RA = X_CW.apply(g.p_WA), X_RW.apply(g.p_WA)
    A_hat = np.broadcast_to(p_CA if p_CA_estimates is None else np.asarray(p_CA_estimates, float).reshape(runs, 6, 3),
                            (runs, 6, 3))
    start, default_goal = scenario_poses(cfg)
    goals = [default_goal] * runs if goals is None else list(goals)
    goal_R, goal_p = np.stack([X.R for X in goals]), np.stack([X.p for X in goals])
    _, u_W_goal, p_WB_goal = inverse_kinematics_batch(g, goal_R, goal_p)
    up_C = X_CW.rotate(np.array([0.0, 0.0, 1.0]))
    u_d = X_CW.rotate(u_W_goal)
    if pert.taught_goal:
        taught, seen = measured_directions(g, real, cam, pert.distortion, X_RW.rotate(u_W_goal), p_RA,
                                            X_RW.apply(p_WB_goal), up_C)
        u_d = np.where(seen[..., None], taught, u_d)
    selected = np.zeros(6, bool)
    selected[list(check_leg_selection(cfg.controller.legs))] = True
    use_q = cfg.controller.use_joint_sensors
    gain = _gain_array(cfg.controller.gain_schedule())
    amplitude = float(np.deg2rad(cfg.noise_deg))
    rngs = [np.random.default_rng(s) for s in seeds]
    n = int(np.floor(duration / T + 1e-9)) + 1

    R_WE, p_WE = np.repeat(start.R[None], runs, axis=0), np.repeat(start.p[None], runs, axis=0)
    q, u_W, p_WB = inverse_kinematics_batch(g, R_WE, p_WE)
    skew_u_d = skew(u_d)
    last_u = u_d.copy()  # before any valid sample: the desired directions (the controller's rule)
    E_sq, lengths, stops = np.empty((runs, n)), np.empty((runs, n, 6)), np.zeros(runs, int)
    t0 = time.perf_counter()
    for k in range(n):
        u_C = X_RW.rotate(u_W)
        exact, h = _camera_edges(np.broadcast_to(p_RA, u_C.shape), u_C, g.leg_radius)
        p_RB = X_RW.apply(p_WB)
        visible = _visible(real, p_RA, p_RB, h, g.leg_radius)
        edges = _noisy(exact, amplitude, rngs)
        if perturbed_image:
            edges = perceived_edges(edges, np.broadcast_to(p_RA, p_RB.shape), p_RB, real, cam, pert.distortion)
        u, valid = _directions(edges, up_C)
        valid &= visible
        u = np.where(valid[..., None], u, last_u)
        last_u = u
        q_used = q + offsets if use_q else np.full_like(q, g.q_median)
        q_dot, E, stop = _servo(u, u_d, q_used, A_hat, selected & valid, gain, skew_u_d)
        E_sq[:, k], lengths[:, k], stops = np.sum(E**2, axis=(1, 2)), q, stops + stop
        if k == n - 1:
            break
        q_new = np.clip(q + T * _speed_limited(q_dot, max_leg_speed), g.stroke_min, g.stroke_max)
        R_WE, p_WE, (_, u_W, p_WB) = forward_kinematics_batch(g, q_new, R_WE, p_WE, return_legs=True)
        q = q_new
    return BatchedLoopResult(T * np.arange(n), E_sq, lengths, R_WE, p_WE, goal_R, goal_p, stops,
                             time.perf_counter() - t0)
