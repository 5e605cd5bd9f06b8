"""Step 4 of Table I for the joint axes (2005 paper, Section IV-D 2-3).

IV-D 2: once ^{Ca}T_E is known for every pose of the set (eq. 20, a location seeing three legs), the leg
directions u_{j,k} observed in C_alpha are expressed in {E}; a revolute joint at B_j keeps v_j . u_{j,k} = 0
in {E}, so v_j follows from eq. (5) exactly as in step 1.
IV-D 3: with ^{Ca}T_B as well (eq. 22), ^B T_E is known for every pose, and the universal joint axes follow from
an error function based on the inverse kinematic model: for a leg with universal joints at A_j and B_j whose
middle axes are parallel (models/mechanism_joints.universal_residuals), sum_k det(a_j, u_jk, R_BE,k b_j)^2.
"""
from __future__ import annotations

import numpy as np

from scipy.optimize import least_squares

from legvision.analysis.leg_calibration import LocationStep1, PoseSetViews, camera_to_base, camera_to_end_effector, revolute_axis
from legvision.models.errors import CalibrationError
from legvision.models.mechanism import Mechanism
from legvision.models.mechanism_joints import universal_residuals
from legvision.models.so3 import unit


def end_effector_joint_axis(step1: list[LocationStep1], views: list[PoseSetViews], lengths: np.ndarray, p_EB: np.ndarray, leg: int) -> np.ndarray:
    """Unit v_j in {E} of the revolute joint at B_leg: eq. (5) on the leg directions of every pose of every
    location that sees the leg with at least two others (eq. 20-21)."""
    u_E = []
    for s1, pv in zip(step1, views):
        if leg not in pv.legs or len(pv.legs) < 3:
            continue
        slot = pv.legs.index(leg)
        for X_CE, u in zip(camera_to_end_effector(s1, pv, lengths, p_EB), pv.u_C[:, slot]):
            u_E.append(X_CE.R.T @ u)
    if len(u_E) < 2:
        raise CalibrationError(f"Section IV-D 2: leg {leg + 1} is not seen with two others in two poses; its joint axis at B is not identifiable")
    return revolute_axis(np.array(u_E))


def _tangent_basis(v: np.ndarray) -> np.ndarray:
    a = np.eye(3)[np.argmin(np.abs(v))]
    e1 = unit(np.cross(v, a))
    return np.stack([e1, np.cross(v, e1)])


def universal_joint_axes(step1: list[LocationStep1], views: list[PoseSetViews], base: Mechanism, lengths: np.ndarray, p_EB: np.ndarray,
                         leg: int, a0_B: np.ndarray, b0_E: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Section IV-D 3: the outer axes a_j (in {B}) and b_j (in {E}) of the universal joints of leg `leg`, minimizing
    sum over the poses of every location seeing the leg with two others of det(a_j, u_jk, R_BE,k b_j)^2, where
    R_BE,k = R_CB^T R_CE,k (eq. 22, 20) and u_jk in {B}; started from the a-priori axes a0_B, b0_E."""
    R_BE, u_B = [], []
    for s1, pv in zip(step1, views):
        if leg not in pv.legs or len(pv.legs) < 3:
            continue
        R_CB = camera_to_base(s1, pv, base).R
        slot = pv.legs.index(leg)
        for X_CE, u in zip(camera_to_end_effector(s1, pv, lengths, p_EB), pv.u_C[:, slot]):
            R_BE.append(R_CB.T @ X_CE.R)
            u_B.append(R_CB.T @ u)
    if len(R_BE) < 4:
        raise CalibrationError(f"Section IV-D 3: leg {leg + 1} is seen with two others in {len(R_BE)} poses; its four universal-axis "
                               "parameters need at least four")
    Ta, Tb = _tangent_basis(a0_B), _tangent_basis(b0_E)

    def axes(t):
        return unit(a0_B + t[:2] @ Ta), unit(b0_E + t[2:] @ Tb)

    def residuals(t):
        a, b = axes(t)
        return np.array([universal_residuals(a[None], b[None], u[None], R)[0] for R, u in zip(R_BE, u_B)])

    sol = least_squares(residuals, np.zeros(4), x_scale=1e-3, xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)
    return axes(sol.x)
