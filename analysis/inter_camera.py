"""Calibration of several cameras from the legs themselves, with no target.

1. Each camera k alone: its ^ckA_i by eq. (39) of the 2006 paper (per leg, where camera k sees the
   leg in configurations of two distinct directions).
2. The pose X_C0Ck of every camera in the reference camera C0 by absolute orientation of the shared
   attachment points (^c0A_i = R ^ckA_i + p) and, as extra vectors, the leg directions both cameras
   measured in the same configurations (scipy's `Rotation.align_vectors`, a weighted Kabsch).
3. One joint bundle adjustment over all cameras: the A_i in C0 (18), the poses of the cameras k >= 1
   in C0 (6 each: a rotation increment exp([d]x) R_init on the left, in C0, and the position), and per
   configuration the six leg directions in C0 (free, as in the eq. 37-39 model: no encoder, no
   platform); residuals: both tangent components of every edge of every camera, weighted by the noise
   of Section VI-A. Gauge: C0 is the reference; the scale comes from the leg radius R (eq. 37-38).
   Its Cramer-Rao bound is the same normal matrix at the true parameters (Gaussian noise of the
   covariance of Section VI-A, as in analysis/calibration/crlb.py).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial.transform import Rotation

from legvision.analysis.calibration.bundle import (_edge_weights, _jacobians, _levenberg_marquardt, _normal_blocks,
                                                   _schur, partial_mask, predicted_edges, tangent_basis)
from legvision.analysis.calibration.crlb import crlb_linear, rms_point_error_bound
from legvision.analysis.calibration.linear import estimate_linear_batch
from legvision.models.calibration_problem import CalibrationProblem, assemble, extremal_leg_lengths, noise_sigma
from legvision.models.camera import CameraModel, observe_legs
from legvision.models.errors import CalibrationError, KinematicsError
from legvision.models.hexapod import HexapodGeometry, inverse_kinematics
from legvision.models.lines import direction_from_edges
from legvision.models.multi_camera import edges_in_reference, fuse_leg_directions
from legvision.models.noise import random_rotvecs
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec, unit

# Weight of a unit leg direction beside a centred attachment point (m) in the absolute orientation:
# a 1 rad direction error counts as a 0.1 m point error (the points are known to ~1 mm, eq. 17's
# directions to ~1 deg in depth, so the points dominate when three or more are shared).
DIRECTION_WEIGHT_M = 0.1
UP_W = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class MultiCameraProblem:
    """The extremal configurations seen by several cameras.

    exact_edges: (K, n, 6, 2, 3) eq. (15)-(16) in each camera's frame, zeros where hidden;
    visible: (K, n, 6) which camera sees which leg in which configuration.
    """

    geometry: HexapodGeometry
    cameras: tuple
    X_WE: tuple
    q: np.ndarray
    labels: tuple
    exact_edges: np.ndarray = field(repr=False)
    visible: np.ndarray = field(repr=False)

    @property
    def n(self) -> int:
        return len(self.X_WE)

    @property
    def K(self) -> int:
        return len(self.cameras)

    @property
    def p_C0A_true(self) -> np.ndarray:
        return self.cameras[0].X_CW.apply(self.geometry.p_WA)

    @property
    def X_C0C_true(self) -> list[Pose]:
        """The true pose of every camera in C0 (identity first)."""
        return [self.cameras[0].X_CW @ c.X_WC for c in self.cameras]

    def camera_problem(self, k: int) -> CalibrationProblem:
        """Camera k alone, as the single-camera calibration sees it."""
        return CalibrationProblem(self.geometry, self.cameras[k], self.X_WE, self.q, self.labels, (),
                                  self.exact_edges[k], self.visible[k])


def multi_camera_configurations(geometry: HexapodGeometry, cameras) -> MultiCameraProblem:
    """The 64 extremal configurations (Section VI-C) that assemble and in which some camera sees a leg."""
    poses, qs, labels, edges, visible = [], [], [], [], []
    for label, q in extremal_leg_lengths(geometry):
        try:
            X = assemble(geometry, q)
        except KinematicsError:
            continue
        obs = [observe_legs(geometry, c, X) for c in cameras]
        if not any(o.visible.any() for o in obs):
            continue
        poses.append(X)
        qs.append(inverse_kinematics(geometry, X)[0])
        labels.append(label)
        edges.append([np.where(o.visible[:, None, None], o.edges, 0.0) for o in obs])
        visible.append([o.visible for o in obs])
    if len(poses) < 2:
        raise CalibrationError(f"only {len(poses)} extremal configuration(s) usable; eq. (39) needs two")
    edges = np.moveaxis(np.array(edges), 1, 0)
    visible = np.moveaxis(np.array(visible, bool), 1, 0)
    return MultiCameraProblem(geometry, tuple(cameras), tuple(poses), np.array(qs), tuple(labels), edges, visible)


def measured_edges(problem: MultiCameraProblem, amplitude_rad: float, rng: np.random.Generator | None) -> np.ndarray:
    """(K, n, 6, 2, 3) edges with the noise of Section VI-A, one independent draw per edge of every camera."""
    if amplitude_rad == 0.0:
        return problem.exact_edges.copy()
    flat = problem.exact_edges.reshape(-1, 3)
    R = rotation_from_rotvec(random_rotvecs(rng, len(flat), amplitude_rad))
    return np.einsum("nij,nj->ni", R, flat).reshape(problem.exact_edges.shape)


def observable_legs(edges: np.ndarray, visible: np.ndarray) -> np.ndarray:
    """(6,) True where one camera's seen edges (n, 6, 2, 3) of the leg span R^3 (eq. 39 has one solution)."""
    return np.array([visible[:, i].sum() >= 2 and np.linalg.matrix_rank(edges[visible[:, i], i].reshape(-1, 3)) == 3
                     for i in range(6)])


