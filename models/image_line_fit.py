"""Pixel-line geometry and robust line fitting on gray images (numpy only), for the leg-edge tracker.

Pixel lines are l = (l0, l1, l2) with l0 col + l1 row + l2 = 0 and (l0, l1) a unit normal; points
are (col, row).
"""
from __future__ import annotations

import numpy as np

from legvision.models.so3 import unit


def segment_on_line(l: np.ndarray, p0: np.ndarray, p1: np.ndarray):
    """Feet of the pixel points p0, p1 on line l, and the unit tangent from p0 towards p1 (and the length)."""
    n = l[:2]
    f0 = p0 - (n @ p0 + l[2]) * n
    f1 = p1 - (n @ p1 + l[2]) * n
    d = f1 - f0
    length = np.linalg.norm(d)
    return f0, d / max(length, 1e-9), length


def bilinear(gray: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Gray values at sub-pixel (x=col, y=row), clamped to the image."""
    h, w = gray.shape
    x = np.clip(x, 0, w - 1.001)
    y = np.clip(y, 0, h - 1.001)
    x0 = np.floor(x).astype(int)
    y0 = np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    g00 = gray[y0, x0]
    g01 = gray[y0, x0 + 1]
    g10 = gray[y0 + 1, x0]
    g11 = gray[y0 + 1, x0 + 1]
    return (g00 * (1 - fx) + g01 * fx) * (1 - fy) + (g10 * (1 - fx) + g11 * fx) * fy


def subpixel_along_normal(gray: np.ndarray, pts: np.ndarray, n: np.ndarray, half: int = 3) -> np.ndarray:
    """Move each point to the gradient peak of the intensity profile along n (2,) or its own n (m, 2) (parabola fit)."""
    s = np.arange(-half, half + 1, dtype=float)
    n = np.broadcast_to(n, pts.shape)
    xs = pts[:, 0:1] + s[None] * n[:, 0:1]
    ys = pts[:, 1:2] + s[None] * n[:, 1:2]
    prof = bilinear(gray, xs, ys)
    grad = np.abs(np.diff(prof, axis=1))  # between samples k and k+1, at s_k + 0.5
    k = np.argmax(grad, axis=1)
    k = np.clip(k, 1, grad.shape[1] - 2)
    idx = np.arange(len(pts))
    gm, g0, gp = grad[idx, k - 1], grad[idx, k], grad[idx, k + 1]
    den = gm - 2 * g0 + gp
    off = np.where(np.abs(den) > 1e-9, 0.5 * (gm - gp) / np.where(np.abs(den) > 1e-9, den, 1.0), 0.0)
    shift = s[k] + 0.5 + np.clip(off, -0.5, 0.5)
    return pts + shift[:, None] * n


def robust_line_fit(pts: np.ndarray, l0: np.ndarray, inlier_px: float, iterations: int = 4):
    """Tukey-weighted total least squares line through pts, started from l0; returns (l, inlier mask)."""
    l = l0.copy()
    x, y = pts[:, 0], pts[:, 1]
    for _ in range(iterations):
        r = x * l[0] + y * l[1] + l[2]
        mad = upper_median(np.abs(r - upper_median(r)))
        c = max(4.685 * 1.4826 * mad, 2.0 * inlier_px)
        w = np.where(np.abs(r) < c, (1 - (r / c) ** 2) ** 2, 0.0)
        sw = w.sum()
        if sw < 2:
            break
        mx, my = (w * x).sum() / sw, (w * y).sum() / sw
        dx, dy = x - mx, y - my
        sxx, syy, sxy = (w * dx * dx).sum(), (w * dy * dy).sum(), (w * dx * dy).sum()
        # Normal = eigenvector of the smallest eigenvalue of [[sxx, sxy], [sxy, syy]].
        phi = 0.5 * np.arctan2(2 * sxy, sxx - syy)  # direction of the line
        n = np.array([-np.sin(phi), np.cos(phi)])
        if n @ l[:2] < 0:
            n = -n
        l = np.array([n[0], n[1], -(n[0] * mx + n[1] * my)])
    r = x * l[0] + y * l[1] + l[2]
    return l, np.abs(r) < inlier_px


def upper_median(x: np.ndarray) -> float:
    """The upper median (one partition: ~10x faster than np.median on these small arrays)."""
    k = len(x) // 2
    return float(np.partition(x, k)[k])


def inside_convex(poly: np.ndarray, pts: np.ndarray, margin: float) -> np.ndarray:
    """True for points within `margin` px of the convex polygon `poly` (vertices in order), or inside it."""
    centre = poly.mean(0)
    inside = np.ones(len(pts), bool)
    for k in range(len(poly)):
        a, b = poly[k], poly[(k + 1) % len(poly)]
        nrm = np.array([b[1] - a[1], a[0] - b[0]])
        nrm /= max(np.linalg.norm(nrm), 1e-12)
        if (centre - a) @ nrm > 0:
            nrm = -nrm  # outward
        inside &= (pts - a) @ nrm <= margin
    return inside


def line_from_two_points(a: np.ndarray, b: np.ndarray, like: np.ndarray) -> np.ndarray:
    """The pixel line through a and b, its normal on the side of `like`'s."""
    n = np.array([a[1] - b[1], b[0] - a[0]])
    n /= np.linalg.norm(n)
    if n @ like[:2] < 0:
        n = -n
    return np.array([n[0], n[1], -n @ a])


def cone_grid(centre: np.ndarray, cone: float, step: float) -> np.ndarray:
    """Unit vectors within `cone` rad of `centre` on a gnomonic grid of spacing `step` rad (centre included)."""
    c = unit(centre)
    t1 = unit(np.cross(c, [1.0, 0.0, 0.0] if abs(c[0]) < 0.9 else [0.0, 1.0, 0.0]))
    t2 = np.cross(c, t1)
    k = np.arange(-np.floor(cone / step), np.floor(cone / step) + 1) * step
    a, b = [x.ravel() for x in np.meshgrid(k, k)]
    keep = a**2 + b**2 <= cone**2 + 1e-12
    return unit(c + np.tan(a[keep])[:, None] * t1 + np.tan(b[keep])[:, None] * t2)
