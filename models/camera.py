"""Pinhole camera looking at the legs: pose, intrinsics, image lines in pixels, visibility.

Camera frame C follows Drake's convention: x right, y down, z forward (optical axis), origin at
the optical centre. An image line is stored in normalized form h_dir (eq. 1 of the 2006 paper:
h_x x + h_y y + h_z = 0 with x = (col - cx)/fx, y = (row - cy)/fy); in pixels it is
l = K^-T h_dir, i.e. l_0 col + l_1 row + l_2 = 0, scaled so that (l_0, l_1) is a unit normal.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from legvision.models.errors import ConfigError
from legvision.models.hexapod import HexapodGeometry, inverse_kinematics
from legvision.models.lines import cylinder_edges, plucker_from_point_direction
from legvision.models.occlusion import DEFAULT_MIN_VISIBLE_FRACTION, edge_visible_fractions
from legvision.models.pose import Pose
from legvision.models.so3 import cross, norm

# A cylinder's axis must pass this many radii from the optical centre to be measured (eq. 15-16).
MIN_AXIS_DISTANCE_FACTOR = 1.5


def look_at(position_W: np.ndarray, target_W: np.ndarray, up_W=(0.0, 0.0, 1.0)) -> Pose:
    """X_WC of a camera at `position_W` whose optical axis points at `target_W`, image rows horizontal."""
    position_W = np.asarray(position_W, dtype=float)
    z = np.asarray(target_W, dtype=float) - position_W
    if np.linalg.norm(z) < 1e-9:
        raise ConfigError("camera.position and camera.target coincide")
    z = z / np.linalg.norm(z)
    x = np.cross(z, np.asarray(up_W, dtype=float))  # right: horizontal
    if np.linalg.norm(x) < 1e-9:
        raise ConfigError("camera looks straight up or down: image rows cannot be horizontal")
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)  # down
    return Pose(np.stack([x, y, z], axis=1), position_W)


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics (pixels) and pose X_WC of the camera in the base frame W.

    model_occlusions: observe_legs also flags legs hidden by the robot itself (models/occlusion.py);
    min_visible_fraction: the share of each edge that must stay visible then.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    X_WC: Pose
    model_occlusions: bool = False
    min_visible_fraction: float = DEFAULT_MIN_VISIBLE_FRACTION

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def X_CW(self) -> Pose:
        return self.X_WC.inverse()

    def region(self, region) -> "CameraModel":
        """The camera whose image is the rectangle (col, row, width, height) of this camera's image."""
        c0, r0, w, h = (int(v) for v in region)
        return replace(self, width=w, height=h, cx=self.cx - c0, cy=self.cy - r0)

    def project(self, p_C: np.ndarray) -> np.ndarray:
        """Pixel coordinates (col, row) of points (..., 3) in C; NaN behind the camera."""
        p_C = np.asarray(p_C, dtype=float)
        z = p_C[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            col = self.fx * p_C[..., 0] / z + self.cx
            row = self.fy * p_C[..., 1] / z + self.cy
        out = np.stack([col, row], axis=-1)
        out[z <= 1e-9] = np.nan
        return out

    def in_image(self, pixels: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """True where (col, row) lies inside the image (NaN counts as outside)."""
        c, r = pixels[..., 0], pixels[..., 1]
        with np.errstate(invalid="ignore"):
            return (c >= margin) & (c <= self.width - 1 - margin) & (r >= margin) & (r <= self.height - 1 - margin)

    def line_to_pixels(self, h_dir: np.ndarray) -> np.ndarray:
        """Normalized image line(s) h_dir (..., 3) -> pixel line(s) l = K^-T h_dir, (l0, l1) unit."""
        Kinv = np.linalg.inv(self.K)
        l = np.asarray(h_dir) @ Kinv  # (K^-T h)^T = h^T K^-1
        return l / np.linalg.norm(l[..., :2], axis=-1, keepdims=True)

    def line_from_pixels(self, l: np.ndarray) -> np.ndarray:
        """Pixel line(s) l (..., 3) -> normalized unit h_dir = K^T l / ||K^T l|| (orientation kept)."""
        h = np.asarray(l) @ self.K
        return h / np.linalg.norm(h, axis=-1, keepdims=True)


def segments_visible(camera: CameraModel, start_C: np.ndarray, end_C: np.ndarray, radius: float,
                     min_axis_distance_factor: float = MIN_AXIS_DISTANCE_FACTOR) -> np.ndarray:
    """(n,) True where a cylinder of `radius` along start_C -> end_C (n, 3, in C) can be measured.

    Both ends must project inside the image in front of the camera and the axis must stay more
    than `min_axis_distance_factor` radii from the optical centre (eq. 15-16 degenerate as the
    axis distance h approaches R).
    """
    d = end_C - start_C
    h = norm(cross(start_C, d)) / norm(d)
    ok = h > min_axis_distance_factor * radius
    return ok & camera.in_image(camera.project(start_C)) & camera.in_image(camera.project(end_C))


@dataclass(frozen=True)
class LegObservation:
    """What the camera sees of the six legs at one pose (all vectors in C).

    edges: (6, 2, 3) unit normals h^e1, h^e2 of the two edges (eq. 15-16); zeros where not visible.
    visible: (6,) bool, the validity mask of `edges`.
    u_C, p_CA: true leg directions and attachment points, for reference and tests.
    visible_fraction: (6, 2) share of each edge not hidden by the robot (models/occlusion.py),
        NaN for legs already invisible; None when occlusions are not modelled.
    """

    edges: np.ndarray
    visible: np.ndarray
    u_C: np.ndarray
    p_CA: np.ndarray
    visible_fraction: np.ndarray | None = None


def observe_legs(
    geometry: HexapodGeometry,
    camera: CameraModel,
    X_WE: Pose,
    min_axis_distance_factor: float = MIN_AXIS_DISTANCE_FACTOR,
    model_occlusions: bool | None = None,
    min_visible_fraction: float | None = None,
) -> LegObservation:
    """Exact (noise-free) edges of each leg cylinder seen by `camera` at platform pose X_WE.

    A leg is visible when its segment A_iB_i passes `segments_visible`. With `model_occlusions`
    (default: camera.model_occlusions), each of its two edges must also keep at least
    `min_visible_fraction` (default: camera.min_visible_fraction) unhidden by the rest of the
    robot (models.occlusion.edge_visible_fractions).
    """
    _, u_W = inverse_kinematics(geometry, X_WE)
    X_CW = camera.X_CW
    p_CA = X_CW.apply(geometry.p_WA)
    p_CB = X_CW.apply(X_WE.apply(geometry.p_EB))
    u_C = X_CW.rotate(u_W)
    visible = segments_visible(camera, p_CA, p_CB, geometry.leg_radius, min_axis_distance_factor)
    edges = np.zeros((6, 2, 3))
    if np.any(visible):
        uu, hd, hh = plucker_from_point_direction(p_CA[visible], u_C[visible])
        e1, e2 = cylinder_edges(uu, hd, hh, geometry.leg_radius)
        edges[visible, 0] = e1
        edges[visible, 1] = e2
    if not (camera.model_occlusions if model_occlusions is None else model_occlusions):
        return LegObservation(edges, visible, u_C, p_CA)
    threshold = camera.min_visible_fraction if min_visible_fraction is None else min_visible_fraction
    fraction = edge_visible_fractions(geometry, X_CW, X_WE, p_CA, u_C, edges, visible)
    with np.errstate(invalid="ignore"):
        visible = visible & np.all(fraction >= threshold, axis=1)
    edges[~visible] = 0.0
    return LegObservation(edges, visible, u_C, p_CA, fraction)
