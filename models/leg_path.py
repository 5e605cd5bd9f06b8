"""Paths of the platform and the desired leg directions u_di(t), du_di/dt they give (the moving target of eq. 20).

A path is a sequence of poses (start, via-points, goal) joined by SE(3) geodesics, X(s) = X_k exp(s xi_k)
with xi_k = log(X_k^-1 X_k+1) (a screw motion at constant body twist), each timed by the minimum-jerk
profile s(t) = 10 a^3 - 15 a^4 + 6 a^5, a = (t - t_k)/(t_k+1 - t_k), so the platform stops at every
via-point and the target's velocity is continuous. Before t = 0 the target is the start, after the last
time the goal.

u_di(t) follows from eq. (3): u_i = (p_E + R_E B_i - A_i)/q_i, and its derivative from the platform's
twist: du_i/dt = (I - u_i u_i^T)(v_E + omega x R_E B_i)/q_i, both rotated into the camera frame.

`check_path` refuses, before the run, a path that leaves the stroke, loses the camera's sight of the
servoed legs or passes near a singularity (the inverse condition numbers of `legvision singularity`:
N^T of the servoed legs, eq. 29, and D of eq. 5 about the platform centre), naming the time, the pose
and the leg.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from legvision.models.camera import CameraModel, observe_legs
from legvision.models.errors import ConfigError, KinematicsError, VisibilityError
from legvision.models.hexapod import HexapodGeometry, inverse_jacobian_about, inverse_kinematics
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec, rotation_from_rpy, rotvec_from_rotation, skew
from legvision.models.vision_kinematics import interaction_matrices_M, interaction_matrices_N, stack_rows


def _V(phi: np.ndarray) -> np.ndarray:
    """The left Jacobian of SO(3): p = V(phi) rho in the SE(3) exponential."""
    theta = float(np.linalg.norm(phi))
    K = skew(phi)
    if theta < 1e-8:
        return np.eye(3) + 0.5 * K + K @ K / 6.0
    return np.eye(3) + (1 - np.cos(theta)) / theta**2 * K + (theta - np.sin(theta)) / theta**3 * (K @ K)


def se3_exp(xi: np.ndarray) -> Pose:
    """exp of the body twist xi = (rho, phi) (translation part first), the pose after a unit time of that twist."""
    rho, phi = np.asarray(xi[:3], dtype=float), np.asarray(xi[3:], dtype=float)
    return Pose(rotation_from_rotvec(phi), _V(phi) @ rho)


def se3_log(X: Pose) -> np.ndarray:
    """The body twist xi = (rho, phi) with se3_exp(xi) = X (rotation angle in [0, pi])."""
    phi = rotvec_from_rotation(X.R)
    return np.concatenate([np.linalg.solve(_V(phi), X.p), phi])


def minimum_jerk(a: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """s(a) = 10a^3 - 15a^4 + 6a^5 and ds/da on [0, 1] (clamped outside)."""
    a = np.clip(a, 0.0, 1.0)
    return 10 * a**3 - 15 * a**4 + 6 * a**5, 30 * a**2 - 60 * a**3 + 30 * a**4


@dataclass(frozen=True)
class PosePath:
    """Poses X_WE (start, via-points..., goal) reached at `times` (the start at 0), joined by timed SE(3) geodesics."""

    poses: tuple[Pose, ...]
    times: tuple[float, ...]

    def __post_init__(self):
        if len(self.poses) < 2 or len(self.times) != len(self.poses):
            raise ConfigError(f"a path needs at least two poses and one time per pose, got {len(self.poses)} and {len(self.times)}")
        if self.times[0] != 0.0 or np.any(np.diff(self.times) <= 0):
            raise ConfigError(f"path times must start at 0 and increase, got {list(self.times)}")
        object.__setattr__(self, "_twists", [se3_log(a.inverse() @ b) for a, b in zip(self.poses[:-1], self.poses[1:])])

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def segment_twist(self, k: int) -> np.ndarray:
        """xi_k = log(X_k^-1 X_k+1), the body twist of segment k over its unit parameter."""
        return self._twists[k]

    def state(self, t: float) -> tuple[Pose, np.ndarray, np.ndarray]:
        """X_WE(t), the angular velocity omega_W and the velocity v_W of the platform origin, both in W."""
        if t <= 0.0:
            return self.poses[0], np.zeros(3), np.zeros(3)
        if t >= self.times[-1]:
            return self.poses[-1], np.zeros(3), np.zeros(3)
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        span = self.times[k + 1] - self.times[k]
        s, ds = minimum_jerk((t - self.times[k]) / span)
        xi = self._twists[k]
        X = self.poses[k] @ se3_exp(s * xi)
        rate = ds / span  # ds/dt
        return X, X.R @ (xi[3:] * rate), X.R @ (xi[:3] * rate)


def path_from_offsets(start: Pose, offsets, times=None, duration: float | None = None,
                      radius: float = 0.2) -> PosePath:
    """The path from `start` through poses given as [x, y, z (m), roll, pitch, yaw (deg)] in the start frame.

    times: the arrival time at each offset (s); None splits `duration` in proportion to each geodesic's length
    sqrt(|rho|^2 + (radius theta)^2) (radius turns angles into lengths: the platform's size).
    """
    poses = [start] + [start @ Pose(rotation_from_rpy(np.deg2rad(o[3:6])), o[:3])
                       for o in (np.asarray(o, dtype=float) for o in offsets)]
    if times is None or len(times) == 0:
        if duration is None:
            raise ConfigError("a path needs its times or a duration")
        lengths = []
        for a, b in itertools.pairwise(poses):
            xi = se3_log(a.inverse() @ b)
            lengths.append(np.hypot(np.linalg.norm(xi[:3]), radius * np.linalg.norm(xi[3:])))
        total = float(np.sum(lengths))
        if total <= 0:
            raise ConfigError("the path's poses are all equal")
        times = duration * np.cumsum(lengths) / total
    if len(times) != len(poses) - 1:
        raise ConfigError(f"trajectory.times: expected {len(poses) - 1} times (one per via-point and the goal), got {len(times)}")
    return PosePath(tuple(poses), (0.0, *(float(t) for t in times)))


def desired_directions_and_rates(geometry: HexapodGeometry, camera: CameraModel, X_WE: Pose, omega_W, v_W):
    """u_di (6, 3) and du_di/dt (6, 3) in C at the pose X_WE moving with (omega_W, v_W): eq. (3) and its derivative."""
    d = X_WE.apply(geometry.p_EB) - geometry.p_WA
    q = np.linalg.norm(d, axis=1)
    u = d / q[:, None]
    d_dot = v_W + np.cross(omega_W, X_WE.rotate(geometry.p_EB))
    u_dot = (d_dot - u * np.sum(u * d_dot, axis=1, keepdims=True)) / q[:, None]
    return camera.X_CW.rotate(u), camera.X_CW.rotate(u_dot)


@dataclass(frozen=True)
class PathReport:
    """What `check_path` found along the path: the smallest stroke margin (m) and inverse condition numbers."""

    samples: int
    min_stroke_margin_m: float
    min_rcond_N: float
    min_rcond_D: float


def _rpy_deg(R: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (deg) with R = Rz(yaw) Ry(pitch) Rx(roll)."""
    pitch = np.arcsin(np.clip(-R[2, 0], -1.0, 1.0))
    return np.rad2deg([np.arctan2(R[2, 1], R[2, 2]), pitch, np.arctan2(R[1, 0], R[0, 0])])


def describe_pose(X: Pose, start: Pose) -> str:
    """The pose as the configuration writes it: offset (mm) and roll, pitch, yaw (deg) in the start frame."""
    rel = start.inverse() @ X
    p, rpy = 1e3 * rel.p, _rpy_deg(rel.R)
    return f"[{p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f}] mm, [{rpy[0]:.2f}, {rpy[1]:.2f}, {rpy[2]:.2f}] deg"


def check_path(geometry: HexapodGeometry, camera: CameraModel, path: PosePath, legs, p_CA: np.ndarray,
               min_rcond: float, samples_per_second: float = 100.0) -> PathReport:
    """Raise a LegvisionError naming the time, the pose and the leg where `path` leaves the workspace; else a report.

    Checked at `samples_per_second` along the path (at least 50 per segment) and at every via-point: every leg in
    [q_min, q_max]; three servoed legs visible; the inverse condition numbers of N^T (servoed legs, the pose taken as
    its own goal) and of D (eq. 5, about the platform centre) at least `min_rcond`.
    """
    legs = list(legs)
    times = [0.0]
    for a, b in zip(path.times[:-1], path.times[1:]):
        n = max(50, int(np.ceil((b - a) * samples_per_second)))
        times.extend(np.linspace(a, b, n + 1)[1:])
    start = path.poses[0]
    margin, rcond_N, rcond_D = np.inf, np.inf, np.inf
    for t in times:
        X, _, _ = path.state(t)
        q, u_W = inverse_kinematics(geometry, X)
        where = f"at t = {t:.2f} s (pose {describe_pose(X, start)})"
        over = np.maximum(geometry.stroke_min - q, q - geometry.stroke_max)
        if np.any(over > 1e-9):
            i = int(np.argmax(over))
            raise KinematicsError(f"the path leaves the workspace {where}: leg {i} would need {q[i]:.4f} m, "
                                  f"stroke [{geometry.stroke_min}, {geometry.stroke_max}] m")
        margin = min(margin, float(-over.max()))
        seen = observe_legs(geometry, camera, X).visible[legs]
        if seen.sum() < 3:
            raise VisibilityError(f"the camera sees only {int(seen.sum())} of the servoed legs {legs} {where} (three needed)")
        u_C = camera.X_CW.rotate(u_W)
        N_T = stack_rows(interaction_matrices_N(interaction_matrices_M(u_C[legs], p_CA[legs], q[legs]), u_C[legs]))
        D = inverse_jacobian_about(u_W, X.apply(geometry.p_EB), X.p)
        for name, J in (("N^T of legs " + str(legs), N_T), ("the inverse Jacobian D (eq. 5)", D)):
            s = np.linalg.svd(J, compute_uv=False)
            r = float(s[-1] / s[0])
            if r < min_rcond:
                raise KinematicsError(f"the path passes near a singularity {where}: {name} has sigma_min/sigma_max "
                                      f"= {r:.1e} < trajectory.min_rcond = {min_rcond:g}")
            if J is N_T:
                rcond_N = min(rcond_N, r)
            else:
                rcond_D = min(rcond_D, r)
    return PathReport(len(times), margin, rcond_N, rcond_D)
