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


def noise_draws(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """What `random_rotvecs(rng, n, amplitude)` draws, before the amplitude: n normal axes (n, 3) and n standard uniforms
    (n,) (uniform(0, amplitude) is amplitude * random(), the same numbers)."""
    return rng.normal(size=(n, 3)), rng.random(n)


def rotate_by_draws(vectors: np.ndarray, amplitude_rad: float, axes: np.ndarray, uniforms: np.ndarray) -> np.ndarray:
    """`perturb_unit_vectors` with the draws given (`noise_draws`): each vector of `vectors` (n, 3) rotated by the angle
    amplitude * uniform about its normalized axis, Rodrigues' formula applied to the vector (exp([w]x) v =
    v + a w x v + b w x (w x v)) rather than built as a matrix: equal to perturb_unit_vectors to rounding (~1e-16)."""
    a, v = axes.T, vectors.T  # (3, n): the components as rows
    theta = amplitude_rad * uniforms
    s = a * a
    scale = theta / np.sqrt((s[0] + s[1]) + s[2])  # w = scale * axis, |w| = theta
    small = theta < 1e-12
    safe = np.where(small, 1.0, theta)
    sin_term = np.where(small, 1.0, np.sin(safe) / safe) * scale
    cos_term = np.where(small, 0.5, (1.0 - np.cos(safe)) / (safe * safe)) * (scale * scale)
    a1, a2 = a[_P1], a[_P2]
    c = a1 * v[_P2] - a2 * v[_P1]  # axis x v
    d = a1 * c[_P2] - a2 * c[_P1]  # axis x (axis x v)
    return (v + sin_term * c + cos_term * d).T


# Row permutations of (3, n) arrays: a x b = a[_P1] * b[_P2] - a[_P2] * b[_P1].
_P1, _P2 = np.array([1, 2, 0]), np.array([2, 0, 1])


class NoiseStream:
    """The noise draws of `default_rng(seed)` sample after sample (`noise_draws(rng, n)` per sample, in order), drawn in
    blocks as they are asked for: sample k's draws are what the k-th call of noise_draws on one Generator returns, so
    the stream is a function of the seed alone and can be held as a cache of the context (its state is the sample
    index, not a Generator to copy)."""

    BLOCK = 64

    def __init__(self, seed: int, n: int = 12):
        self.seed, self.n = int(seed), int(n)
        self._rng = np.random.default_rng(self.seed)
        self._axes = np.empty((0, self.n, 3))
        self._uniforms = np.empty((0, self.n))

    def draws(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(axes (n, 3), uniforms (n,)) of sample k (k = 0 first)."""
        while k >= len(self._axes):
            block = [noise_draws(self._rng, self.n) for _ in range(self.BLOCK)]
            self._axes = np.concatenate([self._axes, np.stack([b[0] for b in block])])
            self._uniforms = np.concatenate([self._uniforms, np.stack([b[1] for b in block])])
        return self._axes[k], self._uniforms[k]
