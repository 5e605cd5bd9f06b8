"""Lens distortion of a real camera: OpenCV's plumb-bob model (ROS sensor_msgs/CameraInfo "plumb_bob").

A point at normalized pinhole coordinates (x, y) is seen at
    x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)
    y_d = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y,     r^2 = x^2 + y^2,
then in pixels through K. `Lens.distort` maps ideal (pinhole) pixels to the pixels of the distorted
image, `Lens.undistort` back (OpenCV's iterative inverse); `distort_image` makes the image a camera with
this lens would deliver from a pinhole rendering (a supersampled remap). The leg-edge tracker undistorts only the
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

    def distort_image(self, image: np.ndarray, size: tuple[int, int] | None = None, supersample: int = 2) -> np.ndarray:
        """The image (size (width, height), default image's) this lens delivers of a scene whose pinhole image
        is `image`, rendered at the camera's resolution or an integer multiple f of it (pixel centres: c_f = f c +
        (f - 1) / 2).

        Each output pixel averages supersample^2 bilinear samples of `image` at the ideal points seen across
        it (a box-filtered sensor pixel). Resampling a pinhole rendering at the camera's own resolution bends
        its hard edges by ~0.1 px with their sub-pixel phase, which a real lens does not do: rendered at f = 2,
        supersample = 2, leg edges are measured through the lens as accurately as in the pinhole images.
        """
        h_in, w_in = image.shape[:2]
        w, h = size or (w_in, h_in)
        f = w_in // w
        if f < 1 or (f * w, f * h) != (w_in, h_in):
            raise ValueError(f"a {w_in}x{h_in} image is not an integer multiple of {w}x{h}")
        if self.is_identity and f == 1:
            return np.array(image, copy=True)
        ideal = self.ideal_grid(h, w, supersample) * f + (f - 1) / 2
        fine = cv2.remap(np.ascontiguousarray(image), ideal[..., 0], ideal[..., 1], cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)
        return cv2.resize(fine, (w, h), interpolation=cv2.INTER_AREA) if supersample > 1 else fine

    def ideal_grid(self, h: int, w: int, supersample: int) -> np.ndarray:
        """Ideal pixel (float32, (s h, s w, 2)) at the sub-pixel centres of the distorted image, once per size."""
        cache = self.__dict__.setdefault("_grids", {})
        key = (h, w, supersample)
        if key not in cache:
            s = supersample
            offsets = (np.arange(s) + 0.5) / s - 0.5
            cols = (np.arange(w)[:, None] + offsets[None]).ravel()
            rows = (np.arange(h)[:, None] + offsets[None]).ravel()
            cc, rr = np.meshgrid(cols, rows)
            cache[key] = self.undistort(np.stack([cc, rr], axis=-1)).astype(np.float32)
        return cache[key]
