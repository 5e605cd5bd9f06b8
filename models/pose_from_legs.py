"""The platform pose from the observed legs and the encoders ("vision as a sensor", 2006 paper, Section I-1).

Eq. (11) in the camera frame, q_i u_i = R_CE B_i + t_CE - A_i, read the other way: each visible leg
puts its platform attachment point at B_i = A_i + q_i u_i (measured direction, encoder length, model
^cA_i); the rigid motion carrying the model ^eB_i onto those points (least squares, Kabsch) is the
pose. With the pose, the inverse kinematics (eq. 2) of the same model gives joint targets.
"""
from __future__ import annotations

import numpy as np

from legvision.models.errors import KinematicsError
from legvision.models.pose import Pose


def fit_rigid_transform(p_E: np.ndarray, p_C: np.ndarray) -> Pose:
    """X_CE minimizing sum_i ||X_CE p_E[i] - p_C[i]||^2 (Kabsch, SVD of the cross-covariance); n >= 3 points."""
    p_E, p_C = np.asarray(p_E, dtype=float), np.asarray(p_C, dtype=float)
    if len(p_E) < 3:
        raise KinematicsError(f"a rigid pose needs at least three points, got {len(p_E)}")
    mean_E, mean_C = p_E.mean(axis=0), p_C.mean(axis=0)
    H = (p_E - mean_E).T @ (p_C - mean_C)
    U, s, Vt = np.linalg.svd(H)
    if s[1] < 1e-12 * max(s[0], 1e-300):
        raise KinematicsError("the points are collinear: their rigid pose is not unique")
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return Pose(R, mean_C - R @ mean_E)


def platform_pose_from_legs(u_C: np.ndarray, q: np.ndarray, p_CA: np.ndarray, p_EB: np.ndarray,
                            valid: np.ndarray | None = None) -> Pose:
    """X_CE from measured leg directions u_C (6, 3), encoder lengths q (6,) and the model (^cA_i, ^eB_i).

    Only the legs where `valid` is True are used (at least three).
    """
    valid = np.ones(len(q), dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
    p_CB = np.asarray(p_CA)[valid] + np.asarray(q)[valid, None] * np.asarray(u_C)[valid]
    return fit_rigid_transform(np.asarray(p_EB)[valid], p_CB)


def joint_targets(X_CE: Pose, p_CA: np.ndarray, p_EB: np.ndarray) -> np.ndarray:
    """Eq. (2) with the model: q_i = ||X_CE ^eB_i - ^cA_i|| (6,)."""
    return np.linalg.norm(X_CE.apply(p_EB) - p_CA, axis=1)
