"""Parallel mechanisms with linear actuators at the base (2005 paper, Section III).

Leg j: an actuated prismatic joint on the base (unit axis w_j, joint centre A_j^0 at encoder
zero, so A_j = A_j^0 + q_j w_j), a spherical or revolute joint at A_j, a rigid leg (or an
articulated parallelogram modelled by its equivalent link, Section III-B) of length L_j, and a
joint at B_j on the end-effector. What the camera sees of leg j are its bars: cylinders of
radius `bar_radius` parallel to A_jB_j, from A_j + o to B_j + o for each offset o of the leg
(one zero offset for a rigid leg, two opposite offsets for a parallelogram whose small sides
keep their orientation in the base frame, as in the I4).

All vectors are in the base frame B unless their name says otherwise. The end-effector is kept
apart from the legs: a rigid one gives p_BB = X_BE * p_EB (`rigid_platform_points`); the I4's
two-part travelling plate has its own function in models/mechanism_i4.py.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from legvision.models.errors import ConfigError, KinematicsError
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec, unit


@dataclass(frozen=True)
class Mechanism:
    """Base side and legs of an n-leg mechanism with linear actuators at the base (Section III-C).

    p_BA0 (n,3): joint centres A_j^0 at encoder zero; w_B (n,3): unit actuator axes;
    lengths (n,): L_j; branch (n,): +1 when A_j is ahead of B_j along w_j, -1 when behind
    (the inverse-kinematic root); bar_offsets_B (n,m,3): offsets of the observed bars;
    revolute_axis_B (n,3): v_j of a revolute joint at A_j, NaN rows for spherical joints.
    """

    name: str
    p_BA0: np.ndarray
    w_B: np.ndarray
    lengths: np.ndarray
    branch: np.ndarray
    bar_offsets_B: np.ndarray
    bar_radius: float
    revolute_axis_B: np.ndarray | None = None

    def __post_init__(self):
        n = np.asarray(self.p_BA0).shape[0]
        object.__setattr__(self, "p_BA0", np.asarray(self.p_BA0, dtype=float).reshape(n, 3))
        object.__setattr__(self, "w_B", unit(np.asarray(self.w_B, dtype=float).reshape(n, 3)))
        object.__setattr__(self, "lengths", np.asarray(self.lengths, dtype=float).reshape(n))
        object.__setattr__(self, "branch", np.sign(np.asarray(self.branch, dtype=float).reshape(n)))
        object.__setattr__(self, "bar_offsets_B", np.asarray(self.bar_offsets_B, dtype=float).reshape(n, -1, 3))
        v = np.full((n, 3), np.nan) if self.revolute_axis_B is None else np.asarray(self.revolute_axis_B, dtype=float).reshape(n, 3)
        object.__setattr__(self, "revolute_axis_B", v)
        if np.any(self.branch == 0):
            raise ConfigError("mechanism branch signs must be +1 or -1")

    @property
    def n_legs(self) -> int:
        return self.p_BA0.shape[0]

    @property
    def revolute(self) -> np.ndarray:
        """(n,) True where the joint at A_j is revolute (r of eq. 9 counts them)."""
        return np.all(np.isfinite(self.revolute_axis_B), axis=1)

    def joint_centres(self, q: np.ndarray) -> np.ndarray:
        """A_j = A_j^0 + q_j w_j (Section III-C), (..., n, 3) for q (..., n)."""
        q = np.asarray(q, dtype=float)
        return self.p_BA0 + q[..., None] * self.w_B

    def actuator_positions(self, p_BB: np.ndarray) -> np.ndarray:
        """Inverse kinematics: encoders q_j with ||A_j(q_j) B_j|| = L_j on the chosen branch.

        ||d - q w||^2 = L^2 with d = B - A^0 gives q = w.d + branch sqrt((w.d)^2 - |d|^2 + L^2).
        Raises KinematicsError when a B_j is out of reach of its leg.
        """
        d = np.asarray(p_BB, dtype=float) - self.p_BA0
        wd = np.sum(d * self.w_B, axis=-1)
        disc = wd**2 - np.sum(d * d, axis=-1) + self.lengths**2
        if np.any(disc < 0):
            legs = sorted(set(np.nonzero(disc < 0)[-1].tolist()))
            raise KinematicsError(f"{self.name}: end-effector out of reach of leg(s) {legs}")
        return wd + self.branch * np.sqrt(disc)

    def leg_directions(self, q: np.ndarray, p_BB: np.ndarray) -> np.ndarray:
        """Unit vectors u_j from A_j to B_j (eq. 12: B_j = A_j + L_j u_j)."""
        return unit(np.asarray(p_BB) - self.joint_centres(q))

    def bars(self, q: np.ndarray, p_BB: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Start and end points (n, m, 3) of the observed bars: A_j + o and B_j + o."""
        A = self.joint_centres(q)
        return A[:, None, :] + self.bar_offsets_B, np.asarray(p_BB)[:, None, :] + self.bar_offsets_B


def rigid_platform_points(p_EB: np.ndarray, X_BE: Pose) -> np.ndarray:
    """B_j in the base frame for a rigid end-effector at X_BE."""
    return X_BE.apply(p_EB)


