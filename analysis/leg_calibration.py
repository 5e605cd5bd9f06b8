"""The four steps of Table I (2005 paper): calibration from leg observations, camera poses unknown.

Step 1: joint centres A_j^m by eq. (4), revolute axes by eq. (5), actuator axes by eq. (6), then
A_j^0, all in the camera frames C_alpha. Step 2: base-frame parameters from the scalar products
of eq. (7) by minimizing F1 (eq. 8). Step 3: leg lengths by minimizing F2 (eq. 14); it uses step
1's camera-frame results, not step 2's, so steps 2 and 3 stay independent. Step 4: end-effector
joint centres by F3 (eq. 16), then C_alpha T_E (eq. 20) and C_alpha T_B (eq. 22).
The I4 variants follow Section V-C.

Sign mapping: the 2005 paper's h = u x CP is minus our Plücker moment (models/lines.py), so eq.
(4) (A M x u = 0) is written here as [u]x A = u x M, which holds in either convention.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares

from legvision.models.errors import CalibrationError
from legvision.models.mechanism import Mechanism
from legvision.models.mechanism_i4 import I4Parameters
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec, skew, unit

_TIGHT = dict(xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)


# ---------------------------------------------------------------- step 1 (eq. 4-6)

def joint_centre(u_C: np.ndarray, M_C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (4): the point A nearest to N_I >= 2 axis lines (u_k, M_k), by SVD least squares.

    Stacks [u_k]x A = u_k x M_k (3 N_I rows, rank 2 each). Returns A and the distances (N_I,)
    of A from each line (the residuals the paper uses to estimate the joint-centre accuracy).
    """
    u_C, M_C = np.asarray(u_C, dtype=float), np.asarray(M_C, dtype=float)
    if len(u_C) < 2:
        raise CalibrationError("eq. (4) needs at least two leg orientations per locked actuator (N_I >= 2)")
    A_mat = np.concatenate([skew(u) for u in u_C])
    b = np.cross(u_C, M_C).reshape(-1)
    A, *_ = np.linalg.lstsq(A_mat, b, rcond=None)
    return A, np.linalg.norm(np.cross(M_C - A, u_C), axis=1)


