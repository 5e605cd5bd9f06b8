"""Steps 2 and 4 of Table I (2005 paper) for a planar mechanism, in the planar frames of Section III-D.

Step 1 (eq. 4-6) and step 3 (eq. 12-14) are those of the spatial case (analysis/leg_calibration.py):
eq. (5) gives each revolute axis v_j, which for a planar mechanism is the plane normal. Step 2 fits
A_j^0 and w_j in {B} (z_B the normal, origin A_1^0, x_B towards A_2^0: 3n - 3 numbers; eq. 10 counts
3n - 2) to the scalar products of eq. (7)-(8); step 4 fits B_j in {E} (2n - 3 numbers, eq. 18) to the
distances of eq. (16). The revolute axes are the normal in both frames (IV-D 2: "for a planar
mechanism, this computation is not needed").
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares

from legvision.analysis.leg_calibration import LocationStep1, PoseSetViews, _B_in_camera, _pair_sq_distances, _pairs, f1_residuals
from legvision.models.mechanism import Mechanism
from legvision.models.mechanism_planar import PLANE_NORMAL

_TIGHT = dict(xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)


def planar_points(theta: np.ndarray, n: int, frame_legs=(0, 1)) -> np.ndarray:
    """n points of the plane z = 0 with frame_legs[0] at the origin and frame_legs[1] on x: 2n - 3 numbers (eq. 18)."""
    i, j = frame_legs
    P = np.zeros((n, 3))
    P[j, 0] = theta[0]
    rest = [g for g in range(n) if g not in frame_legs]
    P[rest, :2] = np.asarray(theta[1:1 + 2 * len(rest)]).reshape(-1, 2)
    return P


def planar_points_theta(P: np.ndarray, frame_legs=(0, 1)) -> np.ndarray:
    i, j = frame_legs
    rest = [g for g in range(len(P)) if g not in frame_legs]
    return np.concatenate([[P[j, 0]], P[rest, :2].reshape(-1)])


def step2_planar(locations: list[LocationStep1], a_priori: Mechanism, frame_legs=(0, 1)) -> Mechanism:
    """Step 2, planar: A_j^0 (2n - 3 numbers) and the angles of w_j (n) in {B} minimizing F1 (eq. 8).

    `a_priori` must be in the planar frame {B}; its revolute axes are set to the normal z_B.
    """
    n = a_priori.n_legs
    n_pts = 2 * n - 3
    v = np.tile(PLANE_NORMAL, (n, 1))

    def unpack(theta):
        phi = theta[n_pts:]
        return planar_points(theta[:n_pts], n, frame_legs), np.stack([np.cos(phi), np.sin(phi), np.zeros(n)], axis=1), v

    theta0 = np.concatenate([planar_points_theta(a_priori.p_BA0, frame_legs), np.arctan2(a_priori.w_B[:, 1], a_priori.w_B[:, 0])])
    A0, w, _ = unpack(least_squares(f1_residuals(locations, unpack), theta0, **_TIGHT).x)
    return replace(a_priori, p_BA0=A0, w_B=w, revolute_axis_B=v)


def step4_planar(step1: list[LocationStep1], views: list[PoseSetViews], lengths: np.ndarray, p_EB0: np.ndarray, frame_legs=(0, 1)) -> np.ndarray:
    """Step 4, planar: B_j in {E} (2n - 3 numbers, eq. 18) minimizing F3 (eq. 16) from the mean ||B_j B_g||^2 in C_alpha."""
    n = len(p_EB0)
    data = []
    for s1, pv in zip(step1, views):
        pairs = _pairs(len(pv.legs))
        d2 = _pair_sq_distances(_B_in_camera(s1, pv, lengths), pairs).mean(axis=0)
        data.append(([(pv.legs[a], pv.legs[b]) for a, b in pairs], d2))

    def residuals(theta):
        P = planar_points(theta, n, frame_legs)
        return np.concatenate([d2 - _pair_sq_distances(P[None], glob)[0] for glob, d2 in data])

    sol = least_squares(residuals, planar_points_theta(p_EB0, frame_legs), x_scale=0.1, **_TIGHT)
    return planar_points(sol.x, n, frame_legs)
