"""Revolute joints at A_j and at B_j in a spatial mechanism (2005 paper, Sections III-A, IV-A eq. 5, IV-D 2).

A revolute joint at A_j of axis v_j (fixed in the base) keeps the leg in the plane normal to v_j:
u_j . v_j = 0 in every pose (eq. 5). A revolute joint at B_j of axis v_Ej (fixed in the end-effector) keeps
u_j . (R_BE v_Ej) = 0. Each such joint removes one degree of freedom from the end-effector, so a pose of the
mechanism is found by projecting a free pose onto these constraints (`project_pose`: Gauss-Newton, least-norm
steps in the pose's 6 coordinates). `hexaglide_with_revolute_joints` is the Hexaglide-like design of
models/mechanism.py with a revolute joint at A_1 and one at B_4 (our own choice of legs and axes).
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from legvision.models.errors import KinematicsError
from legvision.models.mechanism import Mechanism, hexaglide_like
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec, unit

HOME = Pose(np.eye(3), [0.0, 0.0, 0.5])  # the Hexaglide-like platform's nominal pose (analysis/mechanism_experiment.py)


def joint_residuals(mech: Mechanism, p_EB: np.ndarray, v_EB: np.ndarray, X_BE: Pose, universal=None) -> np.ndarray:
    """u_j . v_j for the revolute joints at A_j, then u_j . (R_BE v_Ej) for those at B_j (NaN rows: no such joint),
    then universal_residuals for the universal-universal legs `universal` = (a_B, b_E) if given."""
    p_BB = X_BE.apply(p_EB)
    u = mech.leg_directions(mech.actuator_positions(p_BB), p_BB)
    rev_A, rev_B = mech.revolute, np.all(np.isfinite(v_EB), axis=1)
    out = [np.sum(u[rev_A] * mech.revolute_axis_B[rev_A], axis=1), np.sum(u[rev_B] * X_BE.rotate(v_EB[rev_B]), axis=1)]
    if universal is not None:
        out.append(universal_residuals(universal[0], universal[1], u, X_BE.R))
    return np.concatenate(out)


def universal_residuals(a_B: np.ndarray, b_E: np.ndarray, u_B: np.ndarray, R_BE: np.ndarray) -> np.ndarray:
    """det(a_j, u_j, R_BE b_j) for the legs with universal joints at A_j and B_j (finite rows of a_B).

    a_j: the base-side axis of the universal joint at A_j (fixed in {B}); b_j: the end-effector-side axis of the one
    at B_j (fixed in {E}). The two middle axes are parallel and normal to the leg (a PUU leg), so the middle axis is
    normal to a_j, to u_j and to R_BE b_j: the three are coplanar. This is the inverse-kinematic constraint through
    which the universal axes act on the mechanism (Section IV-D 3): the end-effector's orientation depends on them.
    """
    rows = np.all(np.isfinite(a_B), axis=1)
    return np.einsum("ij,ij->i", np.cross(a_B[rows], u_B[rows]), (R_BE @ b_E[rows].T).T)


def project_pose(X_BE: Pose, residuals, tol: float = 1e-13, max_iter: int = 30, step: float = 1e-7) -> Pose:
    """The pose near X_BE where residuals(pose) = 0 (Gauss-Newton with least-norm steps over the rotation vector
    and translation, Jacobian by central differences). Raises KinematicsError when it does not converge."""
    def moved(x):
        return Pose(rotation_from_rotvec(x[:3]) @ X_BE.R, X_BE.p + x[3:])

    x = np.zeros(6)
    for _ in range(max_iter):
        r = residuals(moved(x))
        if np.max(np.abs(r), initial=0.0) < tol:
            return moved(x)
        J = np.empty((len(r), 6))
        for i in range(6):
            d = np.zeros(6)
            d[i] = step
            J[:, i] = (residuals(moved(x + d)) - residuals(moved(x - d))) / (2 * step)
        x = x - np.linalg.lstsq(J, r, rcond=None)[0]
    raise KinematicsError(f"no pose satisfies the joint constraints near the sampled one (residual {np.max(np.abs(r)):.1e})")


def hexaglide_with_revolute_joints() -> tuple[Mechanism, np.ndarray, np.ndarray]:
    """The Hexaglide-like design with a revolute joint at A_1 and one at B_4; returns (mechanism, p_EB, v_EB).

    Both axes are normal to the plane of their leg and its rail at the home pose (v_1 = w_1 x u_1, v_E4 = R_EB (w_4 x u_4)),
    so the leg swings in that plane; v_EB has NaN rows for the spherical joints at B."""
    mech, p_EB = hexaglide_like()
    p_BB = HOME.apply(p_EB)
    u = mech.leg_directions(mech.actuator_positions(p_BB), p_BB)
    v_A = np.full((mech.n_legs, 3), np.nan)
    v_A[0] = unit(np.cross(mech.w_B[0], u[0]))
    v_EB = np.full((mech.n_legs, 3), np.nan)
    v_EB[3] = HOME.R.T @ unit(np.cross(mech.w_B[3], u[3]))
    return replace(mech, name="hexaglide-revolute", revolute_axis_B=v_A), p_EB, v_EB


def delta_with_universal_joints() -> tuple[Mechanism, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """A 3-PUU translational mechanism: the Delta-like rails and sizes of models/mechanism_translational.py, but each
    leg a single bar with universal joints at A_j and B_j (our own design). Both outer axes are tangent to the rails'
    circle (a_j = b_j at the design), the middle ones normal to the leg. With the design's axes the end-effector only
    translates; with a_j != b_j it turns a little as it moves. Returns (mechanism, p_EB, (a_B, b_E))."""
    from legvision.models.mechanism_translational import linear_delta

    mech, p_EB = linear_delta()
    ang = np.deg2rad([90.0, 210.0, 330.0])
    tangent = np.stack([-np.sin(ang), np.cos(ang), np.zeros(3)], axis=1)
    return replace(mech, name="delta-universal", bar_offsets_B=np.zeros((3, 1, 3))), p_EB, (tangent, tangent.copy())


def perturbed_axes(v_EB: np.ndarray, rng: np.random.Generator, angle_sigma: float = 0.003) -> np.ndarray:
    """Each axis of v_EB turned by N(0, angle_sigma) per component of a rotation vector (NaN rows kept)."""
    R = rotation_from_rotvec(rng.normal(0.0, angle_sigma, size=(len(v_EB), 3)))
    return np.where(np.isfinite(v_EB), np.einsum("nij,nj->ni", R, np.nan_to_num(v_EB)), np.nan)
