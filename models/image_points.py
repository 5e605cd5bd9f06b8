"""Image-based visual servoing of target points: the point interaction matrix (Chaumette & Hutchinson 2006, eq. 11).

For a point at depth Z with normalized image coordinates (x, y) and a camera moving with the twist
(v_c, omega_c) (in C, at its optical centre), s_dot = L (v_c, omega_c) with

    L = [[-1/Z,  0,   x/Z,  x y,    -(1 + x^2),  y],
         [ 0,   -1/Z, y/Z,  1 + y^2, -x y,      -x]].

Here the camera is fixed and the platform moves: a platform spatial twist (v_o at C's origin, omega)
moves the points as the camera twist (-v_o, -omega) would.
"""
from __future__ import annotations

import numpy as np


def normalized_points(pixels: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(n, 2) normalized image coordinates x = (col - cx)/fx, y = (row - cy)/fy."""
    return (np.asarray(pixels, dtype=float) - K[:2, 2]) / np.array([K[0, 0], K[1, 1]])


def point_interaction(xy: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """The stacked interaction matrix (2n, 6) of n points (x, y) at depths Z, for the camera twist (v_c, omega_c)."""
    x, y, Z = xy[:, 0], xy[:, 1], np.asarray(Z, dtype=float)
    zero = np.zeros_like(x)
    row_x = np.stack([-1 / Z, zero, x / Z, x * y, -(1 + x * x), y], axis=1)
    row_y = np.stack([zero, -1 / Z, y / Z, 1 + y * y, -x * y, -x], axis=1)
    return np.stack([row_x, row_y], axis=1).reshape(-1, 6)
