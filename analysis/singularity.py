"""Singularity scans over pose grids (2006 paper, end of Section IV-D) and the leg-direction ambiguity search.

Measures at each pose, vectorized (smallest singular value s_min and inverse condition number
s_min / s_max, both from the eigenvalues of J^T J):
  - "D_inv_camera": D_inv of eq. (13), rows -[u_i^T, (A_i x u_i)^T] in the camera frame C, twist at
    the optical centre; columns m/s and rad/s (entries: 1 and metres). It depends on the camera pose.
  - "D_platform": rows [u_i^T, ((B_i - E) x u_i)^T] (models.hexapod.inverse_jacobian_about) about the
    platform centre E, metres and radians, in W. Home pose: cond = 7.29 with the DeltaLab geometry.
  - "N_camera": the stacked N^T (3 len(legs) x 6) of eq. (29) at convergence (u_di = u_i, the pose taken as
    its own goal), twist at the optical centre in C; columns 1/m (per m/s) and dimensionless.
Both D matrices lose rank together (the six leg lines become linearly dependent: the robot's parallel
singularities); only their conditioning depends on the reference point and the units.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from legvision.analysis.singularity_kernels import d_inv_scan, n_scan
from legvision.analysis.stability import WorkspaceBox, sample_reachable_poses
from legvision.models.camera import CameraModel
from legvision.models.errors import ConfigError
from legvision.models.hexapod import HexapodGeometry, inverse_jacobian_about, inverse_kinematics_batch, within_stroke
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec, rotation_from_rpy, rotvec_from_rotation, skew

MEASURES = ("D_inv_camera", "D_platform", "N_camera")


def singular_values_extremes(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(s_min, s_max) of each matrix of a batch (..., m, 6), from eigvalsh(J^T J)."""
    ev = np.linalg.eigvalsh(np.swapaxes(J, -1, -2) @ J)
    return np.sqrt(np.clip(ev[..., 0], 0.0, None)), np.sqrt(ev[..., -1])


