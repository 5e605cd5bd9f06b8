"""Several cameras looking at the legs: the fused leg direction and the freshness rule.

Every edge h^e of leg i seen by camera k is the normal of the interpretation plane through C_k that
contains the leg's axis, so the leg direction u_i is orthogonal to it, whatever camera saw it (eq. 15-16
of the 2006 paper). Expressed in the reference camera frame C0 (a direction: only the rotation
R_C0Ck enters), the edges of all cameras constrain the one u_i:

    u_i = argmin_{|u| = 1} sum_(k, e) w_ke (h^e_C0 . u)^2,  w_ke = 1 / sigma_ke^2,

the eigenvector of the smallest eigenvalue of M_i = sum w h h^T (a total-least-squares vanishing
point). With the two edges of one camera the minimum is zero and reached at h^e1 x h^e2: eq. (17).
Its covariance (first order) is the pseudo-inverse of M_i projected on the plane orthogonal to u_i.
"""
from __future__ import annotations

import numpy as np

from legvision.models.lines import direction_from_edges


def edges_in_reference(edges_Ck: np.ndarray, R_C0Ck: np.ndarray) -> np.ndarray:
    """Edge normals (K, 6, 2, 3) of each camera k (in C_k) expressed in C0: R_C0Ck h^e."""
    return np.einsum("kab,kleb->klea", np.asarray(R_C0Ck, float), np.asarray(edges_Ck, float))


def fuse_leg_directions(edges_C0: np.ndarray, seen: np.ndarray, up_C0: np.ndarray,
                        weights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The leg directions (6, 3) in C0 from the edges of every camera, their validity (6,) and covariance (6, 3, 3).

    edges_C0: (K, 6, 2, 3) unit edge normals in C0; seen: (K, 6) True where camera k holds both edges
    of leg i; weights: (K, 6, 2) 1/sigma^2 of each edge (None: all 1). A leg is valid when at least
    one camera sees it; its sign is chosen with u . up_C0 > 0 (A_i -> B_i goes upwards). Invalid legs:
    u = 0, covariance 0. The covariance is in the weights' units (rad^2 when they are 1/sigma^2).
    """
    edges_C0 = np.asarray(edges_C0, float)
    seen = np.asarray(seen, bool)
    w = np.ones(edges_C0.shape[:-1]) if weights is None else np.asarray(weights, float)
    w = np.where(seen[..., None], w, 0.0)
    h = np.where(seen[..., None, None], edges_C0, 0.0)
    M = np.einsum("kle,klea,kleb->lab", w, h, h)  # (6, 3, 3)
    valid = seen.any(axis=0)
    u = np.zeros((6, 3))
    cov = np.zeros((6, 3, 3))
    if valid.any():
        _, vectors = np.linalg.eigh(M[valid])
        u_valid = direction_from_edges(*_two_orthogonal(vectors[..., :, 0]), up_C0)
        u[valid] = u_valid
        P = np.eye(3) - np.einsum("la,lb->lab", u_valid, u_valid)
        cov[valid] = np.linalg.pinv(P @ M[valid] @ P, hermitian=True, rcond=1e-12)
    return u, valid, cov


def _two_orthogonal(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors whose cross product is u (n, 3): hands the sign choice to direction_from_edges."""
    a = np.where(np.abs(u[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    t1 = np.cross(u, a)
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    return t1, np.cross(u, t1)


def fresh_cameras(sample_times: np.ndarray, now: float, max_age_s: np.ndarray) -> np.ndarray:
    """(K,) True where camera k's latest sample is at most max_age_s[k] old at time `now` (a frozen camera is not)."""
    age = now - np.asarray(sample_times, float)
    return np.isfinite(age) & (age <= np.asarray(max_age_s, float) + 1e-9)
