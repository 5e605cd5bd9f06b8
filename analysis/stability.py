"""Sufficient stability conditions of the leg-direction servo (2006 paper, Section IV-D, eq. 33-36).

With E' = D_hat N_hat^T+ E the control q_dot = -lambda E' gives (eq. 33)
    dE'/dt = -lambda P34 E',   P34 = D_hat N_hat^T+ N^T D^+          (eq. 34)
and P34 > 0 is ensured by
    P35 = D_hat D^+ > 0                                                (eq. 35)
    P36 = N_hat^T+ N^T > 0                                             (eq. 36, read as N_hat^T+ N^T:
                                                                        the OCR prints N_hat^T^T N^T)
"Hat" = what the controller uses: the estimated attachment points ^cA_hat_i, the measured (noisy)
leg directions u_hat_i, the joint values (or q_med). A square matrix P is positive when
x^T P x > 0 for all x != 0, i.e. when the smallest eigenvalue of (P + P^T)/2 is positive: that
eigenvalue is the "positivity margin" reported here. All matrices are in SI units with the twist
of eq. (13) (camera relative to platform, at the optical centre, in C), so P35 is dimensionless
and P36, P34 mix m/s and rad/s. Every function broadcasts over leading pose axes.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from legvision.models.camera import CameraModel
from legvision.models.errors import ConfigError
from legvision.models.hexapod import HexapodGeometry, inverse_kinematics_batch, within_stroke
from legvision.models.lines import direction_from_edges
from legvision.models.measurement import measure_leg_edges
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rpy
from legvision.models.vision_kinematics import (
    interaction_matrices_M,
    interaction_matrices_N,
    inverse_differential_kinematics,
    stack_rows,
)


@dataclass(frozen=True)
class LegState:
    """Leg quantities in the camera frame at a batch of poses: q (..., 6), u_C (..., 6, 3), p_CA (..., 6, 3)."""

    q: np.ndarray
    u_C: np.ndarray
    p_CA: np.ndarray


@dataclass(frozen=True)
class WorkspaceBox:
    """A box of platform poses: position bounds (m, base frame) and roll/pitch/yaw bounds (rad, Drake RPY)."""

    low: np.ndarray  # (6,) x, y, z, roll, pitch, yaw
    high: np.ndarray

    def __post_init__(self):
        low = np.asarray(self.low, dtype=float).reshape(6)
        high = np.asarray(self.high, dtype=float).reshape(6)
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
            raise ConfigError("workspace box: bounds must be finite numbers")
        if np.any(low > high):
            raise ConfigError(f"workspace box: a lower bound exceeds its upper bound ({low} > {high})")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)


def default_box(geometry: HexapodGeometry) -> WorkspaceBox:
    """+-10 cm in x and y, from the home height to 17 cm above it, +-20 deg in roll, pitch and yaw."""
    z0 = geometry.home_pose().p[2]
    a = np.deg2rad(20.0)
    return WorkspaceBox([-0.1, -0.1, z0, -a, -a, -a], [0.1, 0.1, z0 + 0.17, a, a, a])


def legs_in_camera(geometry: HexapodGeometry, camera: CameraModel, R_WE: np.ndarray, p_WE: np.ndarray) -> LegState:
    """Eq. (2)-(3) over a batch of poses, with u_i and A_i expressed in the camera frame."""
    q, u_W, _ = inverse_kinematics_batch(geometry, R_WE, p_WE)
    X_CW = camera.X_CW
    u_C = X_CW.rotate(u_W)
    p_CA = np.broadcast_to(X_CW.apply(geometry.p_WA), u_C.shape)
    return LegState(q, u_C, p_CA)


def sample_reachable_poses(
    geometry: HexapodGeometry, box: WorkspaceBox, n: int, rng: np.random.Generator, max_draws: int = 200
) -> tuple[np.ndarray, np.ndarray]:
    """n poses drawn uniformly in `box` (position and roll/pitch/yaw) whose legs lie within the stroke.

    Returns R_WE (n, 3, 3), p_WE (n, 3). Raises ConfigError when the box holds (almost) no reachable pose.
    """
    if n < 1:
        raise ConfigError(f"number of workspace samples must be at least 1, got {n}")
    R_all, p_all, drawn = [], [], 0
    kept = 0
    for _ in range(max_draws):
        x = rng.uniform(box.low, box.high, size=(max(4 * n, 256), 6))
        R = rotation_from_rpy(x[:, 3:])
        q, _, _ = inverse_kinematics_batch(geometry, R, x[:, :3])
        ok = within_stroke(geometry, q)
        drawn += len(x)
        R_all.append(R[ok])
        p_all.append(x[ok, :3])
        kept += int(ok.sum())
        if kept >= n:
            return np.concatenate(R_all)[:n], np.concatenate(p_all)[:n]
    raise ConfigError(
        f"the workspace box holds almost no pose with all legs within the stroke "
        f"[{geometry.stroke_min}, {geometry.stroke_max}] m ({kept} of {drawn} draws)"
    )


def measured_directions(
    geometry: HexapodGeometry,
    camera: CameraModel,
    R_WE: np.ndarray,
    p_WE: np.ndarray,
    noise_rad: float,
    rng: np.random.Generator | None,
) -> tuple[np.ndarray, np.ndarray]:
    """u_hat_i in C as the controller measures them: noisy edges (measure_leg_edges) then eq. (17).

    Returns u_hat_C (n, 6, 3) (zeros for invisible legs) and the mask visible (n, 6).
    """
    n = len(p_WE)
    u_hat = np.zeros((n, 6, 3))
    visible = np.zeros((n, 6), dtype=bool)
    for k in range(n):
        obs = measure_leg_edges(geometry, camera, Pose(R_WE[k], p_WE[k]), noise_rad, rng)
        v = obs.visible
        visible[k] = v
        u_hat[k, v] = direction_from_edges(obs.edges[v, 0], obs.edges[v, 1], obs.u_C[v])
    return u_hat, visible


def perturbation_directions(rng: np.random.Generator, n_sets: int) -> np.ndarray:
    """n_sets sets of six independent unit vectors, uniform on the sphere: (n_sets, 6, 3)."""
    d = rng.normal(size=(n_sets, 6, 3))
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def stacked_N_T(u_C, p_CA, q, u_desired_C, legs) -> np.ndarray:
    """Eq. (27) and (29): the stacked N^T (..., 3 len(legs), 6) of the servoed legs."""
    legs = list(legs)
    q = np.broadcast_to(np.asarray(q, dtype=float), u_C.shape[:-1])
    M_T = interaction_matrices_M(u_C[..., legs, :], p_CA[..., legs, :], q[..., legs])
    return stack_rows(interaction_matrices_N(M_T, u_desired_C[..., legs, :]))


def condition_matrices(
    true: LegState,
    u_hat_C: np.ndarray,
    p_CA_hat: np.ndarray,
    q_hat: np.ndarray,
    u_desired_C: np.ndarray,
    legs=range(6),
) -> dict[str, np.ndarray]:
    """The 6x6 matrices of eq. (34), (35), (36) at each pose of a batch.

    D (eq. 13) uses all six (actuated) legs; N^T (eq. 29) the servoed `legs`. True matrices use the
    true u_i, ^cA_i and q_i; the estimated ones u_hat_i, ^cA_hat_i and q_hat (q_i or q_med).
    """
    D = inverse_differential_kinematics(true.u_C, true.p_CA)
    D_hat = inverse_differential_kinematics(u_hat_C, p_CA_hat)
    N_T = stacked_N_T(true.u_C, true.p_CA, true.q, u_desired_C, legs)
    N_T_hat = stacked_N_T(u_hat_C, p_CA_hat, q_hat, u_desired_C, legs)
    D_pinv = np.linalg.pinv(D)
    P36 = np.linalg.pinv(N_T_hat) @ N_T
    return {"34": D_hat @ P36 @ D_pinv, "35": D_hat @ D_pinv, "36": P36}


def positivity_margin(P: np.ndarray) -> np.ndarray:
    """Smallest eigenvalue of the symmetric part (P + P^T)/2: P > 0 (x^T P x > 0) iff it is positive."""
    P = np.asarray(P)
    return np.linalg.eigvalsh(0.5 * (P + np.swapaxes(P, -1, -2)))[..., 0]


def condition_margins(
    true: LegState, u_hat_C, p_CA_hat, q_hat, u_desired_C, legs=range(6), visible=None
) -> dict[str, np.ndarray]:
    """Positivity margins of eq. (34), (35), (36) at each pose; NaN (no margin) at the poses where a leg is
    not seen: `visible` (..., 6) is the mask of the measured u_hat_C (None: every leg seen)."""
    P = condition_matrices(true, u_hat_C, p_CA_hat, q_hat, u_desired_C, legs)
    if visible is None:
        return {k: positivity_margin(v) for k, v in P.items()}
    seen = np.all(visible, axis=-1)
    return {k: np.where(seen, positivity_margin(v), np.nan) for k, v in P.items()}


def worst_margin_for_error(
    true: LegState, u_hat_C, q_hat, u_desired_C, directions: np.ndarray, radius: float, legs=range(6), visible=None
) -> dict[str, float]:
    """Worst margins (min over poses and direction sets) when every ^cA_i is moved by `radius` (m).

    directions: (K, 6, 3) unit perturbation directions of the six A_i; poses (n, ...) in `true`;
    visible: (n, 6) mask of the measured u_hat_C (None: all seen); poses with a leg unseen are left out.
    """
    n = true.u_C.shape[0]
    K = directions.shape[0]
    p_CA_hat = true.p_CA[:, None] + radius * directions[None]  # (n, K, 6, 3)
    expand = lambda a: np.broadcast_to(a[:, None], (n, K) + a.shape[1:])  # noqa: E731
    tK = LegState(expand(true.q), expand(true.u_C), expand(true.p_CA))
    m = condition_margins(tK, expand(u_hat_C), p_CA_hat, expand(np.broadcast_to(q_hat, true.q.shape)),
                          expand(u_desired_C), legs, None if visible is None else expand(visible))
    return {k: float(np.nanmin(v)) for k, v in m.items()}


def robustness_radius(
    true: LegState,
    u_hat_C,
    q_hat,
    u_desired_C,
    directions: np.ndarray,
    legs=range(6),
    conditions=("35", "36"),
    radius_max: float = 0.2,
    grid: int = 21,
    tolerance: float = 1e-5,
    visible=None,
) -> tuple[float, np.ndarray, np.ndarray]:
    """Largest calibration error r (m) for which the `conditions` hold at every pose for every direction set.

    Method: the worst margin is evaluated on a grid of r in [0, radius_max]; the first grid cell where
    it turns non-positive is then bisected to `tolerance`. Returns (r, grid radii, worst margin on the
    grid); r = 0 when the conditions already fail without calibration error, radius_max when never.
    visible: (n, 6) mask of the measured u_hat_C (None: all seen).
    """
    def worst(r):
        m = worst_margin_for_error(true, u_hat_C, q_hat, u_desired_C, directions, r, legs, visible)
        return min(m[c] for c in conditions)

    radii = np.linspace(0.0, radius_max, grid)
    curve = np.array([worst(r) for r in radii])
    bad = np.nonzero(~(curve > 0))[0]
    if len(bad) == 0:
        return radius_max, radii, curve
    if bad[0] == 0:
        return 0.0, radii, curve
    lo, hi = radii[bad[0] - 1], radii[bad[0]]
    while hi - lo > tolerance:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if worst(mid) > 0 else (lo, mid)
    return lo, radii, curve


def controller_leg_lengths(legs: LegState, geometry: HexapodGeometry, use_joint_sensors: bool) -> np.ndarray:
    """q_hat of eq. (27) as the controller uses it: the joint values, or q_med everywhere without joint sensors."""
    return legs.q if use_joint_sensors else np.full_like(legs.q, geometry.q_median)


def first_crossing(x: np.ndarray, y: np.ndarray) -> float | None:
    """x where y first reaches 0 (linear interpolation on the grid; the grid point if y jumps from a non-finite
    value), None if it never does."""
    k = np.nonzero(y >= 0)[0]
    if len(k) == 0:
        return None
    if k[0] == 0 or not np.isfinite(y[k[0]]):
        return float(x[k[0]])
    x0, x1, y0, y1 = x[k[0] - 1], x[k[0]], y[k[0] - 1], y[k[0]]
    return float(x0 + (x1 - x0) * (-y0) / (y1 - y0))