def weighted_joint_centre(u_C: np.ndarray, M_C: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (4) weighted by how well each axis line is placed: the point A minimizing
        sum_k (A - M_k)^T W_k (A - M_k),   W_k = n_k n_k^T / h_k^2 + d_k d_k^T R^2 / h_k^4,
    with d_k the direction from the optical centre to the axis (perpendicular to u_k), h_k its distance and
    n_k = u_k x d_k. An axis from two image edges of a cylinder of radius R (eq. 2-3, 15-16) is placed sideways to
    ~ h eps (eps the edges' angle noise) but in depth to ~ h^2 eps / R, the depth taken from the apparent width:
    W_k is the inverse of that covariance (up to one common factor). Not the paper's method (eq. 4 weighs every
    direction alike); returns A and the same distances as joint_centre."""
    u_C, M_C = np.asarray(u_C, dtype=float), np.asarray(M_C, dtype=float)
    if len(u_C) < 2:
        raise CalibrationError("eq. (4) needs at least two leg orientations per locked actuator (N_I >= 2)")
    u = u_C / np.linalg.norm(u_C, axis=1, keepdims=True)
    m = M_C - np.sum(M_C * u, axis=1, keepdims=True) * u  # the axis's point nearest the optical centre
    h = np.linalg.norm(m, axis=1)
    d = m / h[:, None]
    n = np.cross(u, d)
    W = (np.einsum("ki,kj->kij", n, n) / h[:, None, None] ** 2
         + np.einsum("ki,kj->kij", d, d) * radius**2 / h[:, None, None] ** 4)
    A = np.linalg.solve(W.sum(axis=0), np.einsum("kij,kj->i", W, M_C))
    return A, np.linalg.norm(np.cross(M_C - A, u_C), axis=1)


def revolute_axis(u_C: np.ndarray) -> np.ndarray:
    """Eq. (5): unit v with v . u_k = 0 for all k, the right singular vector of the smallest singular value."""
    if len(u_C) < 2:
        raise CalibrationError("eq. (5) needs at least two leg orientations")
    return np.linalg.svd(np.asarray(u_C, dtype=float))[2][-1]


def actuator_axis(A_m: np.ndarray, A_l: np.ndarray, q_m: float, q_l: float) -> np.ndarray:
    """Eq. (6): A^m A^l = (q^l - q^m) w, so w = unit(A^m A^l / (q^l - q^m))."""
    if abs(q_l - q_m) < 1e-9:
        raise CalibrationError("eq. (6) needs two different actuator positions")
    return unit((np.asarray(A_l) - A_m) / (q_l - q_m))


@dataclass(frozen=True)
class LockedActuatorViews:
    """Step 1, stage 1 data of one leg: actuator locked at q, N_I images of its m bars (axes in C)."""

    q: float
    u_C: np.ndarray  # (N_I, m, 3)
    M_C: np.ndarray  # (N_I, m, 3)
    weight_radius: float | None = None  # bar radius: the centres by weighted_joint_centre; None: eq. (4)


@dataclass(frozen=True)
class Step1Leg:
    """Step 1 result for one leg in one camera frame."""

    A0_C: np.ndarray
    w_C: np.ndarray
    v_C: np.ndarray  # NaN for a spherical joint
    residuals: np.ndarray  # eq. (4) distances, all images and bars (m)


def bar_joint_centres(views: LockedActuatorViews) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each bar's joint centre and distances: eq. (4), or weighted_joint_centre with views.weight_radius."""
    r = views.weight_radius
    return [joint_centre(views.u_C[:, b], views.M_C[:, b]) if r is None
            else weighted_joint_centre(views.u_C[:, b], views.M_C[:, b], r) for b in range(views.u_C.shape[1])]


def leg_joint_centre(views: LockedActuatorViews) -> tuple[np.ndarray, np.ndarray]:
    """A_j^m as the centre of its bars' joints (eq. 4 per bar, or its weighted form with views.weight_radius;
    Section V-C 1 for parallelograms)."""
    per_bar = bar_joint_centres(views)
    return np.mean([c for c, _ in per_bar], axis=0), np.concatenate([r for _, r in per_bar])


def step1_leg(positions: list[LockedActuatorViews], revolute: bool = False) -> Step1Leg:
    """Step 1 for one leg (Table I): eq. (4) at each actuator position, eq. (6) between the first and
    last, A_j^0 = A_j^m - q^m w_j averaged over positions, eq. (5) from all orientations if revolute, with
    its sign such that det(w, mean u, v) >= 0 (the design's axes follow the same rule: v = w x u at home)."""
    if len(positions) < 2:
        raise CalibrationError("step 1 needs the leg observed at two actuator positions (eq. 6)")
    centres, residuals = zip(*(leg_joint_centre(p) for p in positions))
    w = actuator_axis(centres[0], centres[-1], positions[0].q, positions[-1].q)
    A0 = np.mean([c - p.q * w for c, p in zip(centres, positions)], axis=0)
    v = np.full(3, np.nan)
    if revolute:
        u = np.concatenate([p.u_C.mean(axis=1) for p in positions])
        v = revolute_axis(u)
        v = v if np.cross(w, u.mean(axis=0)) @ v >= 0 else -v  # eq. (5) gives v up to sign; F1 needs one: along w x u
    return Step1Leg(A0, w, v, np.concatenate(residuals))


# ---------------------------------------------------------------- helpers: parameterizations

def _tangent_basis(w0: np.ndarray) -> np.ndarray:
    """Two unit vectors (2, 3) orthogonal to w0 and to each other."""
    a = np.eye(3)[np.argmin(np.abs(w0))]
    e1 = unit(np.cross(w0, a))
    return np.stack([e1, np.cross(w0, e1)])


def _frame_points(theta: np.ndarray, n: int, frame_legs) -> tuple[np.ndarray, int]:
    """n points in an intrinsic frame (Section III-D): frame_legs[0] at 0, [1] on x, [2] in (x, y); 3n - 6 numbers."""
    P = np.zeros((n, 3))
    i, j, k = frame_legs
    P[j, 0] = theta[0]
    P[k, :2] = theta[1:3]
    rest = [g for g in range(n) if g not in frame_legs]
    P[rest] = theta[3:3 + 3 * len(rest)].reshape(-1, 3)
    return P, 3 + 3 * len(rest)


def _frame_points_theta(P: np.ndarray, frame_legs) -> np.ndarray:
    i, j, k = frame_legs
    rest = [g for g in range(len(P)) if g not in frame_legs]
    return np.concatenate([[P[j, 0]], P[k, :2], P[rest].reshape(-1)])


def _pair_products(V: np.ndarray) -> np.ndarray:
    """Upper-triangular scalar products V_p . V_q, p <= q (eq. 8)."""
    G = V @ V.T
    return G[np.triu_indices(len(V))]


# ---------------------------------------------------------------- step 2 (eq. 7-8)

@dataclass(frozen=True)
class LocationStep1:
    """Step 1 results at camera location alpha for its observed legs N_alpha (in leg order)."""

    legs: tuple[int, ...]
    A0_C: np.ndarray  # (n_alpha, 3)
    w_C: np.ndarray
    v_C: np.ndarray   # NaN rows for spherical joints


def vector_set(A0: np.ndarray, w: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Eq. (7): V = {A_g0^0 A_g^0} U {v_j, j in R_alpha} U {w_j} for one location (rows)."""
    rows = [A0[1:] - A0[0], w]
    rev = np.all(np.isfinite(v), axis=1)
    if np.any(rev):
        rows.append(v[rev])
    return np.concatenate(rows)


def f1_residuals(locations: list[LocationStep1], unpack):
    """The residual function of F1 (eq. 8): theta -> the measured minus modelled scalar products of eq. (7) at
    every location, where unpack(theta) = (A0, w, v) in {B} (v: revolute axes, NaN rows for other joints)."""
    measured = [_pair_products(vector_set(loc.A0_C, loc.w_C, loc.v_C)) for loc in locations]

    def residuals(theta):
        A0, w, v = unpack(theta)
        out = []
        for loc, meas in zip(locations, measured):
            idx = list(loc.legs)
            v_obs = np.where(np.all(np.isfinite(loc.v_C), axis=1)[:, None], v[idx], np.nan)
            out.append(meas - _pair_products(vector_set(A0[idx], w[idx], v_obs)))
        return np.concatenate(out)

    return residuals


def step2_base_frame(locations: list[LocationStep1], a_priori: Mechanism, frame_legs=(0, 1, 2)) -> Mechanism:
    """Step 2: A_j^0, w_j, v_j in the base frame {B} (defined by the A^0 of `frame_legs`) minimizing F1, eq. (8).

    `a_priori` must be expressed in that intrinsic frame; it is the starting point and supplies
    the parameters step 2 does not touch (lengths, branches, bars).
    """
    n = a_priori.n_legs
    rev = a_priori.revolute
    basis_w = [_tangent_basis(w) for w in a_priori.w_B]
    basis_v = [_tangent_basis(v) if r else None for v, r in zip(a_priori.revolute_axis_B, rev)]
    n_pts = 3 * n - 6

    def unpack(theta):
        A0, _ = _frame_points(theta, n, frame_legs)
        t = theta[n_pts:]
        w = unit(a_priori.w_B + np.einsum("ni,nij->nj", t[:2 * n].reshape(n, 2), np.array(basis_w)))
        v = np.full((n, 3), np.nan)
        tv = t[2 * n:].reshape(-1, 2)
        for slot, j in enumerate(np.nonzero(rev)[0]):
            v[j] = unit(a_priori.revolute_axis_B[j] + tv[slot] @ basis_v[j])
        return A0, w, v

    residuals = f1_residuals(locations, unpack)
    theta0 = np.concatenate([_frame_points_theta(a_priori.p_BA0, frame_legs), np.zeros(2 * n + 2 * int(rev.sum()))])
    sol = least_squares(residuals, theta0, **_TIGHT)
    A0, w, v = unpack(sol.x)
    return replace(a_priori, p_BA0=A0, w_B=w, revolute_axis_B=v)


# ---------------------------------------------------------------- step 3 (eq. 12-14)

@dataclass(frozen=True)
class PoseSetViews:
    """The pose set seen from location alpha: encoders q (K, n) and leg directions u_C (K, n_alpha, 3)."""

    legs: tuple[int, ...]
    q: np.ndarray
    u_C: np.ndarray


def _B_in_camera(step1: LocationStep1, views: PoseSetViews, lengths: np.ndarray) -> np.ndarray:
    """Eq. (12): B_j,k = A_j,k + L_j u_j,k in C_alpha with A_j,k = A_j^0 + q_j,k w_j from step 1; (K, n_alpha, 3)."""
    idx = list(views.legs)
    A = step1.A0_C + views.q[:, idx, None] * step1.w_C
    return A + lengths[idx][None, :, None] * views.u_C


def _pair_sq_distances(B: np.ndarray, pairs) -> np.ndarray:
    """||B_j B_g||^2 for index pairs, shape (K, n_pairs)."""
    i, g = np.array(pairs).T
    return np.sum((B[:, g] - B[:, i]) ** 2, axis=-1)


def _pairs(n_alpha: int, allowed=None):
    return [(a, b) for a in range(n_alpha) for b in range(a + 1, n_alpha) if allowed is None or (a, b) in allowed]


def step3_lengths(step1: list[LocationStep1], views: list[PoseSetViews], L0: np.ndarray, pairs_of=None, shared_length: bool = False) -> np.ndarray:
    """Step 3: the lengths L_j minimizing F2 (eq. 14), distance invariance between poses k and k+1.

    pairs_of(location) may restrict the pairs (local indices) to those whose distance is invariant
    (the I4: B1B2 and B3B4 only); shared_length=True fits one L for all legs (the I4).
    """
    L0 = np.asarray(L0, dtype=float)

    def lengths(theta):
        return np.full(L0.shape, theta[0]) if shared_length else theta

    def residuals(theta):
        L = lengths(theta)
        out = []
        for s1, pv in zip(step1, views):
            pairs = _pairs(len(pv.legs), None if pairs_of is None else pairs_of(pv))
            d2 = _pair_sq_distances(_B_in_camera(s1, pv, L), pairs)
            out.append((d2[1:] - d2[:-1]).reshape(-1))
        return np.concatenate(out)

    theta0 = L0[:1].copy() if shared_length else L0.copy()
    return lengths(least_squares(residuals, theta0, x_scale=0.1, **_TIGHT).x)


# ---------------------------------------------------------------- step 4 (eq. 16, 20, 22)

def step4_platform_points(step1: list[LocationStep1], views: list[PoseSetViews], lengths: np.ndarray, p_EB0: np.ndarray, frame_legs=(0, 1, 2)) -> np.ndarray:
    """Step 4: B_j in the end-effector frame {E} (defined by B of `frame_legs`) minimizing F3, eq. (16).

    The measured ||B_j B_g||^2 in C_alpha is the mean over the pose set (it is invariant).
    """
    n = len(p_EB0)
    data = []
    for s1, pv in zip(step1, views):
        pairs = _pairs(len(pv.legs))
        d2 = _pair_sq_distances(_B_in_camera(s1, pv, lengths), pairs).mean(axis=0)
        glob = [(pv.legs[a], pv.legs[b]) for a, b in pairs]
        data.append((glob, d2))

    def residuals(theta):
        P, _ = _frame_points(theta, n, frame_legs)
        return np.concatenate([d2 - _pair_sq_distances(P[None], glob)[0] for glob, d2 in data])

    sol = least_squares(residuals, _frame_points_theta(p_EB0, frame_legs), x_scale=0.1, **_TIGHT)
    return _frame_points(sol.x, n, frame_legs)[0]


def absolute_orientation(p_F: np.ndarray, p_C: np.ndarray) -> Pose:
    """X_CF with p_C ~ X_CF * p_F in the least-squares sense (SVD; the starting point of eq. 20/22)."""
    cF, cC = p_F.mean(axis=0), p_C.mean(axis=0)
    U, _, Vt = np.linalg.svd((p_C - cC).T @ (p_F - cF))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    return Pose(R, cC - R @ cF)


def transform_from_rays(p_F: np.ndarray, p_C: np.ndarray) -> Pose:
    """Eq. (20)/(22): X_CF minimizing sum ||(R_CF p_F + t) x unit(p_C)||^2, the points' offsets from
    the camera rays through their measured positions. Needs three non-collinear points (eq. 21)."""
    p_F, p_C = np.asarray(p_F, float).reshape(-1, 3), np.asarray(p_C, float).reshape(-1, 3)
    if len(p_F) < 3:
        raise CalibrationError("eq. (20)/(22) needs at least three observed legs (condition 21)")
    X0 = absolute_orientation(p_F, p_C)
    rays = unit(p_C)

    def residuals(x):
        R = rotation_from_rotvec(x[:3]) @ X0.R
        return np.cross(p_F @ R.T + x[3:], rays).reshape(-1)

    sol = least_squares(residuals, np.concatenate([np.zeros(3), X0.p]), **_TIGHT)
    return Pose(rotation_from_rotvec(sol.x[:3]) @ X0.R, sol.x[3:])


def camera_to_end_effector(step1: LocationStep1, views: PoseSetViews, lengths: np.ndarray, p_EB: np.ndarray) -> list[Pose]:
    """Eq. (20): X_C_alpha E_k for every pose k of the set (the end-effector moves between images)."""
    B = _B_in_camera(step1, views, lengths)
    idx = list(views.legs)
    return [transform_from_rays(p_EB[idx], B[k]) for k in range(len(B))]


def camera_to_base(step1: LocationStep1, views: PoseSetViews, base: Mechanism) -> Pose:
    """Eq. (22): X_C_alpha B from the joint centres A_j,k known in {B} (step 2) and in C_alpha (step 1)."""
    idx = list(views.legs)
    A_C = step1.A0_C + views.q[:, idx, None] * step1.w_C
    A_B = base.joint_centres(views.q)[:, idx]
    return transform_from_rays(A_B.reshape(-1, 3), A_C.reshape(-1, 3))


# ---------------------------------------------------------------- the I4 (Section V-C)

@dataclass(frozen=True)
class I4Step1:
    """I4 step 1 in the camera frame: A_j^0 (4, 3), the base axes x_B, y_B, z_B, eq. (4) residuals."""

    A0_C: np.ndarray
    R_CB: np.ndarray
    residuals: np.ndarray


def i4_step1(views: list[LockedActuatorViews], q02_a_priori: float) -> I4Step1:
    """Section V-C 1: A_j^m from each pair of bar joints (eq. 4), x_B along A1A2 and A3A4, z_B normal
    to the plane of the A_j, then A_j^0 = A_j^m - q_j^m x_B. x_B is oriented with increasing encoders
    (the a-priori q02 says whether A_2 lies ahead of A_1)."""
    if len(views) != 4:
        raise CalibrationError("I4 step 1 needs the four legs, each with its actuator locked")
    centres, residuals = zip(*(leg_joint_centre(v) for v in views))
    A = np.array(centres)
    q = np.array([v.q for v in views])
    s12 = np.sign(q[1] + q02_a_priori - q[0])
    x = unit(s12 * unit(A[1] - A[0]) + s12 * unit(A[3] - A[2]) * np.sign(np.dot(A[1] - A[0], A[3] - A[2])))
    across = np.array([A[2] - A[0], A[3] - A[1]])
    y = unit(np.mean(across - np.outer(across @ x, x), axis=0))
    R_CB = np.stack([x, y, np.cross(x, y)], axis=1)
    return I4Step1(A - q[:, None] * x, R_CB, np.concatenate(residuals))


def i4_step2(s1: list[I4Step1], a_priori: I4Parameters) -> tuple[float, float, float, float]:
    """Section V-C 2: (q02, q03, q04, H) minimizing F1 (eq. 8), summed over the camera locations, on
    V = (A1A2, A1A3, A1A4) at encoder zero."""
    meas = [_pair_products(s.A0_C[1:] - s.A0_C[0]) for s in s1]

    def residuals(t):
        q02, q03, q04, H = t
        model = _pair_products(np.array([[q02, 0.0, 0.0], [q03, 2 * H, 0.0], [q04, 2 * H, 0.0]]))
        return np.concatenate([m - model for m in meas])

    sol = least_squares(residuals, [a_priori.q02, a_priori.q03, a_priori.q04, a_priori.H], **_TIGHT)
    return tuple(float(v) for v in sol.x)


def i4_as_location(s1: I4Step1) -> LocationStep1:
    """The I4 step-1 result in the general camera-frame form (w_j = x_B for all legs)."""
    return LocationStep1((0, 1, 2, 3), s1.A0_C, np.tile(s1.R_CB[:, 0], (4, 1)), np.full((4, 3), np.nan))


I4_INVARIANT_PAIRS = {(0, 1), (2, 3)}


def i4_step3(s1: list[I4Step1], views: list[PoseSetViews], L0: float) -> float:
    """Section V-C 3: the one length L from F2 (eq. 14) on the invariant distances ||B1B2||, ||B3B4||."""
    L = step3_lengths([i4_as_location(s) for s in s1], views, np.full(4, L0), pairs_of=lambda _: I4_INVARIANT_PAIRS, shared_length=True)
    return float(L[0])


def i4_step4(s1: list[I4Step1], views: list[PoseSetViews], L: float, H: float) -> tuple[float, float]:
    """Section V-C 4: S from F3 (eq. 16) on ||B1B2|| = ||B3B4|| = 2S (closed form 4S^2 = mean d^2),
    S' from eq. (25): S' = H + L (u_3 - u_1) . y_B / 2 (and legs 2, 4), averaged over the pose sets."""
    d2, du = [], []
    for s, pv in zip(s1, views):
        B = _B_in_camera(i4_as_location(s), pv, np.full(4, L))
        d2.append(_pair_sq_distances(B, sorted(I4_INVARIANT_PAIRS)).reshape(-1))
        du.append(np.concatenate([pv.u_C[:, 2] - pv.u_C[:, 0], pv.u_C[:, 3] - pv.u_C[:, 1]]) @ s.R_CB[:, 1])
    S = 0.5 * np.sqrt(np.mean(np.concatenate(d2)))
    S_prime = H + 0.5 * L * np.mean(np.concatenate(du))
    return float(S), float(S_prime)
