"""Steps 1-4 of Table I (2005 paper) from the observations of each camera location, whoever made them.

The simulated experiment (analysis.mechanism_experiment) and a recording (analysis.mechanism_recording) both
arrive here with, per camera location, the bar axes seen with each actuator locked (step 1, eq. 4-6) and the
leg directions over the pose set (steps 2-4). The three families differ only in the functions they call:
the I4 (Section V-C), spatial mechanisms (Sections III-IV: Hexaglide-, Delta-, Orthoglide-like) and planar
ones (Section III-D, eq. 10 and 18).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from legvision.analysis import leg_calibration as lc
from legvision.analysis.mechanism_planar import step2_planar, step4_planar
from legvision.models.mechanism import Mechanism
from legvision.models.mechanism_i4 import I4Parameters


@dataclass(frozen=True)
class LocationObservations:
    """What camera location alpha saw: its legs N_alpha, per leg the views at each actuator position (step 1),
    and the pose set (steps 2-4)."""

    legs: tuple[int, ...]
    locked: tuple[tuple[lc.LockedActuatorViews, ...], ...]  # [leg of `legs`][actuator position]
    pose_set: lc.PoseSetViews


@dataclass(frozen=True)
class SpatialIdentification:
    """Steps 1-4 of a spatial or planar mechanism: step 1 per location, the base (step 2) with the lengths
    (step 3), the end-effector joint centres (step 4), and the eq. (4) residuals of every leg."""

    locations: list[lc.LocationStep1]
    base: Mechanism
    p_EB: np.ndarray
    residuals: np.ndarray

    @property
    def lengths(self) -> np.ndarray:
        return self.base.lengths


def identify_i4(observations: list[LocationObservations], a_priori: I4Parameters) -> tuple[I4Parameters, np.ndarray]:
    """Section V-C: step 1 from each leg locked at one position, then q02, q03, q04, H (F1), L (F2), S, S' (F3).
    Returns the identified parameters and the eq. (4) residuals."""
    s1 = [lc.i4_step1([positions[0] for positions in o.locked], a_priori.q02) for o in observations]
    views = [o.pose_set for o in observations]
    q02, q03, q04, H = lc.i4_step2(s1, a_priori)
    L = lc.i4_step3(s1, views, a_priori.L)
    S, S_prime = lc.i4_step4(s1, views, L, H)
    identified = I4Parameters(H=H, q02=q02, q03=q03, q04=q04, S=S, S_prime=S_prime, L=L)
    return identified, np.concatenate([s.residuals for s in s1])


def identify_spatial(observations: list[LocationObservations], prior_B: Mechanism, prior_EB: np.ndarray,
                     planar: bool = False) -> SpatialIdentification:
    """Table I: step 1 per leg (eq. 4-6; eq. 5 for the revolute joints at A_j, every joint of a planar mechanism), step 2 (F1, eq. 8;
    eq. 10 when planar), step 3 (F2, eq. 14), step 4 (F3, eq. 16; eq. 18 when planar). prior_B, prior_EB: the
    a-priori model in the intrinsic (or planar) frames."""
    locations, residuals = [], []
    for o in observations:
        per_leg = [lc.step1_leg(list(positions), revolute=planar or bool(prior_B.revolute[j])) for j, positions in zip(o.legs, o.locked)]
        residuals += [p.residuals for p in per_leg]
        locations.append(lc.LocationStep1(o.legs, np.array([p.A0_C for p in per_leg]), np.array([p.w_C for p in per_leg]),
                                          np.array([p.v_C for p in per_leg])))
    views = [o.pose_set for o in observations]
    base = (step2_planar if planar else lc.step2_base_frame)(locations, prior_B)
    lengths = lc.step3_lengths(locations, views, prior_B.lengths)
    p_EB = (step4_planar if planar else lc.step4_platform_points)(locations, views, lengths, prior_EB)
    return SpatialIdentification(locations, replace(base, lengths=lengths), p_EB, np.concatenate(residuals))