def per_camera_linear(edges: np.ndarray, visible: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (39) for each camera: ^ckA_i (K, 6, 3) and covariances (K, 6, 3, 3), NaN for the legs it cannot calibrate."""
    A = np.full(edges.shape[:1] + (6, 3), np.nan)
    cov = np.full(edges.shape[:1] + (6, 3, 3), np.nan)
    for k in range(len(edges)):
        ok = observable_legs(edges[k], visible[k])
        if ok.any():
            a, c = estimate_linear_batch(edges[k][:, ok], radius, visible[k][:, ok])
            A[k, ok], cov[k, ok] = a, c
    return A, cov


def camera_pose_from_legs(p_C0A: np.ndarray, p_CkA: np.ndarray, u_C0: np.ndarray | None = None,
                          u_Ck: np.ndarray | None = None, direction_weight: float = DIRECTION_WEIGHT_M) -> Pose:
    """X_C0Ck with ^c0A_i = R ^ckA_i + p: absolute orientation (scipy Rotation.align_vectors, weighted Kabsch).

    p_C0A, p_CkA: (6, 3), NaN rows (a leg one camera could not calibrate) left out; u_C0, u_Ck: (m, 3)
    leg directions both cameras measured in the same configurations (optional; needed with fewer than
    three shared points).
    """
    shared = np.all(np.isfinite(p_C0A), axis=1) & np.all(np.isfinite(p_CkA), axis=1)
    a, b = np.asarray(p_C0A)[shared], np.asarray(p_CkA)[shared]
    ca, cb = (a.mean(axis=0), b.mean(axis=0)) if len(a) else (np.zeros(3), np.zeros(3))
    vectors_a, vectors_b, weights = [a - ca], [b - cb], [np.ones(len(a))]
    if u_C0 is not None and len(u_C0):
        vectors_a.append(np.asarray(u_C0))
        vectors_b.append(np.asarray(u_Ck))
        weights.append(np.full(len(u_C0), direction_weight**2))
    va, vb, w = np.concatenate(vectors_a), np.concatenate(vectors_b), np.concatenate(weights)
    if len(a) < 1 or np.linalg.matrix_rank(va * np.sqrt(w)[:, None], tol=1e-9) < 2:
        raise CalibrationError(f"camera pose from the legs: {int(shared.sum())} shared attachment point(s) and "
                               f"{0 if u_C0 is None else len(u_C0)} shared direction(s) do not fix the rotation")
    rotation, _ = Rotation.align_vectors(va, vb, weights=w)
    R = rotation.as_matrix()
    return Pose(R, ca - R @ cb)


def shared_directions(edges: np.ndarray, visible: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (17) directions of the (configuration, leg) pairs both camera 0 and camera k see: (m, 3) each."""
    both = visible[0] & visible[k]
    u0 = direction_from_edges(edges[0][both][:, 0], edges[0][both][:, 1])
    uk = direction_from_edges(edges[k][both][:, 0], edges[k][both][:, 1])
    uk = uk * np.sign(np.sum(u0 * uk, axis=1, keepdims=True) + 1e-300)  # eq. (17)'s sign is the edges' order
    return u0, uk  # u0 . (R uk) > 0 holds once R is near: the camera rotations here are below 90 deg


class _MultiCameraModel:
    """Globals: A_i in C0 (18), then per camera k >= 1 (rotation increment 3, position 3); locals: 6 leg directions (12)."""

    n_local = 12

    def __init__(self, edges, visible, radius, sigma, R_init):
        self.K = len(edges)
        self.n_global = 18 + 6 * (self.K - 1)
        self.radius, self.w_edge, self.R_init = radius, 1.0 / sigma, [np.asarray(R) for R in R_init]
        bases = [_edge_weights(edges[k], partial_mask(visible[k])) for k in range(self.K)]
        self.T = [b[0] for b in bases]
        self.seen_weights = [b[1] for b in bases]

    def poses(self, x) -> list[Pose]:
        out = [Pose(np.eye(3), np.zeros(3))]
        for k in range(1, self.K):
            d = x[18 + 6 * (k - 1): 24 + 6 * (k - 1)]
            out.append(Pose(rotation_from_rotvec(d[:3]) @ self.R_init[k], d[3:].copy()))
        return out

    def residual(self, x, U, _unused):
        A = x[:18].reshape(6, 3)
        parts = []
        for k, X in enumerate(self.poses(x)):
            p_CkA = (A - X.p) @ X.R  # R^T (A - p)
            u_Ck = U @ X.R
            e = predicted_edges(np.broadcast_to(p_CkA, U.shape), u_Ck, self.radius)
            r = np.einsum("nkeca,nkec->nkea", self.T[k], e).reshape(len(U), -1) * self.w_edge
            parts.append(r if self.seen_weights[k] is None else r * self.seen_weights[k])
        return np.concatenate(parts, axis=1)

    @staticmethod
    def move_global(x, dx):
        return x + dx

    @staticmethod
    def move_local(U, unused, dl):
        Tu = tangent_basis(U)
        return unit(U + np.einsum("nkca,nka->nkc", Tu, dl.reshape(len(U), 6, 2))), unused


@dataclass
class MultiCameraCalibration:
    """The joint estimate: A_i in C0 (6, 3) with covariance (6, 3, 3); camera poses in C0 with covariance (K-1, 6, 6)
    of (rotation error in C0, rad; position, m); and the per-camera steps it started from."""

    p_C0A: np.ndarray
    p_C0A_cov: np.ndarray
    X_C0C: list
    pose_cov: np.ndarray
    per_camera_p_CA: np.ndarray
    initial_X_C0C: list
    iterations: int
    variance_factor: float


def _joint_information(model, x, U):
    fixed = np.zeros(len(U), dtype=bool)
    r = model.residual(x, U, None)
    J_g, J_l = _jacobians(model, x, U, None)
    U_, V, W, _, _ = _normal_blocks(J_g, J_l, r, fixed)
    S, _ = _schur(U_, V, W, fixed)
    return S


def _split_covariance(cov: np.ndarray, K: int):
    A = np.stack([cov[3 * i:3 * i + 3, 3 * i:3 * i + 3] for i in range(6)])
    poses = np.stack([cov[18 + 6 * k:24 + 6 * k, 18 + 6 * k:24 + 6 * k] for k in range(K - 1)]) if K > 1 else np.zeros((0, 6, 6))
    return A, poses


def _initial_directions(edges, visible, R_C0C, up_C0):
    """(n, 6, 3) fused directions in C0 per configuration (models.multi_camera); the up axis where no camera sees a leg."""
    U = np.empty(edges.shape[1:3] + (3,))
    for j in range(edges.shape[1]):
        u, valid, _ = fuse_leg_directions(edges_in_reference(edges[:, j], R_C0C), visible[:, j], up_C0)
        U[j] = np.where(valid[:, None], u, up_C0)
    return U


def calibrate_cameras(problem: MultiCameraProblem, edges: np.ndarray, amplitude_rad: float,
                      max_iterations: int = 50) -> MultiCameraCalibration:
    """Steps 1-3 of the module docstring on measured edges (K, n, 6, 2, 3) (visibility from the problem)."""
    visible, radius = problem.visible, problem.geometry.leg_radius
    A_k, _ = per_camera_linear(edges, visible, radius)
    if not np.all(np.isfinite(A_k[0])):
        raise CalibrationError(f"camera 0 cannot calibrate legs {np.flatnonzero(~np.isfinite(A_k[0, :, 0])).tolist()} "
                               "by eq. (39): the reference camera must see every leg in two distinct directions")
    initial = [Pose(np.eye(3), np.zeros(3))]
    for k in range(1, problem.K):
        initial.append(camera_pose_from_legs(A_k[0], A_k[k], *shared_directions(edges, visible, k)))
    model = _MultiCameraModel(edges, visible, radius, max(noise_sigma(amplitude_rad), 1e-9), [X.R for X in initial])
    x = np.concatenate([A_k[0].ravel(), *[np.concatenate([np.zeros(3), X.p]) for X in initial[1:]]])
    up_C0 = problem.cameras[0].X_CW.rotate(UP_W)
    U = _initial_directions(edges, visible, np.stack([X.R for X in initial]), up_C0)
    fixed = np.zeros(problem.n, dtype=bool)
    x, U, _, cost, iterations, S = _levenberg_marquardt(model, x, U, None, fixed, max_iterations)
    dof = 4 * int(visible.sum()) - (model.n_global + 12 * problem.n)
    factor = cost / max(dof, 1)
    A_cov, pose_cov = _split_covariance(np.linalg.inv(S) * factor, problem.K)
    return MultiCameraCalibration(x[:18].reshape(6, 3).copy(), A_cov, model.poses(x), pose_cov, A_k, initial,
                                  iterations, factor)


def crlb_cameras(problem: MultiCameraProblem, amplitude_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """CRLB of the joint bundle at the true parameters: A_i in C0 (6, 3, 3) and camera poses (K-1, 6, 6)."""
    truth = problem.X_C0C_true
    model = _MultiCameraModel(problem.exact_edges, problem.visible, problem.geometry.leg_radius,
                              noise_sigma(amplitude_rad), [X.R for X in truth])
    x = np.concatenate([problem.p_C0A_true.ravel(), *[np.concatenate([np.zeros(3), X.p]) for X in truth[1:]]])
    U = np.stack([problem.cameras[0].X_CW.rotate(inverse_kinematics(problem.geometry, X)[1]) for X in problem.X_WE])
    return _split_covariance(np.linalg.inv(_joint_information(model, x, U)), problem.K)


def camera_pose_errors(estimate: list, truth: list) -> np.ndarray:
    """(K-1, 6): rotation error (rotation vector of R_est R_true^T, rad, in C0) and position error (m) of cameras k >= 1."""
    rows = []
    for X, T in zip(estimate[1:], truth[1:]):
        rows.append(np.concatenate([Rotation.from_matrix(X.R @ T.R.T).as_rotvec(), X.p - T.p]))
    return np.array(rows).reshape(-1, 6)


def camera_models_with_poses(cameras, X_C0C: list) -> list[CameraModel]:
    """The cameras re-posed so that camera k sits at X_WC0 X_C0Ck (camera 0's pose kept): what a calibration implies."""
    X_WC0 = cameras[0].X_WC
    return [replace(c, X_WC=X_WC0 @ X) for c, X in zip(cameras, X_C0C)]


def calibration_campaign(problem: MultiCameraProblem, noise_deg: float, reps: int, seed: int,
                         progress=None) -> tuple[dict, MultiCameraCalibration]:
    """`reps` noisy calibrations (repetition r draws from default_rng(SeedSequence([seed, r]))): RMS errors of the A_i
    (joint, and camera 0 alone by eq. 39) and of the camera poses beside their CRLBs; returns (summary, repetition 0)."""
    amplitude = float(np.deg2rad(noise_deg))
    A_errors, single_errors, pose_errors, first = [], [], [], None
    for r in range(reps):
        rng = np.random.default_rng(np.random.SeedSequence([seed, r]).generate_state(1, np.uint64)[0])
        est = calibrate_cameras(problem, measured_edges(problem, amplitude, rng), amplitude)
        first = first or est
        A_errors.append(est.p_C0A - problem.p_C0A_true)
        single_errors.append(est.per_camera_p_CA[0] - problem.p_C0A_true)
        pose_errors.append(camera_pose_errors(est.X_C0C, problem.X_C0C_true))
        if progress:
            progress(r + 1, reps)
    A_errors, single_errors, pose_errors = np.array(A_errors), np.array(single_errors), np.array(pose_errors)
    rms = lambda e: float(np.sqrt(np.mean(np.sum(e**2, axis=-1))))  # noqa: E731
    summary = {"cameras": problem.K, "configurations_used": problem.n, "noise_deg": noise_deg, "reps": reps, "seed": seed,
               "legs_seen_per_camera": problem.visible.sum(axis=1).tolist()}
    if amplitude > 0:
        A_crlb, pose_crlb = crlb_cameras(problem, amplitude)
        single_crlb = crlb_linear(problem.camera_problem(0), amplitude)
        summary["joint_rms_point_error_mm"] = 1e3 * rms(A_errors)
        summary["joint_crlb_rms_point_error_mm"] = 1e3 * rms_point_error_bound(A_crlb)
        summary["camera0_linear_rms_point_error_mm"] = 1e3 * rms(single_errors)
        summary["camera0_linear_crlb_rms_point_error_mm"] = 1e3 * rms_point_error_bound(single_crlb)
        summary["camera_poses"] = [
            {"camera": k + 1,
             "rms_rotation_error_deg": float(np.rad2deg(rms(pose_errors[:, k, :3]))),
             "crlb_rms_rotation_error_deg": float(np.rad2deg(np.sqrt(np.trace(pose_crlb[k][:3, :3])))),
             "rms_position_error_mm": 1e3 * rms(pose_errors[:, k, 3:]),
             "crlb_rms_position_error_mm": float(1e3 * np.sqrt(np.trace(pose_crlb[k][3:, 3:])))}
            for k in range(problem.K - 1)]
    else:
        summary["joint_max_point_error_mm"] = float(1e3 * np.max(np.linalg.norm(A_errors, axis=-1)))
        summary["max_camera_pose_error"] = float(np.max(np.abs(pose_errors))) if pose_errors.size else 0.0
    return summary, first
