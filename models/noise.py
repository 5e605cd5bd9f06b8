"""Image-noise model of Section VI-A (2006 paper).

Each edge's unit vector h^e is rotated by a random rotation whose axis is uniform on the unit
sphere and whose angle is uniform in [0, amplitude]. One scalar sets the noise; about 0.05 deg
corresponds to +-1 pixel at the ends of a 300-pixel segment.
"""
from __future__ import annotations

import numpy as np

from legvision.models.errors import ConfigError
from legvision.models.so3 import rotation_from_rotvec


def random_rotvecs(rng: np.random.Generator, n: int, amplitude_rad: float) -> np.ndarray:
    """n rotation vectors: axis uniform on S^2, angle uniform on [0, amplitude_rad]."""
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angle = rng.uniform(0.0, amplitude_rad, size=n)
    return axis * angle[:, None]


def perturb_unit_vectors(vectors: np.ndarray, amplitude_rad: float, rng: np.random.Generator) -> np.ndarray:
    """Rotate each unit vector of `vectors` (..., 3) by its own random rotation (Section VI-A).

    NaN entries (invisible legs) stay NaN; a zero amplitude returns the input unchanged and draws nothing.
    """
    if not np.isfinite(amplitude_rad) or amplitude_rad < 0:
        raise ConfigError(f"noise amplitude must be a non-negative number, got {amplitude_rad}")
    vectors = np.asarray(vectors, dtype=float)
    if amplitude_rad == 0.0:
        return vectors.copy()
    flat = vectors.reshape(-1, 3)
    R = rotation_from_rotvec(random_rotvecs(rng, flat.shape[0], amplitude_rad))
    return np.einsum("nij,nj->ni", R, flat).reshape(vectors.shape)
