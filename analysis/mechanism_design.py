"""Designed step-1 experiments of the 2005 method: which poses to image per locked actuator, by the Cramér–Rao bound.

Section VI of the 2005 paper leaves "the optimal choice of poses" open. In step 1, eq. (4) intersects the bar
axes of N_I images of a leg whose actuator is locked: each image k carries information on the bar's joint
centre P (shared by the images) through its two image lines, with the bar direction u_k free (a nuisance of
that image only). So the Fisher information on P is a sum over images,
    I(S) = sum_{k in S} I_k,   I_k = J_P^T J_P - J_P^T J_u (J_u^T J_u)^-1 J_u^T J_P   (Schur complement),
J the Jacobian of the two edge normals h^e (eq. 15-16 of the 2006 paper, each in its 2-d tangent plane, unit
noise per component) with respect to P (3) and u_k (2). The poses are chosen among candidate poses with the
actuator locked by analysis/calibration_design.py's machinery: a-optimal (sum over the bars of trace I^-1,
the CRLB's mean squared joint-centre error) or d-optimal (-sum log det I), greedy then exchange
(`optimal_design`); `random` draws the same number from the same candidates. The design is computed from the
simulated mechanism and camera (the experimenter's nominal model; the a-priori one differs by millimetres).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from legvision.analysis.calibration_design import check_design_request, optimal_design
from legvision.models.lines import cylinder_edges, plucker_from_point_direction
from legvision.models.so3 import unit

POSE_CRITERIA = ("a-optimal", "d-optimal", "random")
MIN_POSES = 2  # eq. (4): the joint centre needs two leg orientations per locked actuator (N_I >= 2)
_STEP = 1e-6  # m and rad, central differences of the edge normals


@dataclass(frozen=True)
class PoseDesign:
    """How step 1 chooses its N_I poses per locked actuator: `criterion` among `candidates` poses."""

    criterion: str
    candidates: int = 40


def check_pose_design(criterion: str, poses: int, candidates: int) -> PoseDesign:
    """One-line errors for an unknown criterion, fewer poses than eq. (4) needs, more poses than candidates."""
    check_design_request(criterion, poses, candidates, POSE_CRITERIA, MIN_POSES, "--poses",
                         f"eq. (4): each locked actuator needs N_I >= {MIN_POSES} leg orientations",
                         "candidate poses per locked actuator (--candidates)")
    return PoseDesign(criterion, candidates)


def _tangent(v: np.ndarray) -> np.ndarray:
    """(..., 2, 3): two unit vectors orthogonal to the unit v and to each other."""
    a = np.where(np.abs(v[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    e1 = unit(np.cross(v, a))
    return np.stack([e1, np.cross(v, e1)], axis=-2)


def _edges(P: np.ndarray, u: np.ndarray, radius: float) -> np.ndarray:
    """The two edge normals (..., 2, 3) of bars of `radius` whose axes pass through P with directions u (eq. 15-16)."""
    uu, h_dir, h = plucker_from_point_direction(P, u)
    return np.stack(cylinder_edges(uu, h_dir, h, radius), axis=-2)


def bar_centre_information(P_C: np.ndarray, u_C: np.ndarray, radius: float) -> np.ndarray:
    """Fisher information (..., 3, 3) on bars' joint centres P from one image of each (module docstring), unit noise;
    P_C, u_C (..., 3), every bar in one numpy pass."""
    P_C, u_C = np.asarray(P_C, float), np.asarray(u_C, float)
    e0 = _edges(P_C, u_C, radius)
    basis = _tangent(e0)  # (..., 2 edges, 2, 3)
    T = _tangent(u_C)  # (..., 2, 3)
    zero = np.zeros_like(P_C)
    steps = [(np.broadcast_to(np.eye(3)[i], P_C.shape), zero) for i in range(3)] + [(zero, T[..., i, :]) for i in range(2)]
    J = np.empty(P_C.shape[:-1] + (4, 5))
    for col, (dP, du) in enumerate(steps):
        d = (_edges(P_C + _STEP * dP, u_C + _STEP * du, radius) - _edges(P_C - _STEP * dP, u_C - _STEP * du, radius)) / (2 * _STEP)
        J[..., col] = np.einsum("...eij,...ej->...ei", basis, d).reshape(P_C.shape[:-1] + (4,))
    JP, Ju = J[..., :3], J[..., 3:]
    JPt = np.swapaxes(JP, -1, -2)
    info = JPt @ JP - JPt @ Ju @ np.linalg.solve(np.swapaxes(Ju, -1, -2) @ Ju, np.swapaxes(Ju, -1, -2) @ JP)
    return 0.5 * (info + np.swapaxes(info, -1, -2))


def pose_information(start_C: np.ndarray, end_C: np.ndarray, radius: float) -> np.ndarray:
    """(n_candidates, m_bars, 3, 3): the information on each bar's joint centre (its start) in each candidate pose."""
    start_C, end_C = np.asarray(start_C, float), np.asarray(end_C, float)
    return bar_centre_information(start_C, end_C - start_C, radius)


def choose_poses(design: PoseDesign, count: int, start_C: np.ndarray, end_C: np.ndarray, radius: float, rng) -> list[int]:
    """Indices of `count` of the candidate poses (bars start_C -> end_C, (n_candidates, m, 3) in C) by the design."""
    if design.criterion == "random":
        return [int(k) for k in rng.choice(len(start_C), count, replace=False)]
    return optimal_design(pose_information(start_C, end_C, radius), count, design.criterion)


def predicted_centre_rms(start_C: np.ndarray, end_C: np.ndarray, radius: float, amplitude_rad: float) -> float:
    """The CRLB's RMS joint-centre error (m) per bar from these images (bars (n, m, 3) in C) under the Section VI-A
    noise of amplitude_rad (models.noise: uniform axis, angle uniform on [0, a], so a / 3 per tangent component)."""
    info = pose_information(start_C, end_C, radius).sum(axis=0) / (amplitude_rad / 3.0) ** 2
    return float(np.sqrt(np.mean(np.trace(np.linalg.inv(info), axis1=-2, axis2=-1))))
