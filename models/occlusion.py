"""Self-occlusion of the legs in the geometric camera (the future work of the 2006 paper, Fig. 11).

"Using a single camera may yield visual self-occlusions of the hexapod": a leg's tube can hide
behind a nearer leg (its tube or its piston), the platform disc or the base disc. The plant's
visuals (diagrams/plant.py imports the layout constants below) are all solid finite cylinders,
so one exact test serves every occluder: the viewing ray of a point of an edge enters an
occluder before reaching the point.

Each edge of eq. (15)-(16) touches the tube along the generator G(t) = A_i + t u_i + R h^e
(since h^e . A_i = -R and h^e is orthogonal to u_i), t in [0, TUBE_LENGTH]. Its visible fraction
is the share of sample points, evenly spaced in the IMAGE along the projected segment (as the
rendered tracker counts edge pixels), whose ray is not blocked.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from legvision.models.hexapod import HexapodGeometry
from legvision.models.pose import Pose

# The plant's visual layout (m), shared with diagrams/plant.py (the rendered camera sees these).
TUBE_LENGTH = 0.30  # the observed cylinder: radius leg_radius, from A_i along the leg
PISTON_LENGTH = 0.26  # from B_i back along the leg
PISTON_RADIUS_RATIO = 0.55  # piston radius / leg_radius
PLATFORM_DISC_MARGIN = 0.03  # disc radius = radius of the B_i circle + margin
PLATFORM_DISC_THICKNESS = 0.016
PLATFORM_DISC_OFFSET = 0.012  # disc centre on z_E
BASE_DISC_MARGIN = 0.04  # disc radius = radius of the A_i circle + margin
BASE_DISC_THICKNESS = 0.02
BASE_DISC_OFFSET = -0.012  # disc centre on z_W

# A leg is kept when each edge shows at least this share (between the rendered tracker's keep at
# 20 % hidden and its drop at 80 % hidden; half an edge still supports a robust line fit).
DEFAULT_MIN_VISIBLE_FRACTION = 0.5
SAMPLES_PER_EDGE = 48
NO_OWNER = -1


@dataclass(frozen=True)
class SolidCylinders:
    """K solid finite cylinders in C: bottom centre (K, 3), unit axis (K, 3), radius, length, owner leg (K,) (-1: none)."""

    bottom: np.ndarray
    axis: np.ndarray
    radius: np.ndarray
    length: np.ndarray
    owner: np.ndarray


def scene_cylinders(geometry: HexapodGeometry, X_CW: Pose, X_WE: Pose, p_CA: np.ndarray, u_C: np.ndarray) -> SolidCylinders:
    """The plant's occluding visuals in C: six tubes, six pistons, the platform and base discs."""
    R = geometry.leg_radius
    p_CB = X_CW.apply(X_WE.apply(geometry.p_EB))
    z_CE = X_CW.rotate(X_WE.rotate(np.array([0.0, 0.0, 1.0])))
    z_CW = X_CW.rotate(np.array([0.0, 0.0, 1.0]))
    platform_centre = X_CW.apply(X_WE.apply(np.array([0.0, 0.0, PLATFORM_DISC_OFFSET])))
    base_centre = X_CW.apply(np.array([0.0, 0.0, BASE_DISC_OFFSET]))
    platform_radius = float(np.max(np.linalg.norm(geometry.p_EB[:, :2], axis=1))) + PLATFORM_DISC_MARGIN
    base_radius = float(np.max(np.linalg.norm(geometry.p_WA[:, :2], axis=1))) + BASE_DISC_MARGIN
    bottom = np.vstack([p_CA, p_CB - PISTON_LENGTH * u_C,
                        platform_centre - 0.5 * PLATFORM_DISC_THICKNESS * z_CE,
                        base_centre - 0.5 * BASE_DISC_THICKNESS * z_CW])
    axis = np.vstack([u_C, u_C, z_CE, z_CW])
    radius = np.concatenate([np.full(6, R), np.full(6, PISTON_RADIUS_RATIO * R), [platform_radius, base_radius]])
    length = np.concatenate([np.full(6, TUBE_LENGTH), np.full(6, PISTON_LENGTH), [PLATFORM_DISC_THICKNESS, BASE_DISC_THICKNESS]])
    owner = np.concatenate([np.arange(6), np.arange(6), [NO_OWNER, NO_OWNER]])
    return SolidCylinders(bottom, axis, radius, length, owner)


