"""A planar mechanism with linear actuators at the base (2005 paper, Sections III-C, III-D; eq. 10 and 18).

Every joint centre A_j, B_j and every actuator axis w_j lies in one plane; the joints at A_j and B_j
are revolute with axes along the plane normal n (Section III-D: "the rotation axis perpendicular to
the mechanism plane"), so the end-effector has three degrees of freedom (x, y, theta) in the plane.

Planar frames (Section III-D): {B} has z_B = n, origin A_1^0 and x_B towards A_2^0; {E} has z_E = n,
origin B_1 and x_E towards B_2. Parameters: A_2^0 (1 number), A_j^0 for j > 2 (2 each), w_j (one
angle each), B_2 (1), B_j for j > 2 (2 each), L_j: in {B} 3n - 3 numbers, in {E} 2n - 3 (eq. 18).

The instance `planar_4prr` is our own design (no published geometry is used): four rails on the
sides of a 1.4 m square (pointing +x, +y, -x, -y in turn, as a 4-PRR with one redundant actuator),
legs of 0.85 m, platform joints on a 0.12 m circle.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from legvision.models.errors import ConfigError
from legvision.models.mechanism import Mechanism
from legvision.models.pose import Pose
from legvision.models.so3 import unit

PLANE_NORMAL = np.array([0.0, 0.0, 1.0])


def planar_frame(p1: np.ndarray, p2: np.ndarray, normal: np.ndarray) -> Pose:
    """Section III-D, planar: origin p1, x towards p2 (projected on the plane), z along `normal`. Returns X_RF."""
    z = unit(np.asarray(normal, dtype=float))
    x = np.asarray(p2, dtype=float) - p1
    x = x - (x @ z) * z
    if np.linalg.norm(x) < 1e-9:
        raise ConfigError("the two joint centres defining a planar frame coincide")
    x = unit(x)
    return Pose(np.stack([x, np.cross(z, x), z], axis=1), np.asarray(p1, dtype=float))


def planar_platform_points(p_EB: np.ndarray, x: np.ndarray) -> np.ndarray:
    """B_j in {B} for the planar configuration x = (X, Y, theta): rotation theta about z_B, then translation."""
    X, Y, th = np.asarray(x, dtype=float)
    c, s = np.cos(th), np.sin(th)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return p_EB @ R.T + np.array([X, Y, 0.0])


def in_planar_frames(mech: Mechanism, p_EB: np.ndarray, frame_legs=(0, 1)) -> tuple[Mechanism, np.ndarray, Pose, Pose]:
    """The mechanism with {B} from A^0 of frame_legs and the plane normal, {E} from B of frame_legs.

    The normal is the mechanism's revolute axis (the same for all legs). Returns (mechanism in {B},
    p_EB in {E}, X_B'B, X_E'E) with B', E' the input frames.
    """
    i, j = frame_legs
    normal = mech.revolute_axis_B[0]
    X_oldB = planar_frame(mech.p_BA0[i], mech.p_BA0[j], normal)
    X_oldE = planar_frame(p_EB[i], p_EB[j], normal)
    X_B_old, X_E_old = X_oldB.inverse(), X_oldE.inverse()
    new = replace(
        mech,
        p_BA0=X_B_old.apply(mech.p_BA0),
        w_B=X_B_old.rotate(mech.w_B),
        bar_offsets_B=X_B_old.rotate(mech.bar_offsets_B),
        revolute_axis_B=X_B_old.rotate(mech.revolute_axis_B),
    )
    return new, X_E_old.apply(p_EB), X_oldB, X_oldE


def planar_4prr(bar_radius: float = 0.012) -> tuple[Mechanism, np.ndarray]:
    """Our four-leg planar instance (module docstring), in a frame with the plane z = 0. Returns (mechanism, p_EB)."""
    p_BA0 = np.array([[-0.3, -0.7, 0.0], [0.7, -0.3, 0.0], [0.3, 0.7, 0.0], [-0.7, 0.3, 0.0]])
    w_B = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    ang = np.deg2rad([-90.0, 0.0, 90.0, 180.0]) + np.deg2rad(20.0)
    p_EB = 0.12 * np.stack([np.cos(ang), np.sin(ang), np.zeros(4)], axis=1)
    mech = Mechanism(
        name="planar",
        p_BA0=p_BA0,
        w_B=w_B,
        lengths=np.full(4, 0.85),
        branch=np.ones(4),
        bar_offsets_B=np.zeros((4, 1, 3)),
        bar_radius=bar_radius,
        revolute_axis_B=np.tile(PLANE_NORMAL, (4, 1)),
    )
    return mech, p_EB


def perturbed_planar(mech: Mechanism, p_EB: np.ndarray, rng: np.random.Generator, position_sigma: float = 0.003,
                     angle_sigma: float = 0.003) -> tuple[Mechanism, np.ndarray]:
    """A 'true' planar mechanism: in-plane N(0, position_sigma) moves of A_j^0, B_j and L_j, N(0, angle_sigma)
    turns of w_j about the normal (out-of-plane errors would leave it unable to move)."""
    n = mech.n_legs
    d = rng.normal(0.0, position_sigma, size=(n, 3))
    d[:, 2] = 0.0
    phi = rng.normal(0.0, angle_sigma, size=n)
    c, s = np.cos(phi), np.sin(phi)
    w = np.stack([c * mech.w_B[:, 0] - s * mech.w_B[:, 1], s * mech.w_B[:, 0] + c * mech.w_B[:, 1], mech.w_B[:, 2]], axis=1)
    dB = rng.normal(0.0, position_sigma, size=p_EB.shape)
    dB[:, 2] = 0.0
    truth = replace(mech, p_BA0=mech.p_BA0 + d, w_B=w, lengths=mech.lengths + rng.normal(0.0, position_sigma, size=n))
    return truth, p_EB + dB
