"""The camera's line measurement: exact leg edges plus the noise model, one function for every path.

The Drake `LegCamera` system and the fast kinematic path of the calibration campaigns both call
`measure_leg_edges`, so the same pose, amplitude and random stream give the same edges.
"""
from __future__ import annotations

import numpy as np

from legvision.models.camera import MIN_AXIS_DISTANCE_FACTOR, CameraModel, LegObservation, observe_legs
from legvision.models.errors import VisibilityError
from legvision.models.hexapod import HexapodGeometry
from legvision.models.noise import perturb_unit_vectors, rotate_by_draws
from legvision.models.pose import Pose


def measure_leg_edges(
    geometry: HexapodGeometry,
    camera: CameraModel,
    X_WE: Pose,
    amplitude_rad: float,
    rng: np.random.Generator | None,
    model_occlusions: bool | None = None,
    min_visible_fraction: float | None = None,
) -> LegObservation:
    """Edges of the six legs at X_WE as measured: eq. (15)-(16) then the noise of Section VI-A.

    Noise is drawn for all 12 edges in leg order (edge 1 then edge 2) whether a leg is visible or
    not, so the random stream does not depend on visibility; the edges of the legs not visible are
    zeros (obs.visible is the mask). rng may be None when amplitude is 0.
    Self-occlusion (models/occlusion.py) as in observe_legs: None takes the camera's setting.
    """
    obs = observe_legs(geometry, camera, X_WE, model_occlusions=model_occlusions,
                       min_visible_fraction=min_visible_fraction)
    if amplitude_rad == 0.0:
        return obs
    noisy = perturb_unit_vectors(obs.edges, amplitude_rad, rng)
    noisy[~obs.visible] = 0.0
    return LegObservation(noisy, obs.visible, obs.u_C, obs.p_CA, obs.visible_fraction)


class LegEdgeMeasurement:
    """`measure_leg_edges` for one robot and one camera, with what does not change from pose to pose computed once
    (^cA_i, X_CW, the image bounds) and the six legs in a few array operations: the camera system's per-sample path.

    `measure(R_WE, p_WE, amplitude_rad, draws)` gives the edges (6, 2, 3) and visibility (6,) of
    measure_leg_edges(geometry, camera, Pose(R_WE, p_WE), amplitude_rad, rng) when `draws` are what that call draws from
    rng (models.noise.noise_draws(rng, 12)): the exact edges bit for bit, the noisy ones to rounding (~1e-16,
    models.noise.rotate_by_draws). With camera.model_occlusions it calls observe_legs (the occlusion test needs it).
    """

    def __init__(self, geometry: HexapodGeometry, camera: CameraModel, min_axis_distance_factor: float = MIN_AXIS_DISTANCE_FACTOR):
        self.geometry, self.camera = geometry, camera
        X_CW = camera.X_CW
        self._R_CW, self._p_CW = X_CW.R, X_CW.p
        self._p_EB, self._p_WA = geometry.p_EB, geometry.p_WA
        self._p_CA = X_CW.apply(geometry.p_WA)
        self._A = self._p_CA.T.copy()
        self._A1, self._A2 = self._A[_P1], self._A[_P2]
        self._radius = float(geometry.leg_radius)
        self._min_h = min_axis_distance_factor * self._radius
        # Projection of A_i (fixed): inside the image and in front, as segments_visible tests it.
        self._A_seen = camera.in_image(camera.project(self._p_CA))

    def measure(self, R_WE: np.ndarray, p_WE: np.ndarray, amplitude_rad: float, draws=None) -> tuple[np.ndarray, np.ndarray]:
        if self.camera.model_occlusions:
            obs = observe_legs(self.geometry, self.camera, Pose(R_WE, p_WE))
            edges, visible = obs.edges, obs.visible
        else:
            edges, visible = self._exact(R_WE, p_WE)
        if amplitude_rad == 0.0:
            return edges, visible
        noisy = rotate_by_draws(edges.reshape(12, 3), amplitude_rad, *draws).reshape(6, 2, 3)
        noisy[~visible] = 0.0
        return noisy, visible

    def _exact(self, R_WE, p_WE):
        """observe_legs without occlusions: eq. (2)-(4), segments_visible and eq. (15)-(16), the same floating-point
        operations (so the same bits) on the six legs at once, vectors as the columns of (3, 6) arrays."""
        cam, A, A1, A2 = self.camera, self._A, self._A1, self._A2
        p_WB = self._p_EB @ R_WE.T + p_WE  # X_WE.apply(p_EB)
        d = p_WB - self._p_WA
        u_W = d / np.sqrt(np.add.reduce(d * d, axis=-1))[:, None]  # inverse_kinematics (np.linalg.norm's arithmetic)
        u = (u_W @ self._R_CW.T).T
        B = (p_WB @ self._R_CW.T + self._p_CW).T
        # segments_visible: the axis distance of A_i -> B_i, both ends projected inside the image.
        seg = B - A
        h_seg = _norm3(A1 * seg[_P2] - A2 * seg[_P1]) / _norm3(seg)
        x, y, z = B
        with np.errstate(divide="ignore", invalid="ignore"):
            col = cam.fx * x / z + cam.cx
            row = cam.fy * y / z + cam.cy
            visible = ((h_seg > self._min_h) & self._A_seen & (z > 1e-9) & (col >= 0.0) & (col <= cam.width - 1)
                       & (row >= 0.0) & (row <= cam.height - 1))
            # plucker_from_point_direction and cylinder_edges, computed for every leg, kept for the visible ones.
            u = u / _norm3(u)
            m = A1 * u[_P2] - A2 * u[_P1]
            h = _norm3(m)
            if (h[visible] < 1e-12).any():
                raise VisibilityError("a line passes through the reference point: its h_dir is undefined")
            h_dir = m / h
            if (h[visible] <= self._radius).any():
                raise VisibilityError("the optical centre lies inside a leg cylinder")
            cos = np.sqrt(h**2 - self._radius**2) / h
            sin = self._radius / h
            side = u[_P1] * h_dir[_P2] - u[_P2] * h_dir[_P1]
            edges = np.empty((6, 2, 3))
            edges[:, 0] = (-cos * h_dir - sin * side).T
            edges[:, 1] = (cos * h_dir - sin * side).T
        edges[~visible] = 0.0
        return edges, visible


# Row permutations of (3, n) arrays: a x b = a[_P1] * b[_P2] - a[_P2] * b[_P1] (models.so3.cross's products).
_P1, _P2 = np.array([1, 2, 0]), np.array([2, 0, 1])


def _norm3(v: np.ndarray) -> np.ndarray:
    """Norms of the columns of v (3, n), summed as models.so3.norm sums a (6, 3) array's rows ((x^2 + y^2) + z^2)."""
    s = v * v
    return np.sqrt((s[0] + s[1]) + s[2])