def frame_from_three_points(p1: np.ndarray, p2: np.ndarray, p3: np.ndarray) -> Pose:
    """Intrinsic frame of Section III-D: origin p1, x towards p2, p3 in the (x, y) half-plane y > 0.

    Returns X_FR, the pose of that frame F in the frame R the points are expressed in.
    """
    x = unit(np.asarray(p2, dtype=float) - p1)
    y = np.asarray(p3, dtype=float) - p1
    y = y - (y @ x) * x
    if np.linalg.norm(y) < 1e-9:
        raise ConfigError("three joint centres defining a frame are collinear")
    y = unit(y)
    return Pose(np.stack([x, y, np.cross(x, y)], axis=1), p1)


def in_intrinsic_frames(mech: Mechanism, p_EB: np.ndarray, frame_legs=(0, 1, 2)) -> tuple[Mechanism, np.ndarray, Pose, Pose]:
    """The same mechanism with its base frame {B} and end-effector frame {E} defined from joint centres (Section III-D).

    {B} from A^0 of `frame_legs`, {E} from B of `frame_legs`. Returns (mechanism in {B}, p_EB in {E},
    X_B'B, X_E'E) where B', E' are the input frames, so that p_B' = X_B'B * p_B.
    """
    i, j, k = frame_legs
    X_oldB = frame_from_three_points(mech.p_BA0[i], mech.p_BA0[j], mech.p_BA0[k])
    X_oldE = frame_from_three_points(p_EB[i], p_EB[j], p_EB[k])
    X_B_old, X_E_old = X_oldB.inverse(), X_oldE.inverse()
    v = mech.revolute_axis_B
    new = replace(
        mech,
        p_BA0=X_B_old.apply(mech.p_BA0),
        w_B=X_B_old.rotate(mech.w_B),
        bar_offsets_B=X_B_old.rotate(mech.bar_offsets_B),
        revolute_axis_B=np.where(np.isfinite(v), X_B_old.rotate(np.nan_to_num(v)), np.nan),
    )
    return new, X_E_old.apply(p_EB), X_oldB, X_oldE


def hexaglide_like(bar_radius: float = 0.012, planar: bool = False) -> tuple[Mechanism, np.ndarray]:
    """A six-leg Hexaglide-like mechanism, nominal design (spherical joints at A_j and B_j).

    Six parallel rails along x (y = -0.55, -0.45, -0.05, 0.05, 0.45, 0.55 m), legs of 0.9 m, the
    two of a pair leaning opposite ways along x (branch -1, +1), platform joints on a 0.15 m
    circle, platform at about z = 0.5 m. Unless `planar`, the two middle rails sit 0.2 m further
    from the platform and the middle platform joints 0.06 m out of the platform plane: with all
    joint centres coplanar, F1 and F3 (eq. 8, 16) depend on the out-of-plane coordinates only at
    second order and those come out badly (docs/calibrate_mechanism.md). Returns (mechanism, p_EB).
    """
    rail_y = np.array([-0.55, -0.45, -0.05, 0.05, 0.45, 0.55])
    rail_z = np.zeros(6) if planar else np.array([0.0, 0.0, -0.2, -0.2, 0.0, 0.0])
    p_BA0 = np.stack([np.array([-0.6, 0.5, -0.55, 0.55, -0.5, 0.6]), rail_y, rail_z], axis=1)
    w_B = np.tile([1.0, 0.0, 0.0], (6, 1))
    # Pairs (0,1), (2,3), (4,5) sit on neighbouring rails and end near each other on the platform.
    ang = np.deg2rad([-100.0, -80.0, 170.0, 10.0, 80.0, 100.0])
    p_EB = 0.15 * np.stack([np.cos(ang), np.sin(ang), np.zeros(6)], axis=1)
    if not planar:
        p_EB[2:4, 2] = 0.06
    mech = Mechanism(
        name="hexaglide",
        p_BA0=p_BA0,
        w_B=w_B,
        lengths=np.full(6, 0.9),
        branch=np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0]),
        bar_offsets_B=np.zeros((6, 1, 3)),
        bar_radius=bar_radius,
    )
    return mech, p_EB


def perturbed(mech: Mechanism, p_EB: np.ndarray, rng: np.random.Generator, position_sigma: float = 0.003, angle_sigma: float = 0.003) -> tuple[Mechanism, np.ndarray]:
    """A 'true' mechanism: each A_j^0, B_j moved by N(0, position_sigma) per axis, each w_j and v_j
    turned by N(0, angle_sigma) per axis, each L_j changed by N(0, position_sigma). All draws from rng."""
    n = mech.n_legs
    R = rotation_from_rotvec(rng.normal(0.0, angle_sigma, size=(n, 3)))
    Rv = rotation_from_rotvec(rng.normal(0.0, angle_sigma, size=(n, 3)))
    v = mech.revolute_axis_B
    truth = replace(
        mech,
        p_BA0=mech.p_BA0 + rng.normal(0.0, position_sigma, size=(n, 3)),
        w_B=np.einsum("nij,nj->ni", R, mech.w_B),
        lengths=mech.lengths + rng.normal(0.0, position_sigma, size=n),
        revolute_axis_B=np.where(np.isfinite(v), np.einsum("nij,nj->ni", Rv, np.nan_to_num(v)), np.nan),
    )
    return truth, p_EB + rng.normal(0.0, position_sigma, size=p_EB.shape)
