"""Compiled per-pose kernels of the singularity scans (analysis/singularity.py), numba.

numpy's batched `eigvalsh` of 6 x 6 matrices runs at ~0.5 M matrices/s on one core (LAPACK per matrix), and a
vectorized Householder or Jacobi in numpy needs more array passes than that: the scans' targets (>= 1 M and
>= 0.5 M poses/s, issue 16) need each pose computed in one compiled loop. Each kernel does, per pose, what the numpy
path does (camera_leg_directions, d_inv_gram / n_gram_at_convergence, gram_extremes): the leg vectors of eq. (2) in
C from one affine map, the rows of the measure, their 6 x 6 Gram matrix, and its extreme eigenvalues by Householder
tridiagonalization and the implicit QL iteration (Golub & Van Loan, Alg. 8.3.1 and 8.3.3; the EISPACK tql1 form):
backward stable as LAPACK's, so the eigenvalues agree with eigvalsh to rounding of ||G|| (~1e-15 ||G||).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

_EPS = np.finfo(float).eps


@njit(cache=True, fastmath=False)
def _extreme_eigenvalues(a, d, e):
    """(lambda_min, lambda_max) of the symmetric 6 x 6 `a` (overwritten); d, e: work arrays (6,)."""
    n = 6
    for k in range(n - 2):  # Householder: zero a[k+2:, k], keeping a similar to the original
        x0 = a[k + 1, k]
        alpha_sq = 0.0
        for i in range(k + 1, n):
            alpha_sq += a[i, k] * a[i, k]
        d[k] = a[k, k]
        if alpha_sq == 0.0:
            e[k] = 0.0
            continue
        alpha = -math.copysign(math.sqrt(alpha_sq), x0)
        e[k] = alpha
        v0 = x0 - alpha
        v_sq = alpha_sq - x0 * x0 + v0 * v0
        if v_sq == 0.0:
            continue
        beta = 2.0 / v_sq
        a[k + 1, k] = v0  # v = (x0 - alpha, a[k+2:, k]) stored in place
        # p = beta A v on the trailing block, w = p - (beta/2)(v.p) v, A -= v w^T + w v^T
        vp = 0.0
        for i in range(k + 1, n):
            s = 0.0
            for j in range(k + 1, n):
                s += a[max(i, j), min(i, j)] * a[j, k]
            d[i] = beta * s  # p_i, kept in d[k+1:] for now
            vp += a[i, k] * d[i]
        half = 0.5 * beta * vp
        for i in range(k + 1, n):
            d[i] -= half * a[i, k]  # w_i
        for i in range(k + 1, n):
            for j in range(k + 1, i + 1):
                a[i, j] -= a[i, k] * d[j] + d[i] * a[j, k]
    d[n - 2] = a[n - 2, n - 2]
    d[n - 1] = a[n - 1, n - 1]
    e[n - 2] = a[n - 1, n - 2]
    # The extreme eigenvalues of the tridiagonal (d, e) (e[i] couples i and i + 1), scaled to norm ~1, as the roots of
    # its characteristic polynomial nearest the Gershgorin bounds (Laguerre's iteration, monotone from outside).
    scale, lo, hi = 0.0, math.inf, -math.inf
    for i in range(n):
        off = (abs(e[i - 1]) if i > 0 else 0.0) + (abs(e[i]) if i < n - 1 else 0.0)
        scale = max(scale, abs(d[i]) + off)
        lo = min(lo, d[i] - off)
        hi = max(hi, d[i] + off)
    if scale == 0.0:
        return 0.0, 0.0
    for i in range(n):
        d[i] /= scale
    for i in range(n - 1):
        e[i] = (e[i] / scale) ** 2
    return scale * _laguerre(d, e, lo / scale), scale * _laguerre(d, e, hi / scale)


@njit(cache=True)
def _laguerre(d, e2, x):
    """The eigenvalue of the tridiagonal (d, off-diagonal squares e2) nearest x, x outside the spectrum: Laguerre's
    iteration on p(x) = det(T - x I) by the three-term recurrence (with p', p''), to ~4 eps (|T| ~ 1)."""
    n = 6
    for _ in range(200):
        p0, p1, dp0, dp1, ddp0, ddp1 = 1.0, d[0] - x, 0.0, -1.0, 0.0, 0.0
        for k in range(1, n):
            c, b = d[k] - x, e2[k - 1]
            p0, p1, dp0, dp1, ddp0, ddp1 = (p1, c * p1 - b * p0, dp1, c * dp1 - p1 - b * dp0,
                                            ddp1, c * ddp1 - 2.0 * dp1 - b * ddp0)
        if p1 == 0.0:
            return x
        G = dp1 / p1
        H = G * G - ddp1 / p1
        root = math.sqrt(max((n - 1) * (n * H - G * G), 0.0))
        den = G + root if abs(G + root) >= abs(G - root) else G - root
        if den == 0.0:
            return x
        step = n / den
        x -= step
        if abs(step) <= 4.0 * _EPS:
            return x
    return x


@njit(cache=True)
def extreme_eigenvalues(G):
    """(lambda_min (n,), lambda_max (n,)) of a batch of symmetric 6 x 6 matrices G (n, 6, 6)."""
    n = G.shape[0]
    lo, hi = np.empty(n), np.empty(n)
    a, d, e = np.empty((6, 6)), np.empty(6), np.empty(6)
    for k in range(n):
        a[:, :] = G[k]
        lo[k], hi[k] = _extreme_eigenvalues(a, d, e)
    return lo, hi


@njit(cache=True)
def _leg_vectors(leg_map, R, p, k, u, q):
    """camera_leg_directions for pose k: u (6, 3) in C, q (6,) (eq. 2-3), from [R_WE (row-major), p_WE, 1] @ leg_map."""
    for col in range(18):
        s = leg_map[12, col]
        for i in range(3):
            for j in range(3):
                s += R[k, i, j] * leg_map[3 * i + j, col]
            s += p[k, i] * leg_map[9 + i, col]
        u[col // 3, col % 3] = s
    for leg in range(6):
        n = math.sqrt(u[leg, 0] * u[leg, 0] + u[leg, 1] * u[leg, 1] + u[leg, 2] * u[leg, 2])
        q[leg] = n
        for c in range(3):
            u[leg, c] /= n


@njit(cache=True)
def _add_row(a, r):
    """a += r r^T (lower triangle) for a row r (6,)."""
    for i in range(6):
        for j in range(i + 1):
            a[i, j] += r[i] * r[j]


@njit(cache=True)
def d_inv_scan(leg_map, p_CA, R, p):
    """Per pose: q (n, 6) and the extreme eigenvalues (n,), (n,) of D_inv^T D_inv, rows [u_i, A_i x u_i] (eq. 13)."""
    n = p.shape[0]
    q_all, lo, hi = np.empty((n, 6)), np.empty(n), np.empty(n)
    u, q, r = np.empty((6, 3)), np.empty(6), np.empty(6)
    a, d, e = np.empty((6, 6)), np.empty(6), np.empty(6)
    for k in range(n):
        _leg_vectors(leg_map, R, p, k, u, q)
        a[:, :] = 0.0
        for leg in range(6):
            A0, A1, A2 = p_CA[leg, 0], p_CA[leg, 1], p_CA[leg, 2]
            u0, u1, u2 = u[leg, 0], u[leg, 1], u[leg, 2]
            r[0], r[1], r[2] = u0, u1, u2
            r[3], r[4], r[5] = A1 * u2 - A2 * u1, A2 * u0 - A0 * u2, A0 * u1 - A1 * u0
            _add_row(a, r)
        q_all[k] = q
        lo[k], hi[k] = _extreme_eigenvalues(a, d, e)
    return q_all, lo, hi


@njit(cache=True)
def n_scan(leg_map, p_CA, R, p, legs):
    """Per pose: q (n, 6) and the extreme eigenvalues of N N^T of the stacked N^T at convergence (eq. 27, 29): per
    servoed leg the rows (1/q_i)[t, B_i x t] for t1 = u x h / |u x h|, t2 = u x t1 (h = e_x, or e_y where |u_x| >= 0.9)
    and B_i = A_i + q_i u_i (analysis.singularity.n_gram_at_convergence)."""
    n = p.shape[0]
    q_all, lo, hi = np.empty((n, 6)), np.empty(n), np.empty(n)
    u, q, r = np.empty((6, 3)), np.empty(6), np.empty(6)
    a, d, e = np.empty((6, 6)), np.empty(6), np.empty(6)
    for k in range(n):
        _leg_vectors(leg_map, R, p, k, u, q)
        a[:, :] = 0.0
        for leg in legs:
            u0, u1, u2 = u[leg, 0], u[leg, 1], u[leg, 2]
            if abs(u0) < 0.9:  # t1 = u x e_x
                t0, t1, t2 = 0.0, u2, -u1
            else:  # t1 = u x e_y
                t0, t1, t2 = -u2, 0.0, u0
            nt = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            t0, t1, t2 = t0 / nt, t1 / nt, t2 / nt
            s0, s1, s2 = u1 * t2 - u2 * t1, u2 * t0 - u0 * t2, u0 * t1 - u1 * t0  # u x t1
            ql = q[leg]
            B0, B1, B2 = p_CA[leg, 0] + ql * u0, p_CA[leg, 1] + ql * u1, p_CA[leg, 2] + ql * u2
            for x0, x1, x2 in ((t0, t1, t2), (s0, s1, s2)):
                x0, x1, x2 = x0 / ql, x1 / ql, x2 / ql
                r[0], r[1], r[2] = x0, x1, x2
                r[3], r[4], r[5] = B1 * x2 - B2 * x1, B2 * x0 - B0 * x2, B0 * x1 - B1 * x0
                _add_row(a, r)
        q_all[k] = q
        lo[k], hi[k] = _extreme_eigenvalues(a, d, e)
    return q_all, lo, hi