def ray_entry_distance(d: np.ndarray, cyl: SolidCylinders) -> np.ndarray:
    """(N, K) distance s > 0 along unit rays s*d (N, 3) from the optical centre at which each ray
    enters each solid cylinder (inf if it misses): {inside the infinite cylinder} intersected with
    {between the two caps}, so the caps are included exactly."""
    da = d @ cyl.axis.T  # (N, K)
    ca = np.sum(cyl.bottom * cyl.axis, axis=1)  # (K,)
    c_perp = cyl.bottom - ca[:, None] * cyl.axis  # (K, 3)
    # |s d_perp - c_perp|^2 <= r^2 with d_perp = d - (d.a) a: a s^2 - 2 b s + c <= 0.
    a = 1.0 - da**2
    b = d @ c_perp.T  # d_perp . c_perp = d . c_perp since c_perp is orthogonal to the axis
    c = np.sum(c_perp**2, axis=1) - cyl.radius**2
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = b**2 - a * c
        root = np.sqrt(np.maximum(disc, 0.0))
        parallel = a < 1e-12
        lo_side = np.where(parallel, np.where(c <= 0, -np.inf, np.inf), (b - root) / a)
        hi_side = np.where(parallel, np.where(c <= 0, np.inf, -np.inf), (b + root) / a)
        miss = ~parallel & (disc < 0)
        # 0 <= s (d.a) - ca <= L
        s0, s1 = ca / da, (ca + cyl.length) / da
        flat = np.abs(da) < 1e-12
        inside_slab = (ca <= 0) & (0 <= ca + cyl.length)  # ray parallel to the caps: inside for all s or none
        lo_slab = np.where(flat, np.where(inside_slab, -np.inf, np.inf), np.minimum(s0, s1))
        hi_slab = np.where(flat, np.where(inside_slab, np.inf, -np.inf), np.maximum(s0, s1))
    lo = np.maximum(np.maximum(lo_side, lo_slab), 0.0)
    hi = np.minimum(hi_side, hi_slab)
    return np.where(~miss & (lo <= hi) & (hi > 0.0), lo, np.inf)


def edge_sample_points(p_CA: np.ndarray, u_C: np.ndarray, edges: np.ndarray, radius: float,
                       samples: int = SAMPLES_PER_EDGE) -> np.ndarray:
    """(n, 2, S, 3) points of the two edge generators A + t u + R h^e, evenly spaced in the image.

    The image point at fraction sigma of the projected segment is G(t) with
    t/L = sigma z0 / (z1 - sigma (z1 - z0)), z0, z1 the depths of the segment's ends.
    """
    start = p_CA[:, None, :] + radius * edges  # (n, 2, 3)
    end = start + TUBE_LENGTH * u_C[:, None, :]
    z0, z1 = start[..., 2:3], end[..., 2:3]
    sigma = (np.arange(samples) + 0.5) / samples
    tau = sigma * z0 / (z1 - sigma * (z1 - z0))  # (n, 2, S)
    return start[:, :, None, :] + tau[..., None] * (end - start)[:, :, None, :]


def edge_visible_fractions(geometry: HexapodGeometry, X_CW: Pose, X_WE: Pose, p_CA: np.ndarray, u_C: np.ndarray,
                           edges: np.ndarray, legs: np.ndarray, samples: int = SAMPLES_PER_EDGE) -> np.ndarray:
    """(6, 2) share of each edge (eq. 15-16) of the tubes `legs` (6,) bool not hidden by another
    leg's tube or piston or by a disc; NaN for the legs not asked. All vectors in C."""
    out = np.full((6, 2), np.nan)
    idx = np.flatnonzero(legs)
    if idx.size == 0:
        return out
    cyl = scene_cylinders(geometry, X_CW, X_WE, p_CA, u_C)
    pts = edge_sample_points(p_CA[idx], u_C[idx], edges[idx], geometry.leg_radius, samples)
    dist = np.linalg.norm(pts, axis=-1)  # (n, 2, S)
    entry = ray_entry_distance((pts / dist[..., None]).reshape(-1, 3), cyl).reshape(dist.shape + (-1,))
    own = cyl.owner[None, :] == idx[:, None]  # (n, K): a leg does not hide itself
    entry = np.where(own[:, None, None, :], np.inf, entry)
    hidden = np.any(entry < dist[..., None] * (1.0 - 1e-9), axis=-1)
    out[idx] = 1.0 - hidden.mean(axis=-1)
    return out
