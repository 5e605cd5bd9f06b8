"""Binormalized Plücker lines and the image edges of a cylinder (2006 paper, Sections II-A and III-B).

Convention (stated once, tested): a line through point P with unit direction u has
binormalized Plücker coordinates (u, h_dir, h) with h * h_dir = P x u (eq. 4 of the 2006
paper; the 2005 paper writes u x CP, the opposite sign). All points are expressed in the
frame whose origin is the reference point O, here the camera's optical centre, so that
h_dir is the image line of eq. (1): h_x x + h_y y + h_z = 0 in normalized coordinates.
Arrays broadcast over leading axes (..., 3).
"""
from __future__ import annotations

import numpy as np

from legvision.models.errors import VisibilityError
from legvision.models.so3 import cross, norm


def plucker_from_point_direction(p: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(u, h_dir, h) of the line through p with direction u: h h_dir = p x u (eq. 4)."""
    u = np.asarray(u, dtype=float)
    u = u / norm(u, keepdims=True)
    m = cross(p, u)
    h = norm(m)
    if np.any(h < 1e-12):
        raise VisibilityError("a line passes through the reference point: its h_dir is undefined")
    return u, m / h[..., None], h


def cylinder_edges(u: np.ndarray, h_dir: np.ndarray, h: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (15)-(16): the two visual edges h^e1, h^e2 of a cylinder of axis (u, h_dir, h).

    cos(theta) = sqrt(h^2 - R^2)/h, sin(theta) = R/h. Each edge is oriented outwards from the
    axis, so that h^e . P = -R for every point P of the axis (eq. 37-38).
    """
    h = np.asarray(h, dtype=float)[..., None]
    if np.any(h <= radius):
        raise VisibilityError("the optical centre lies inside a leg cylinder")
    cos = np.sqrt(h**2 - radius**2) / h
    sin = radius / h
    side = cross(u, h_dir)
    e1 = -cos * h_dir - sin * side
    e2 = cos * h_dir - sin * side
    return e1, e2


def direction_from_edges(e1: np.ndarray, e2: np.ndarray, sign_reference: np.ndarray | None = None) -> np.ndarray:
    """Eq. (17): u = (h^e1 x h^e2)/||h^e1 x h^e2||, the vanishing point of the two edges.

    With `sign_reference` (..., 3), the sign is chosen so that u . sign_reference > 0 (for the
    legs: a vector pointing roughly from A_i towards B_i), which makes the result independent
    of the order and orientation in which the edges were detected.
    """
    c = cross(e1, e2)
    n = norm(c, keepdims=True)
    u = c / np.where(n > 0, n, 1.0)
    if sign_reference is not None:
        s = np.sign(np.sum(u * sign_reference, axis=-1, keepdims=True))
        u = u * np.where(s == 0, 1.0, s)
    return u


def axis_from_edges(e1: np.ndarray, e2: np.ndarray, radius: float, sign_reference: np.ndarray | None = None):
    """Invert eq. (15)-(16): the cylinder axis (u, h_dir, h) from its two oriented edges.

    h^e2 - h^e1 = 2 cos(theta) h_dir and h^e1 + h^e2 = -2 sin(theta) u x h_dir, h = R / sin(theta).
    The edges must be oriented outwards (eq. 37-38); u comes from eq. (17). When u is flipped by
    `sign_reference`, h_dir is flipped too (the line is the same, its orientation reversed).
    """
    u_raw = direction_from_edges(e1, e2)
    u = direction_from_edges(e1, e2, sign_reference)
    flip = np.sum(u * u_raw, axis=-1, keepdims=True)
    diff = e2 - e1
    summ = e1 + e2
    cos = 0.5 * norm(diff)
    sin = 0.5 * norm(summ)
    h_dir = diff / norm(diff, keepdims=True)
    # Re-orthogonalize h_dir against u (noise makes them slightly non-orthogonal).
    h_dir = h_dir - np.sum(h_dir * u_raw, axis=-1, keepdims=True) * u_raw
    h_dir = h_dir / norm(h_dir, keepdims=True)
    h = radius / np.maximum(sin, 1e-15) * np.sqrt(np.maximum(cos**2 + sin**2, 1e-30))
    return u, flip * h_dir, h


def closest_point_to_origin(u: np.ndarray, h_dir: np.ndarray, h: np.ndarray) -> np.ndarray:
    """The point of the line (u, h_dir, h) nearest the reference point: u x (h h_dir)."""
    return cross(u, np.asarray(h)[..., None] * h_dir)