def gram_extremes(G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(s_min, s_max) of the matrices J with J^T J = G (..., 6, 6), from eigvalsh(G)."""
    ev = np.linalg.eigvalsh(G)
    return np.sqrt(np.clip(ev[..., 0], 0.0, None)), np.sqrt(ev[..., -1])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (..., 3), without np.cross's axis handling (the scans' hot loop)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def camera_leg_map(geometry: HexapodGeometry, camera: CameraModel) -> np.ndarray:
    """(13, 18): [R_WE (row-major, 9), p_WE (3), 1] -> the leg vectors R_CW (R_WE p_EB_i + p_WE - p_WA_i), eq. (2),
    in the camera frame, legs major. Eq. (2) is affine in (R_WE, p_WE): one matrix product per batch of poses."""
    R_CW = camera.X_CW.R
    M = np.zeros((13, 6, 3))
    for c in range(3):
        for j in range(3):
            M[3 * c + j] += geometry.p_EB[:, j, None] * R_CW[:, c]
        M[9 + c] += R_CW[:, c]
    M[12] -= geometry.p_WA @ R_CW.T
    return M.reshape(13, 18)


def camera_leg_directions(leg_map: np.ndarray, R_WE: np.ndarray, p_WE: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (2)-(3) in the camera frame for a batch: q (n, 6) and u_C (n, 6, 3), with `camera_leg_map`."""
    n = len(p_WE)
    Z = np.empty((n, 13))
    Z[:, :9], Z[:, 9:12], Z[:, 12] = R_WE.reshape(n, 9), p_WE, 1.0
    d = (Z @ leg_map).reshape(n, 6, 3)
    q = np.sqrt(np.einsum("nki,nki->nk", d, d))
    return q, d / q[..., None]


def d_inv_gram(u_C: np.ndarray, p_CA: np.ndarray) -> np.ndarray:
    """D_inv^T D_inv (..., 6, 6) of eq. (13): the sum over the legs of r r^T, r = [u_i, A_i x u_i] (sign irrelevant)."""
    rows = np.concatenate([u_C, _cross(np.broadcast_to(p_CA, u_C.shape), u_C)], axis=-1)
    return np.einsum("...ka,...kb->...ab", rows, rows)


def n_gram_at_convergence(u_C: np.ndarray, p_CA: np.ndarray, q: np.ndarray, legs) -> np.ndarray:
    """N N^T (..., 6, 6) of the stacked N^T of eq. (29) at convergence (u_di = u_i), from two rows per leg.

    There N_i^T = -[u_i]x M_i^T = (1/q_i)[u_i]x [I, -[B_i]x] (eq. 27, [u]x (I - u u^T) = [u]x), B_i = A_i + q_i u_i, and
    N_i N_i^T = (1/q_i^2)[I; [B_i]x] (I - u_i u_i^T) [I, -[B_i]x]: the rows (1/q_i)[t, B_i x t] for an orthonormal
    basis t1, t2 of the plane orthogonal to u_i.
    """
    legs = list(legs)
    u, q = u_C[..., legs, :], q[..., legs]
    A = np.broadcast_to(p_CA[legs], u.shape)
    helper = np.where(np.abs(u[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    t1 = _cross(u, helper)
    t1 /= np.sqrt(np.einsum("...i,...i->...", t1, t1))[..., None]
    t = np.stack([t1, _cross(u, t1)], axis=-2) / q[..., None, None]  # (..., legs, 2, 3)
    B = (A + q[..., None] * u)[..., None, :]
    rows = np.concatenate([t, _cross(np.broadcast_to(B, t.shape), t)], axis=-1)
    rows = rows.reshape(rows.shape[:-3] + (-1, 6))
    return np.einsum("...ka,...kb->...ab", rows, rows)


def shift_twist_reference(J: np.ndarray, p_new_old: np.ndarray) -> np.ndarray:
    """J (..., m, 6) acting on (v_old, omega) -> the same map acting on (v_new, omega), v at another point.

    v_old = v_new + omega x p_new_old, where p_new_old (..., 3) goes from the new point to the old one.
    """

    Jv, Jw = J[..., :3], J[..., 3:]
    return np.concatenate([Jv, Jw - Jv @ skew(p_new_old)], axis=-1)


def platform_jacobian_determinant(geometry: HexapodGeometry, R_WE: np.ndarray, p_WE: np.ndarray) -> np.ndarray:
    """det of the platform-centre inverse Jacobian (n,): its zero set is the parallel-singularity surface."""
    _, u_W, p_WB = inverse_kinematics_batch(geometry, R_WE, p_WE)
    return np.linalg.det(inverse_jacobian_about(u_W, p_WB, p_WE[:, None, :]))


def pose_grid(box: WorkspaceBox, resolution: int) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """The regular grid of `box` with `resolution` values per axis (one where an axis is flat).

    Returns R_WE (n, 3, 3), p_WE (n, 3) and the six axes (x, y, z in m; roll, pitch, yaw in rad).
    """
    if resolution < 1:
        raise ConfigError(f"resolution must be a positive integer, got {resolution}")
    axes = [np.linspace(lo, hi, 1 if lo == hi else resolution) for lo, hi in zip(box.low, box.high)]
    mesh = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 6)
    return rotation_from_rpy(mesh[:, 3:]), mesh[:, :3], axes


def scan_measures(
    geometry: HexapodGeometry,
    camera: CameraModel,
    R_WE: np.ndarray,
    p_WE: np.ndarray,
    measures=MEASURES,
    chunk: int = 50_000,
    legs=range(6),
) -> tuple[dict[str, np.ndarray], np.ndarray, dict[str, float]]:
    """s_min and inverse condition of each measure at every pose, plus the within-stroke mask.

    N^T stacks the servoed `legs` (3 len(legs) x 6): with six legs its rank loss is not generic, with
    three it happens on surfaces (6 x 6 after removing the u_i components).

    Returns ({"<measure>_s_min": (n,), "<measure>_inverse_condition": (n,)}, reachable (n,),
    {measure: seconds spent, including the inverse kinematics}).

    D_inv_camera and N_camera run the compiled per-pose kernels of analysis/singularity_kernels.py (the leg vectors
    of `camera_leg_directions`, the Gram matrices of `d_inv_gram` / `n_gram_at_convergence`, their extreme
    eigenvalues), which agree with that numpy path and eigvalsh to rounding (~1e-15 of the largest eigenvalue).
    """
    n = len(p_WE)
    out = {f"{m}_{k}": np.empty(n) for m in measures for k in ("s_min", "inverse_condition")}
    reachable = np.empty(n, dtype=bool)
    seconds = {m: 0.0 for m in measures}
    X_CW = camera.X_CW
    p_CA = X_CW.apply(geometry.p_WA)
    leg_map = camera_leg_map(geometry, camera)
    legs = np.array(list(legs), dtype=np.int64)
    R_WE, p_WE = np.ascontiguousarray(R_WE, dtype=float), np.ascontiguousarray(p_WE, dtype=float)
    for start in range(0, n, chunk):
        sl = slice(start, min(start + chunk, n))
        for m in measures:
            t0 = time.perf_counter()
            if m == "D_platform":
                q, u_W, p_WB = inverse_kinematics_batch(geometry, R_WE[sl], p_WE[sl])
                s_min, s_max = singular_values_extremes(inverse_jacobian_about(u_W, p_WB, p_WE[sl][:, None, :]))
            else:
                if m == "D_inv_camera":
                    q, lo, hi = d_inv_scan(leg_map, p_CA, R_WE[sl], p_WE[sl])
                else:
                    q, lo, hi = n_scan(leg_map, p_CA, R_WE[sl], p_WE[sl], legs)
                s_min, s_max = np.sqrt(np.clip(lo, 0.0, None)), np.sqrt(hi)
            out[f"{m}_s_min"][sl] = s_min
            out[f"{m}_inverse_condition"][sl] = s_min / s_max
            seconds[m] += time.perf_counter() - t0
        reachable[sl] = within_stroke(geometry, q)
    return out, reachable, seconds


def summarize_scan(
    values: dict[str, np.ndarray], reachable: np.ndarray, R_WE, p_WE, threshold: float, measures=MEASURES
) -> dict:
    """Per measure over the reachable poses: minimum and where it occurs, fraction below `threshold`."""
    summary = {}
    idx = np.nonzero(reachable)[0]
    for m in measures:
        ic = values[f"{m}_inverse_condition"][idx]
        k = idx[np.argmin(ic)]
        rpy_deg = np.rad2deg(_rpy(R_WE[k]))
        summary[m] = {
            "min_inverse_condition": float(ic.min()),
            "min_s_min": float(values[f"{m}_s_min"][idx].min()),
            "argmin_position_m": p_WE[k],
            "argmin_rpy_deg": rpy_deg,
            "median_inverse_condition": float(np.median(ic)),
            "fraction_below_threshold": float(np.mean(ic < threshold)),
        }
    return summary


def _rpy(R: np.ndarray) -> np.ndarray:
    """Drake RollPitchYaw angles of R (inverse of models.so3.rotation_from_rpy, away from pitch +-90 deg)."""
    return np.array([np.arctan2(R[2, 1], R[2, 2]), -np.arcsin(np.clip(R[2, 0], -1, 1)), np.arctan2(R[1, 0], R[0, 0])])


@dataclass(frozen=True)
class Ambiguity:
    """Closest pair found: two poses, their leg-direction mismatch (rad, max over legs) and distance."""

    X_first: Pose
    X_second: Pose
    direction_mismatch_rad: float
    distance_m: float
    distance_rad: float
    both_reachable: bool


def leg_direction_mismatch(geometry: HexapodGeometry, X1: Pose, X2: Pose) -> float:
    """Largest angle (rad) between the leg directions u_i (eq. 3) of two poses."""
    _, u1, _ = inverse_kinematics_batch(geometry, X1.R[None], X1.p[None])
    _, u2, _ = inverse_kinematics_batch(geometry, X2.R[None], X2.p[None])
    return float(np.max(np.arccos(np.clip(np.sum(u1 * u2, axis=-1), -1.0, 1.0))))


def direction_ambiguity_search(
    geometry: HexapodGeometry,
    box: WorkspaceBox,
    rng: np.random.Generator,
    n_targets: int = 4,
    n_starts: int = 30,
    min_distance_m: float = 0.01,
    min_distance_rad: float = np.deg2rad(1.0),
) -> tuple[Ambiguity | None, Ambiguity | None, int, int]:
    """Search pairs of distinct reachable poses with (nearly) the same six leg directions.

    For each random reachable target X1, least squares on sum_i ||u_i(X) - u_i(X1)||^2 from random
    reachable starts; solutions farther than min_distance (in position or angle) are candidates.
    Returns (best reachable candidate or None, best candidate of any reach or None, number of
    solves, number of solves that came back to the target), best = smallest direction mismatch.
    """

    R1s, p1s = sample_reachable_poses(geometry, box, n_targets, rng)
    R0s, p0s = sample_reachable_poses(geometry, box, n_targets * n_starts, rng)
    best, best_any, solves, returned = None, None, 0, 0
    for t in range(n_targets):
        X1 = Pose(R1s[t], p1s[t])
        _, u1, _ = inverse_kinematics_batch(geometry, X1.R[None], X1.p[None])

        def pose(x, X1=X1):
            return Pose(rotation_from_rotvec(x[3:]) @ X1.R, X1.p + x[:3])

        def residual(x, u1=u1, pose=pose):
            X = pose(x)
            return (inverse_kinematics_batch(geometry, X.R[None], X.p[None])[1] - u1).ravel()

        for s in range(n_starts):
            k = t * n_starts + s
            x0 = np.concatenate([p0s[k] - X1.p, rotvec_from_rotation(R0s[k] @ X1.R.T)])
            sol = least_squares(residual, x0, xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=200)
            solves += 1
            X2 = pose(sol.x)
            d_m, d_rad = float(np.linalg.norm(sol.x[:3])), float(np.linalg.norm(sol.x[3:]))
            if d_m < min_distance_m and d_rad < min_distance_rad:
                returned += 1
                continue  # converged back to the target itself
            q2 = inverse_kinematics_batch(geometry, X2.R[None], X2.p[None])[0]
            mismatch = leg_direction_mismatch(geometry, X1, X2)
            cand = Ambiguity(X1, X2, mismatch, d_m, d_rad, bool(within_stroke(geometry, q2)[0]))
            if best_any is None or mismatch < best_any.direction_mismatch_rad:
                best_any = cand
            if cand.both_reachable and (best is None or mismatch < best.direction_mismatch_rad):
                best = cand
    return best, best_any, solves, returned
