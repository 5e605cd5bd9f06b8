"""What the camera measures of a mechanism's bars, and the bar axis from its two image lines (2005 paper, eq. 1-3).

Sign convention (models/lines.py): an edge normal h^e is oriented so that h^e . P = -a for
every point P of the cylinder axis (the 2005 paper's h_i = u x CP_i is minus our h h_dir, and
its eq. (3) h_i . M = +-a becomes h^e . M = -a once the sign is chosen). The edges are produced
by eq. (15)-(16) of the 2006 paper and perturbed by the same noise model as the hexapod
(models.noise.perturb_unit_vectors).
"""
from __future__ import annotations

import numpy as np

from legvision.models.camera import CameraModel, segments_visible
from legvision.models.errors import VisibilityError
from legvision.models.lines import (
    axis_from_edges,
    closest_point_to_origin,
    cylinder_edges,
    plucker_from_point_direction,
)
from legvision.models.noise import perturb_unit_vectors


def measure_bar_edges(camera: CameraModel, start_C: np.ndarray, end_C: np.ndarray, radius: float, amplitude_rad: float, rng: np.random.Generator | None) -> np.ndarray:
    """Image lines (m, 2, 3) of m bars (cylinders from start_C to end_C, in C) as a line detector returns them.

    Exact edges (eq. 15-16 of the 2006 paper), rotated by the Section VI-A noise, then (when rng is given) each line
    given an arbitrary orientation (a detector knows a line, not which side the cylinder is on).
    Raises VisibilityError if a bar is not fully in the image.
    """
    start_C, end_C = np.asarray(start_C, dtype=float), np.asarray(end_C, dtype=float)
    seen = segments_visible(camera, start_C, end_C, radius)
    if not np.all(seen):
        raise VisibilityError(f"{int(np.sum(~seen))} of {len(seen)} observed bars leave the image or pass through the optical centre")
    u, h_dir, h = plucker_from_point_direction(start_C, end_C - start_C)
    edges = np.stack(cylinder_edges(u, h_dir, h, radius), axis=-2)
    if amplitude_rad > 0.0:
        edges = perturb_unit_vectors(edges, amplitude_rad, rng)
    if rng is not None:
        edges = edges * rng.choice([-1.0, 1.0], size=edges.shape[:-1] + (1,))
    return edges


def orient_edges(edges: np.ndarray, interior_C: np.ndarray) -> np.ndarray:
    """Sign choice of eq. (3): orient each image line so that the cylinder lies on its negative side.

    `interior_C` (m, 3) is any point seen inside the cylinder's image (the grayscale analysis of
    the paper); h^e . interior < 0 then holds for both lines, as h^e . M = -a does on the axis.
    """
    s = np.sign(np.einsum("mij,mj->mi", edges, interior_C))
    return edges * np.where(s > 0, -1.0, 1.0)[..., None]


def bar_axis_from_edges(edges: np.ndarray, radius: float, sign_reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (2)-(3): unit axis u (m, 3), oriented along `sign_reference`, and the axis point M (m, 3) nearest C.

    The edges must already be oriented (orient_edges); M then satisfies h^e_i . M = -a, u . M = 0.
    """
    u, h_dir, h = axis_from_edges(edges[..., 0, :], edges[..., 1, :], radius, sign_reference)
    return u, closest_point_to_origin(u, h_dir, h)
