"""The Gough-Stewart hexapod: geometry, inverse kinematics (eq. 2-3), forward kinematics.

Frames (monogram notation): W = base, welded to the world; E = platform (end-effector).
Points A_i are the base attachment points (expressed in W), B_i the platform ones (in E).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from legvision.models.errors import KinematicsError
from legvision.models.pose import Pose
from legvision.models.so3 import cross, rotation_from_rotvec


@dataclass(frozen=True)
class HexapodGeometry:
    """Attachment points, stroke and observed leg radius of a hexapod.

    Args:
        p_WA: (6, 3) base attachment points A_i in the base frame W (m).
        p_EB: (6, 3) platform attachment points B_i in the platform frame E (m).
        stroke_min, stroke_max: leg-length limits q_min, q_max (m).
        leg_radius: radius R of the observed cylinder of each leg, whose axis passes through A_i (m).
    """

    p_WA: np.ndarray
    p_EB: np.ndarray
    stroke_min: float
    stroke_max: float
    leg_radius: float

    def __post_init__(self):
        object.__setattr__(self, "p_WA", np.array(self.p_WA, dtype=float).reshape(6, 3))
        object.__setattr__(self, "p_EB", np.array(self.p_EB, dtype=float).reshape(6, 3))

    @property
    def q_median(self) -> float:
        """q_med = (q_max + q_min)/2, the joint value of the sensorless variant (Section IV-C)."""
        return 0.5 * (self.stroke_min + self.stroke_max)

    def home_pose(self) -> Pose:
        """X_WE with all legs at minimum length (the reference configuration of Section VI-B)."""
        return pose_with_equal_legs(self, self.stroke_min)


def table_de_stewart(
    base_radius: float = 0.270,
    base_half_angle_deg: float = 4.25,
    platform_radius: float = 0.195,
    platform_half_angle_deg: float = 5.885,
    stroke_min: float = 0.345,
    stroke_max: float = 0.485,
    leg_radius: float = 0.02,
) -> HexapodGeometry:
    """The DeltaLab "Table de Stewart" of Section VI (2006 paper), misprint corrected.

    The printed angle step k*pi/3 is read as 2k*pi/3, with the platform ring turned by pi/3 so
    that each leg joins the nearer point of the neighbouring pair (shared/papers/README.md):
    A_2k at 2k*pi/3 + alpha, A_2k+1 at 2k*pi/3 - alpha,
    B_2k at 2k*pi/3 + pi/3 - beta, B_2k+1 at 2k*pi/3 - pi/3 + beta.
    """
    alpha = np.deg2rad(base_half_angle_deg)
    beta = np.deg2rad(platform_half_angle_deg)
    a_angles, b_angles = [], []
    for k in range(3):
        step = 2.0 * k * np.pi / 3.0
        a_angles += [step + alpha, step - alpha]
        b_angles += [step + np.pi / 3.0 - beta, step - np.pi / 3.0 + beta]
    a = np.array(a_angles)
    b = np.array(b_angles)
    p_WA = base_radius * np.stack([np.cos(a), np.sin(a), np.zeros(6)], axis=1)
    p_EB = platform_radius * np.stack([np.cos(b), np.sin(b), np.zeros(6)], axis=1)
    return HexapodGeometry(p_WA, p_EB, stroke_min, stroke_max, leg_radius)


def pose_with_equal_legs(geometry: HexapodGeometry, length: float) -> Pose:
    """X_WE of the untilted platform, centred above the base, with all six legs of `length`.

    Valid for geometries with the A_i and B_i on two coaxial circles (the DeltaLab robot).
    """
    horizontal = geometry.p_EB[0, :2] - geometry.p_WA[0, :2]
    height_sq = length**2 - horizontal @ horizontal
    if height_sq <= 0:
        raise KinematicsError(f"legs of {length} m cannot lift the platform off the base")
    pose = Pose(np.eye(3), [0.0, 0.0, np.sqrt(height_sq)])
    q = leg_lengths(geometry, pose)
    if not np.allclose(q, length, atol=1e-9):
        raise KinematicsError("pose_with_equal_legs needs A_i and B_i on two coaxial circles")
    return pose


def leg_vectors(geometry: HexapodGeometry, X_WE: Pose) -> np.ndarray:
    """A_iB_i in W for one pose: (6, 3)."""
    return X_WE.apply(geometry.p_EB) - geometry.p_WA


def leg_lengths(geometry: HexapodGeometry, X_WE: Pose) -> np.ndarray:
    """Inverse kinematics, eq. (2): q_i = ||A_iB_i||."""
    return np.linalg.norm(leg_vectors(geometry, X_WE), axis=1)


def inverse_kinematics(geometry: HexapodGeometry, X_WE: Pose) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (2)-(3): leg lengths q (6,) and unit leg directions u_W (6, 3), from A_i towards B_i."""
    d = leg_vectors(geometry, X_WE)
    q = np.linalg.norm(d, axis=1)
    return q, d / q[:, None]


def inverse_kinematics_batch(geometry: HexapodGeometry, R_WE: np.ndarray, p_WE: np.ndarray):
    """Eq. (2)-(3) over N poses: R_WE (N, 3, 3), p_WE (N, 3) -> q (N, 6), u_W (N, 6, 3), p_WB (N, 6, 3)."""
    p_WB = np.einsum("nij,kj->nki", R_WE, geometry.p_EB) + p_WE[:, None, :]
    d = p_WB - geometry.p_WA[None]
    q = np.linalg.norm(d, axis=2)
    return q, d / q[..., None], p_WB


