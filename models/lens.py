"""Lens distortion of a real camera: OpenCV's plumb-bob model (ROS sensor_msgs/CameraInfo "plumb_bob").

A point at normalized pinhole coordinates (x, y) is seen at
    x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)
    y_d = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y,     r^2 = x^2 + y^2,
then in pixels through K. `Lens.distort` maps ideal (pinhole) pixels to the pixels of the distorted
image, `Lens.undistort` back (OpenCV's iterative inverse); `distort_image` makes the image a camera with
this lens would deliver from a pinhole rendering (one remap). The leg-edge tracker undistorts only the
edge points it uses, never whole images.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Lens:
    """Camera matrix K (3, 3) and plumb-bob coefficients (k1, k2, p1, p2, k3)."""

    K: np.ndarray
    D: tuple[float, float, float, float, float]

    @property
    def is_identity(self) -> bool:
        return not any(self.D)

    def distort(self, pixels: np.ndarray) -> np.ndarray:
        """Ideal pixel coordinates (..., 2) (col, row) -> distorted pixel coordinates (..., 2)."""
        pixels = np.asarray(pixels, dtype=float)
        if self.is_identity:
            return pixels.copy()
        fx, fy, cx, cy = self.K[0, 0], self.K[1, 1], self.K[0, 2], self.K[1, 2]
        k1, k2, p1, p2, k3 = self.D
        x = (pixels[..., 0] - cx) / fx
        y = (pixels[..., 1] - cy) / fy
        r2 = x * x + y * y
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return np.stack([fx * xd + cx, fy * yd + cy], axis=-1)

    def undistort(self, pixels: np.ndarray) -> np.ndarray:
        """Distorted pixel coordinates (..., 2) -> ideal pixel coordinates (cv2.undistortPoints, iterated to 1e-12)."""
        pixels = np.asarray(pixels, dtype=float)
        if self.is_identity or pixels.size == 0:
            return pixels.copy()
        flat = pixels.reshape(-1, 1, 2)
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)
        out = cv2.undistortPoints(flat, self.K, np.asarray(self.D, float), None, None, self.K, criteria)
        return out.reshape(pixels.shape)

    def distort_image(self, image: np.ndarray) -> np.ndarray:
        """The image this lens delivers of a scene whose pinhole image is `image` (bilinear remap)."""
        if self.is_identity:
            return np.array(image, copy=True)
        ideal = self._remap_grid(*image.shape[:2])
        return cv2.remap(np.ascontiguousarray(image), ideal[..., 0], ideal[..., 1], cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)

    def _remap_grid(self, h: int, w: int) -> np.ndarray:
        """Ideal pixel (float32, (h, w, 2)) seen at each distorted pixel, computed once per image size."""
        cache = self.__dict__.setdefault("_grids", {})
        if (h, w) not in cache:
            cols, rows = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
            cache[(h, w)] = self.undistort(np.stack([cols, rows], axis=-1)).astype(np.float32)
        return cache[(h, w)]
