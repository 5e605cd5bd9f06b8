"""Step 4 of Table I for the axes of the joints at B_j (2005 paper, Section IV-D 2).

Once ^{Ca}T_E is known for every pose of the set (eq. 20, a location seeing three legs), the leg
directions u_{j,k} observed in C_alpha are expressed in {E}; a revolute joint at B_j keeps v_j . u_{j,k} = 0
in {E}, so v_j follows from eq. (5) exactly as in step 1. A universal joint at B_j has one such axis in {E}.
"""
from __future__ import annotations

import numpy as np

from legvision.analysis.leg_calibration import LocationStep1, PoseSetViews, camera_to_end_effector, revolute_axis
from legvision.models.errors import CalibrationError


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