def within_stroke(geometry: HexapodGeometry, q: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """True where every leg length lies in [q_min, q_max] (last axis = legs)."""
    q = np.asarray(q)
    return np.all((q >= geometry.stroke_min - tol) & (q <= geometry.stroke_max + tol), axis=-1)


def inverse_jacobian_about(u_W: np.ndarray, p_WB: np.ndarray, p_WC: np.ndarray) -> np.ndarray:
    """Eq. (5)/(10): rows [u_i^T, ((B_i - C) x u_i)^T], q_dot = D (v_C, omega) for a platform twist about C."""
    return np.concatenate([u_W, cross(p_WB - p_WC, u_W)], axis=-1)


def forward_kinematics_batch(geometry: HexapodGeometry, q: np.ndarray, R_WE: np.ndarray, p_WE: np.ndarray,
                             tol: float = 1e-12, max_iterations: int = 20, return_legs: bool = False):
    """Forward kinematics of N leg-length sets q (N, 6) by Newton on eq. (2) from nearby seed poses (N, 3, 3), (N, 3).

    The seeds must be close (e.g. the previous pose of a trajectory): plain Newton steps with the Jacobian of
    eq. (5) about the platform centre. Returns (R_WE, p_WE), plus `inverse_kinematics_batch` at that pose with
    return_legs. Raises KinematicsError when some pose does not converge.
    """
    R_WE, p_WE = np.array(R_WE, dtype=float), np.array(p_WE, dtype=float)
    for _ in range(max_iterations):
        legs = inverse_kinematics_batch(geometry, R_WE, p_WE)
        q_now, u_W, p_WB = legs
        r = q_now - q
        if np.max(np.abs(r)) < tol:
            return (R_WE, p_WE, legs) if return_legs else (R_WE, p_WE)
        step = -np.linalg.solve(inverse_jacobian_about(u_W, p_WB, p_WE[:, None, :]), r[..., None])[..., 0]
        R_WE = rotation_from_rotvec(step[:, 3:]) @ R_WE
        p_WE = p_WE + step[:, :3]
    legs = inverse_kinematics_batch(geometry, R_WE, p_WE)
    residual = float(np.max(np.abs(legs[0] - q)))
    if residual < 1e-9:
        return (R_WE, p_WE, legs) if return_legs else (R_WE, p_WE)
    raise KinematicsError(f"forward kinematics did not converge: residual {residual:.3e} m after {max_iterations} "
                          "Newton steps (seed too far, or leg lengths not assemblable)")


@dataclass(frozen=True)
class ForwardKinematicsResult:
    """Outcome of `forward_kinematics`: the pose, Newton iterations used and final residual (m)."""

    X_WE: Pose
    iterations: int
    residual: float


def forward_kinematics(
    geometry: HexapodGeometry,
    q: np.ndarray,
    seed: Pose | None = None,
    tol: float = 1e-12,
    max_iterations: int = 100,
    check_stroke: bool = True,
) -> ForwardKinematicsResult:
    """Forward kinematics by damped (Levenberg-Marquardt) Newton on eq. (2) from a seed pose.

    The pose is updated by a platform twist about its centre; the Jacobian is eq. (5).
    Raises KinematicsError when a leg is out of stroke or the iteration does not converge.
    """
    q = np.asarray(q, dtype=float).reshape(6)
    if check_stroke and not within_stroke(geometry, q):
        bad = [i for i in range(6) if not geometry.stroke_min - 1e-9 <= q[i] <= geometry.stroke_max + 1e-9]
        raise KinematicsError(
            f"leg {bad[0]} length {q[bad[0]]:.6f} m is outside the stroke "
            f"[{geometry.stroke_min}, {geometry.stroke_max}] m"
        )
    X = seed if seed is not None else geometry.home_pose()
    damping = 1e-6
    r = leg_lengths(geometry, X) - q
    cost = r @ r
    for iteration in range(1, max_iterations + 1):
        _, u = inverse_kinematics(geometry, X)
        p_WB = X.apply(geometry.p_EB)
        J = inverse_jacobian_about(u, p_WB, X.p)
        JTJ = J.T @ J
        g = J.T @ r
        while True:
            step = -np.linalg.solve(JTJ + damping * np.diag(np.diag(JTJ) + 1e-12), g)
            X_new = Pose(rotation_from_rotvec(step[3:]) @ X.R, X.p + step[:3])
            r_new = leg_lengths(geometry, X_new) - q
            cost_new = r_new @ r_new
            if cost_new <= cost or damping > 1e12:
                break
            damping *= 10.0
        X, r, cost = X_new, r_new, cost_new
        damping = max(damping / 10.0, 1e-12)
        residual = float(np.max(np.abs(r)))
        if residual < tol:
            return ForwardKinematicsResult(X, iteration, residual)
    residual = float(np.max(np.abs(r)))
    if residual < 1e-9:
        return ForwardKinematicsResult(X, max_iterations, residual)
    raise KinematicsError(
        f"forward kinematics did not converge: residual {residual:.3e} m after {max_iterations} iterations "
        "(leg lengths not assemblable, or the seed is too far)"
    )
