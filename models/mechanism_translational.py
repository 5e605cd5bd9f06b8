"""Translational mechanisms with linear actuators and parallelogram legs (2005 paper, Fig. 2): Delta-like and Orthoglide-like.

Both have three legs, each an articulated parallelogram modelled by its equivalent link A_jB_j
(Section III-B) whose small sides (length 2b) keep their orientation, so the end-effector only
translates. The joints at the ends of the equivalent link act as universal joints; their axes do
not enter the position kinematics B_j = A_j + L_j u_j, so steps 1-4 identify A_j^0, w_j, L_j and B_j
(the paper: universal-joint axes are estimated in step 4 only "if they have an influence on the
mechanism kinematics"). The camera sees the two bars A_j +- b_j -> B_j +- b_j of each leg.

Geometries (our own dimensions; no published drawing was used for either):
- `linear_delta`: the Delta with linear actuators of Fig. 2: three parallel vertical rails (w = +z)
  at 90, 210, 330 degrees on a 0.35 m circle, legs of 0.55 m, platform joints on a 0.06 m circle at
  the same angles, small sides 0.06 m tangent to the circles; the platform hangs below the carriages.
- `orthoglide_like`: the Orthoglide's layout (three fixed linear joints mounted orthogonally, a platform
  translating in x-y-z: Wenger & Chablat, "Design of a three-axis isotropic parallel manipulator for
  machining applications: the Orthoglide", 2002, arXiv:0705.1282) with our own sizes and our own choice
  of reference configuration: each leg along its actuator at E = 0, legs of 0.40 m, platform joints
  0.04 m from the platform centre on the -x, -y, -z sides, actuator zero 0.25 m behind the carriage
  position at E = 0, small sides 0.06 m.
"""
from __future__ import annotations

import numpy as np

from legvision.models.mechanism import Mechanism

BAR_HALF_SPACING = 0.03  # b (m)
BAR_RADIUS = 0.008  # m


def linear_delta() -> tuple[Mechanism, np.ndarray]:
    """The Delta-like mechanism (module docstring). Returns (mechanism, p_EB), platform centre E at z = 0."""
    ang = np.deg2rad([90.0, 210.0, 330.0])
    radial = np.stack([np.cos(ang), np.sin(ang), np.zeros(3)], axis=1)
    tangent = np.stack([-np.sin(ang), np.cos(ang), np.zeros(3)], axis=1)
    offsets = BAR_HALF_SPACING * np.stack([tangent, -tangent], axis=1)
    mech = Mechanism(
        name="delta",
        p_BA0=0.35 * radial,
        w_B=np.tile([0.0, 0.0, 1.0], (3, 1)),
        lengths=np.full(3, 0.55),
        branch=np.ones(3),
        bar_offsets_B=offsets,
        bar_radius=BAR_RADIUS,
    )
    return mech, 0.06 * radial


def orthoglide_like() -> tuple[Mechanism, np.ndarray]:
    """The Orthoglide-like mechanism (module docstring). Returns (mechanism, p_EB), isotropic configuration at E = 0."""
    e = np.eye(3)
    p_EB = -0.04 * e
    L, q_iso = 0.40, 0.25
    side = np.roll(e, 1, axis=0)  # small sides of leg j along e_{j+1}
    mech = Mechanism(
        name="orthoglide",
        p_BA0=p_EB - (L + q_iso) * e,
        w_B=e,
        lengths=np.full(3, L),
        branch=-np.ones(3),
        bar_offsets_B=BAR_HALF_SPACING * np.stack([side, -side], axis=1),
        bar_radius=BAR_RADIUS,
    )
    return mech, p_EB
