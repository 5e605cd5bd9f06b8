"""A rigid pose X_AB = (R_AB, p_AB) on numpy arrays, with Drake's composition rules.

Plain numpy keeps the hot paths (Monte Carlo, scans, LeafSystem calcs) fast;
`to_drake`/`from_drake` convert at the Drake boundary.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from legvision.models.so3 import rotation_from_rotvec, rotvec_from_rotation


@dataclass(frozen=True)
class Pose:
    """X_AB: rotation R_AB (3x3) and translation p_AB (3,) of frame B in frame A."""

    R: np.ndarray
    p: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "R", np.array(self.R, dtype=float).reshape(3, 3))
        object.__setattr__(self, "p", np.array(self.p, dtype=float).reshape(3))

    @staticmethod
    def identity() -> "Pose":
        return Pose(np.eye(3), np.zeros(3))

    def inverse(self) -> "Pose":
        return Pose(self.R.T, -self.R.T @ self.p)

    def __matmul__(self, other: "Pose") -> "Pose":
        """X_AC = X_AB @ X_BC."""
        return Pose(self.R @ other.R, self.R @ other.p + self.p)

    def apply(self, p_B: np.ndarray) -> np.ndarray:
        """p_A = X_AB * p_B for points of shape (..., 3)."""
        return np.asarray(p_B) @ self.R.T + self.p

    def rotate(self, v_B: np.ndarray) -> np.ndarray:
        """v_A = R_AB v_B for vectors of shape (..., 3)."""
        return np.asarray(v_B) @ self.R.T

    def moved_by_spatial_twist(self, omega_A: np.ndarray, v_AO: np.ndarray, dt: float) -> "Pose":
        """Pose after frame B moves for dt with spatial velocity (omega, v of the point at A's origin), expressed in A."""
        dR = rotation_from_rotvec(np.asarray(omega_A) * dt)
        # A point P of B moves with v_AO + omega x P.
        # For constant twist, first order is enough for finite differences; use the exact screw for omega=0.
        return Pose(dR @ self.R, dR @ self.p + np.asarray(v_AO) * dt)

    def to_drake(self):
        return RigidTransform(RotationMatrix(self.R), self.p)

    @staticmethod
    def from_drake(X) -> "Pose":
        return Pose(X.rotation().matrix(), X.translation())


def small_motion(X: Pose, rng: np.random.Generator, shift=0.003, angle_deg=0.3) -> Pose:
    """X moved by a random twist of at most `shift` m and `angle_deg` deg (one camera period)."""
    w = rng.normal(size=3)
    w *= np.deg2rad(angle_deg) * rng.uniform() / np.linalg.norm(w)
    d = rng.normal(size=3)
    d *= shift * rng.uniform() / np.linalg.norm(d)
    return Pose(rotation_from_rotvec(w) @ X.R, X.p + d)


def pose_between(a, b, fraction: float):
    """The pose a fraction of the way from a to b (translation and rotation vector interpolated)."""
    w = rotvec_from_rotation(a.R.T @ b.R)
    return Pose(a.R @ rotation_from_rotvec(fraction * w), a.p + fraction * (b.p - a.p))
