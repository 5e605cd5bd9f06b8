"""The calibration problem of Section VI-C (2006 paper): the 64 extremal configurations, assembled by forward
kinematics, and the kinematic measurement path of their leg edges (eq. 15-16 with the noise of Section VI-A)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from legvision.models.camera import CameraModel, observe_legs
from legvision.models.errors import CalibrationError, KinematicsError
from legvision.models.hexapod import HexapodGeometry, forward_kinematics, inverse_kinematics, pose_with_equal_legs
from legvision.models.noise import random_rotvecs
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec


@dataclass(frozen=True)
class CalibrationProblem:
    """The assembled extremal configurations of one robot and camera in which at least one leg is seen.

    X_WE: platform poses (forward kinematics); q: (n, 6) encoder lengths; labels: which legs are at
    the upper limit ("010011" = legs 1, 4, 5 long); skipped: [(label, reason)] not used;
    exact_edges: eq. (15)-(16), zeros for the hidden legs; visible: (n, 6) which (configuration, leg)
    pairs the camera sees (None: all; eq. 39 is per leg, a hidden leg still leaves the others).
    """

    geometry: HexapodGeometry
    camera: CameraModel
    X_WE: tuple
    q: np.ndarray
    labels: tuple
    skipped: tuple = ()
    exact_edges: np.ndarray = field(default=None, repr=False)  # (n, 6, 2, 3)
    visible: np.ndarray = field(default=None, repr=False)  # (n, 6) bool

    @property
    def n(self) -> int:
        return len(self.X_WE)

    @property
    def seen(self) -> np.ndarray:
        """(n, 6) visibility mask (all True when `visible` is None)."""
        return np.ones((self.n, 6), bool) if self.visible is None else np.asarray(self.visible, bool)

    def subset(self, rows) -> "CalibrationProblem":
        """The problem restricted to configurations `rows` (a slice, indices or a boolean mask), in order."""
        idx = np.arange(self.n)[rows]
        pick = lambda seq: tuple(seq[k] for k in idx)  # noqa: E731
        return CalibrationProblem(self.geometry, self.camera, pick(self.X_WE), self.q[idx], pick(self.labels),
                                  self.skipped, self.exact_edges[idx], None if self.visible is None else self.visible[idx])

    @property
    def leg_observations(self) -> np.ndarray:
        """(6,) number of configurations in which each leg is seen."""
        return self.seen.sum(axis=0)

    @property
    def p_CA_true(self) -> np.ndarray:
        return self.camera.X_CW.apply(self.geometry.p_WA)


def extremal_leg_lengths(geometry: HexapodGeometry) -> list[tuple[str, np.ndarray]]:
    """The 2^6 = 64 leg-length vectors with each leg at stroke_min or stroke_max (Section VI-C).

    In Gray-code order: consecutive configurations differ by one leg, so the robot driven through
    them moves one leg at a time. The label's character i is 1 when leg i is at stroke_max.
    """
    out = []
    for k in range(64):
        gray = k ^ (k >> 1)
        bits = [(gray >> i) & 1 for i in range(6)]
        label = "".join(str(b) for b in bits)
        out.append((label, np.where(np.array(bits) == 1, geometry.stroke_max, geometry.stroke_min)))
    return out


def assemble(geometry: HexapodGeometry, q: np.ndarray) -> Pose:
    """Forward kinematics of leg lengths q from a few seeds (home, mid-stroke, full stroke)."""
    seeds = [geometry.home_pose(), pose_with_equal_legs(geometry, geometry.q_median),
             pose_with_equal_legs(geometry, geometry.stroke_max)]
    last = None
    for seed in seeds:
        try:
            X = forward_kinematics(geometry, q, seed=seed).X_WE
        except KinematicsError as exc:
            last = exc
            continue
        if X.p[2] > 0:  # the platform above the base (not the mirror assembly)
            return X
    raise KinematicsError(f"cannot be assembled: {last}")


def extremal_configurations(geometry: HexapodGeometry, camera: CameraModel) -> CalibrationProblem:
    """Solve FK for the 64 extremal configurations; keep those assembled with at least one leg visible.

    Eq. (39) is per leg: a configuration in which leg j is hidden still serves the other legs, so the
    (configuration, leg) pairs seen are kept in the mask `visible`. Each leg must be seen in
    configurations with at least two distinct directions (eq. 39's uniqueness condition:
    rank 3 of its stacked edges), else CalibrationError naming the leg.
    """
    return configurations_from_leg_lengths(geometry, camera, extremal_leg_lengths(geometry))


def configurations_from_leg_lengths(geometry: HexapodGeometry, camera: CameraModel, labelled_q) -> CalibrationProblem:
    """The problem of extremal_configurations for any [(label, leg lengths (6,))]: FK, visibility, eq. (39) check."""
    poses, qs, labels, skipped, edges, visible = [], [], [], [], [], []
    for label, q in labelled_q:
        try:
            X = assemble(geometry, q)
        except KinematicsError as exc:
            skipped.append((label, str(exc)))
            continue
        obs = observe_legs(geometry, camera, X)
        if not obs.visible.any():
            skipped.append((label, "no leg visible"))
            continue
        poses.append(X)
        qs.append(inverse_kinematics(geometry, X)[0])
        labels.append(label)
        edges.append(obs.edges)
        visible.append(obs.visible)
    if len(poses) < 2:
        raise CalibrationError(f"only {len(poses)} extremal configuration(s) usable; eq. (39) needs two")
    edges, visible = np.array(edges), np.array(visible, dtype=bool)
    check_leg_observability(edges, visible)
    return CalibrationProblem(geometry, camera, tuple(poses), np.array(qs), tuple(labels), tuple(skipped),
                              edges, visible)


def check_leg_observability(edges: np.ndarray, visible: np.ndarray) -> None:
    """Eq. (39)'s uniqueness condition per leg: its seen edges (n, 6, 2, 3) must span R^3 (>= 2 distinct directions)."""
    for i in range(6):
        H = edges[visible[:, i], i].reshape(-1, 3)
        if len(H) < 4 or np.linalg.matrix_rank(H) < 3:
            raise CalibrationError(f"eq. (39) is singular for leg {i}: seen in {int(visible[:, i].sum())} "
                                   "configuration(s), not in two with distinct directions")


def kinematic_edges(problem: CalibrationProblem, amplitude_rad: float, rng: np.random.Generator | None) -> np.ndarray:
    """Measured edges (n, 6, 2, 3) of all configurations, in order, with one generator.

    Identical (same draws, same rotations) to calling models.measurement.measure_leg_edges on each
    configuration in turn with `rng`, but vectorized: noise is drawn for all 12 edges of every
    configuration whatever the visibility; hidden edges are marked by zeros (problem.visible False),
    as the LegCamera outputs them (measure_leg_edges marks them NaN).
    """
    if amplitude_rad == 0.0:
        return problem.exact_edges.copy()
    rotvecs = np.stack([random_rotvecs(rng, 12, amplitude_rad) for _ in range(problem.n)])
    R = rotation_from_rotvec(rotvecs.reshape(-1, 3))
    flat = problem.exact_edges.reshape(-1, 3)
    return np.einsum("nij,nj->ni", R, flat).reshape(problem.exact_edges.shape)


def noise_sigma(amplitude_rad: float) -> float:
    """Standard deviation per tangent component of the noise of Section VI-A: amplitude / 3."""
    return amplitude_rad / 3.0
