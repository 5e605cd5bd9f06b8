"""The maximum-likelihood calibration: a bundle adjustment of ^cA_i, ^eB_i, the joint offsets and the platform poses
(Levenberg-Marquardt on the Schur complement), and `estimate`, the method dispatcher."""
from __future__ import annotations

import numpy as np

from legvision.analysis.calibration.linear import CalibrationEstimate, estimate_linear
from legvision.analysis.leg_calibration import absolute_orientation
from legvision.models.calibration_problem import noise_sigma
from legvision.models.errors import CalibrationError, VisibilityError
from legvision.models.lines import cylinder_edges, direction_from_edges, plucker_from_point_direction
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec, skew, unit

METHODS = ("linear", "refined")
ENCODER_STD_M = 1e-6  # weight of the encoder lengths in the bundle (m): practically a constraint


def tangent_basis(v: np.ndarray) -> np.ndarray:
    """Orthonormal basis (..., 3, 2) of the plane orthogonal to the unit vectors v (..., 3)."""
    a = np.where(np.abs(v[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    t1 = unit(np.cross(v, a))
    t2 = np.cross(v, t1)
    return np.stack([t1, t2], axis=-1)


def partial_mask(visible) -> np.ndarray | None:
    """The (n, 6) mask of seen legs, or None when every leg is seen (the full-visibility code path)."""
    if visible is None:
        return None
    visible = np.asarray(visible, bool)
    return None if visible.all() else visible


def _edge_weights(edges, visible):
    """Tangent bases of the measured edges and a (n, 24) 0/1 weight of the edge residuals (None: all seen)."""
    if visible is None:
        return tangent_basis(edges), None
    safe = np.where(visible[..., None, None], edges, np.array([0.0, 0.0, 1.0]))  # hidden: any unit vector, weight 0
    weights = np.repeat(visible.astype(float), 4, axis=-1)  # (n, 6 legs x 2 edges x 2 components)
    return tangent_basis(safe), weights


def predicted_edges(p_CA: np.ndarray, u_C: np.ndarray, radius: float) -> np.ndarray:
    """Eq. (15)-(16) for axes through p_CA (..., 3) along u_C (..., 3): edges (..., 2, 3)."""
    u, h_dir, h = plucker_from_point_direction(p_CA, u_C)
    e1, e2 = cylinder_edges(u, h_dir, h, radius)
    return np.stack([e1, e2], axis=-2)


def predicted_edges_jacobian(p_CA: np.ndarray, d: np.ndarray, radius: float):
    """Eq. (15)-(16) for the axis through p_CA (..., 3) along d / |d| (d (..., 3), any length), with derivatives.

    Returns the edges e (..., 2, 3), de/dp (..., 2, 3, 3) and de/dd (..., 2, 3, 3), by the chain rule through
    u = d/|d|, m = p x u = h h_dir (eq. 4), cos = sqrt(h^2 - R^2)/h, sin = R/h and e = -+cos h_dir - sin u x h_dir.
    """
    L = np.linalg.norm(d, axis=-1)[..., None]
    u = d / L
    eye = np.eye(3)
    du_dd = (eye - u[..., :, None] * u[..., None, :]) / L[..., None]
    m = np.cross(p_CA, u)
    h = np.linalg.norm(m, axis=-1)[..., None]
    if np.any(h < 1e-12):
        raise VisibilityError("a line passes through the reference point: its h_dir is undefined")
    if np.any(h <= radius):
        raise VisibilityError("the optical centre lies inside a leg cylinder")
    hd = m / h
    cos, sin = np.sqrt(h**2 - radius**2) / h, radius / h
    side = np.cross(u, hd)
    e = np.stack([-cos * hd - sin * side, cos * hd - sin * side], axis=-2)
    dhd_dm = (eye - hd[..., :, None] * hd[..., None, :]) / h[..., None]
    skew_u = skew(u)
    dcos_dh, dsin_dh = radius**2 / (cos * h**3), -radius / h**2  # (..., 1)
    out = []
    for dm, extra_side in ((-skew_u, None), (skew(p_CA) @ du_dd, -skew(hd) @ du_dd)):  # d/dp, d/dd
        dh = np.einsum("...i,...ij->...j", hd, dm)[..., None, :]  # (..., 1, 3)
        dhd = dhd_dm @ dm
        dside = skew_u @ dhd if extra_side is None else skew_u @ dhd + extra_side
        common = -side[..., :, None] * (dsin_dh[..., None] * dh) - sin[..., None] * dside
        along = hd[..., :, None] * (dcos_dh[..., None] * dh) + cos[..., None] * dhd
        out.append(np.stack([common - along, common + along], axis=-3))
    return e, out[0], out[1]


class _BundleModel:
    """Refined parameterization: globals (A 18, B 18, dq 6), per configuration (dt 3, dw 3)."""

    n_global = 42
    n_local = 6

    def __init__(self, edges, q, radius, sigma, encoder_std=ENCODER_STD_M, visible=None):
        self.T, self.seen_weights = _edge_weights(edges, partial_mask(visible))  # (n, 6, 2, 3, 2), (n, 24) or None
        self.q, self.radius = q, radius
        self.w_edge, self.w_enc = 1.0 / sigma, 1.0 / encoder_std

    @staticmethod
    def unpack(x):
        return x[:18].reshape(6, 3), x[18:36].reshape(6, 3), x[36:42]

    def residual(self, x, R, t):
        A, B, dq = self.unpack(x)
        d = np.einsum("nij,kj->nki", R, B) + t[:, None, :] - A[None]
        L = np.linalg.norm(d, axis=-1)
        e = predicted_edges(np.broadcast_to(A, d.shape), d / L[..., None], self.radius)
        r_edge = np.einsum("nkeca,nkec->nkea", self.T, e).reshape(len(R), -1) * self.w_edge
        if self.seen_weights is not None:
            r_edge = r_edge * self.seen_weights  # residuals only for the seen legs
        r_enc = (L - self.q - dq) * self.w_enc
        return np.concatenate([r_edge, r_enc], axis=1)

    # Global columns of leg i: A_i (3i..3i+2), B_i (18+3i..), dq_i (36+i); each leg's residuals see only its 7.
    LEG_COLUMNS = np.array([[3 * i, 3 * i + 1, 3 * i + 2, 18 + 3 * i, 19 + 3 * i, 20 + 3 * i, 36 + i] for i in range(6)])

    def jacobian_blocks(self, x, R, t):
        """Analytic Jacobian, sparse: per leg J_g (n, 6, 5, 7) on LEG_COLUMNS and J_l (n, 6, 5, 6), rows = the leg's
        4 edge residuals then its encoder residual.

        d_ij = R_j B_i + t_j - A_i; de/dA = de/dp - de/dd, de/dB = de/dd R_j, de/dt = de/dd and, for the local
        rotation R_j <- exp([w]x) R_j, de/dw = -de/dd [R_j B_i]x; the encoder residual has dL/dd = u^T.
        """
        A, B, _ = self.unpack(x)
        n = len(R)
        RB = np.einsum("nij,kj->nki", R, B)
        d = RB + t[:, None, :] - A[None]
        u = d / np.linalg.norm(d, axis=-1)[..., None]
        _, de_dp, de_dd = predicted_edges_jacobian(np.broadcast_to(A, d.shape), d, self.radius)
        Tt = np.swapaxes(self.T, -1, -2) * self.w_edge  # (n, 6, 2, 2, 3): edge residuals = Tt @ e
        dr_dd = (Tt @ de_dd).reshape(n, 6, 4, 3)
        dr_dA = (Tt @ de_dp).reshape(n, 6, 4, 3) - dr_dd
        dr_dB = dr_dd @ R[:, None]
        dr_dw = -dr_dd @ skew(RB)
        if self.seen_weights is not None:
            seen = self.seen_weights.reshape(n, 6, 4, 1)
            dr_dd, dr_dA, dr_dB, dr_dw = dr_dd * seen, dr_dA * seen, dr_dB * seen, dr_dw * seen
        du = u * self.w_enc  # (n, 6, 3): the encoder residual over d
        J_g = np.zeros((n, 6, 5, 7))
        J_g[:, :, :4, :3], J_g[:, :, :4, 3:6] = dr_dA, dr_dB
        J_g[:, :, 4, :3], J_g[:, :, 4, 3:6], J_g[:, :, 4, 6] = -du, np.einsum("nki,nij->nkj", du, R), -self.w_enc
        J_l = np.empty((n, 6, 5, 6))
        J_l[:, :, :4, :3], J_l[:, :, :4, 3:] = dr_dd, dr_dw
        J_l[:, :, 4, :3], J_l[:, :, 4, 3:] = du, np.cross(RB, du)  # dL/dw = (R B x u)^T
        return J_g, J_l

    def residual_blocks(self, r):
        """The residual (n, 30) of `residual` in the rows of `jacobian_blocks` (n, 6, 5)."""
        return np.concatenate([r[:, :24].reshape(len(r), 6, 4), r[:, 24:, None]], axis=-1)

    def jacobians(self, x, R, t):
        """Analytic J_g (n, 30, 42) and J_l (n, 30, 6) of `residual`, dense, in the layout of `_jacobians`."""
        J_g_blocks, J_l_blocks = self.jacobian_blocks(x, R, t)
        n = len(R)
        J_g = np.zeros((n, 6, 5, 42))
        for i, cols in enumerate(self.LEG_COLUMNS):
            J_g[:, i, :, cols] = np.moveaxis(J_g_blocks[:, i], -1, 0)
        order = lambda J: np.concatenate([J[:, :, :4].reshape(n, 24, -1), J[:, :, 4]], axis=1)  # noqa: E731
        return order(J_g), order(J_l_blocks)

    def normal_blocks(self, x, R, t, r, fixed):
        """`_normal_blocks` of the analytic Jacobian, from its leg blocks: U is block diagonal (one 7 x 7 per leg)."""
        J_g, J_l = self.jacobian_blocks(x, R, t)
        J_l[fixed] = 0.0
        rb = self.residual_blocks(r)
        n = len(R)
        J_gT = np.swapaxes(J_g, -1, -2)  # (n, 6, 7, 5)
        perm = self.LEG_COLUMNS.ravel()
        U = np.zeros((42, 42))
        for i, cols in enumerate(self.LEG_COLUMNS):
            U[np.ix_(cols, cols)] = np.sum(J_gT[:, i] @ J_g[:, i], axis=0)
        W = np.empty((n, 42, 6))
        W[:, perm] = (J_gT @ J_l).reshape(n, 42, 6)
        gg = np.empty(42)
        gg[perm] = np.sum(J_gT @ rb[..., None], axis=0).ravel()
        J_l = J_l.reshape(n, 30, 6)
        J_lT = np.swapaxes(J_l, 1, 2)
        return U, J_lT @ J_l, W, gg, (J_lT @ rb.reshape(n, 30, 1))[..., 0]

    @staticmethod
    def move_global(x, dx):
        return x + dx

    @staticmethod
    def move_local(R, t, dl):
        return rotation_from_rotvec(dl[:, 3:]) @ R, t + dl[:, :3]


class _PerLegModel:
    """Linear parameterization (eq. 37-39 model): globals A (18), per configuration 6 free leg directions (12)."""

    n_global = 18
    n_local = 12

    def __init__(self, edges, radius, sigma, visible=None):
        self.T, self.seen_weights = _edge_weights(edges, partial_mask(visible))
        self.radius, self.w_edge = radius, 1.0 / sigma

    def residual(self, x, U, _unused):
        A = x.reshape(6, 3)
        e = predicted_edges(np.broadcast_to(A, U.shape), U, self.radius)
        r = np.einsum("nkeca,nkec->nkea", self.T, e).reshape(len(U), -1) * self.w_edge
        return r if self.seen_weights is None else r * self.seen_weights

    @staticmethod
    def move_global(x, dx):
        return x + dx

    @staticmethod
    def move_local(U, unused, dl):
        Tu = tangent_basis(U)  # (n, 6, 3, 2)
        return unit(U + np.einsum("nkca,nka->nkc", Tu, dl.reshape(len(U), 6, 2))), unused


def _jacobians(model, x, Lp, Lq, eps=1e-7):
    """Central differences: J_g (n, m, P) and J_l (n, m, L); local columns perturbed in all configurations at once."""
    n = len(Lp)
    cols = []
    for k in range(model.n_global):
        dx = np.zeros_like(x)
        dx[k] = eps
        cols.append((model.residual(model.move_global(x, dx), Lp, Lq)
                     - model.residual(model.move_global(x, -dx), Lp, Lq)) / (2 * eps))
    J_g = np.stack(cols, axis=-1)
    cols = []
    for k in range(model.n_local):
        dl = np.zeros((n, model.n_local))
        dl[:, k] = eps
        plus = model.residual(x, *model.move_local(Lp, Lq, dl))
        minus = model.residual(x, *model.move_local(Lp, Lq, -dl))
        cols.append((plus - minus) / (2 * eps))
    J_l = np.stack(cols, axis=-1)
    return J_g, J_l


def analytic_normal_blocks(model, x, Lp, Lq, r, fixed):
    """The normal-equation blocks from the model's analytic sparse Jacobian."""
    return model.normal_blocks(x, Lp, Lq, r, fixed)


def central_difference_normal_blocks(model, x, Lp, Lq, r, fixed):
    """The normal-equation blocks from the central-difference Jacobian (`_jacobians`, the reference)."""
    return _normal_blocks(*_jacobians(model, x, Lp, Lq), r, fixed)


def _normal_blocks(J_g, J_l, r, fixed):
    """U = sum_j J_gj^T J_gj, V_j = J_lj^T J_lj, W_j = J_gj^T J_lj and the gradients (J_l of fixed configurations zeroed)."""
    J_l = J_l.copy()
    J_l[fixed] = 0.0
    U = np.einsum("nmp,nmq->pq", J_g, J_g)
    V = np.einsum("nma,nmb->nab", J_l, J_l)
    W = np.einsum("nmp,nma->npa", J_g, J_l)
    return U, V, W, np.einsum("nmp,nm->p", J_g, r), np.einsum("nma,nm->na", J_l, r)


def _schur(U, V, W, fixed, lam=0.0, fast=True):
    """S = U - sum_j W_j V_j^-1 W_j^T (with Levenberg-Marquardt damping lam) and V^-1.

    fast: the sum by stacked matrix products; else by the three-operand einsum of the reference (~40x slower).
    """
    Ud = U + lam * np.diag(np.diag(U))
    Vd = V + lam * np.einsum("nab,ab->nab", V, np.eye(V.shape[-1]))
    idle = np.diagonal(Vd, axis1=-2, axis2=-1) == 0.0  # local parameters no residual sees (a hidden leg's direction)
    if idle.any():
        j, a = np.nonzero(idle)
        Vd[j, a, a] = 1.0
    Vd[fixed] = np.eye(V.shape[-1])
    Vinv = np.linalg.inv(Vd)
    Vinv[fixed] = 0.0
    if fast:
        S = Ud - np.sum(W @ Vinv @ np.swapaxes(W, 1, 2), axis=0)
    else:
        S = Ud - np.einsum("npa,nab,nqb->pq", W, Vinv, W)
    return S, Vinv


def _levenberg_marquardt(model, x, Lp, Lq, fixed, max_iterations=50, tol=1e-12, fast=False):
    """Levenberg-Marquardt on the Schur complement of the local parameters.

    fast: analytic sparse normal blocks (`model.normal_blocks`) and matrix-product reductions; else the
    reference (central-difference Jacobian, einsum reductions), the estimator as it was before issue 16.
    """
    normal = analytic_normal_blocks if fast else central_difference_normal_blocks
    r = model.residual(x, Lp, Lq)
    cost = float(np.sum(r**2))
    lam, it = 1e-4, 0
    for it in range(1, max_iterations + 1):
        U, V, W, gg, gl = normal(model, x, Lp, Lq, r, fixed)
        improved = False
        while lam < 1e10:
            S, Vinv = _schur(U, V, W, fixed, lam, fast)
            if fast:
                dg = np.linalg.solve(S, -gg + np.sum(W @ (Vinv @ gl[..., None]), axis=0)[:, 0])
                dl = -(Vinv @ (gl + (dg @ W))[..., None])[..., 0]
            else:
                dg = np.linalg.solve(S, -gg + np.einsum("npa,nab,nb->p", W, Vinv, gl))
                dl = -np.einsum("nab,nb->na", Vinv, gl + np.einsum("npa,p->na", W, dg))
            x_new = model.move_global(x, dg)
            Lp_new, Lq_new = model.move_local(Lp, Lq, dl)
            r_new = model.residual(x_new, Lp_new, Lq_new)
            cost_new = float(np.sum(r_new**2))
            if cost_new <= cost:
                improved = True
                break
            lam *= 10.0
        if not improved:
            break
        drop = cost - cost_new
        x, Lp, Lq, r, cost = x_new, Lp_new, Lq_new, r_new, cost_new
        lam = max(lam / 10.0, 1e-9)
        if drop <= tol * max(cost, 1e-30) or np.max(np.abs(dg)) < 1e-14:
            break
    U, V, W, _, _ = normal(model, x, Lp, Lq, r, fixed)
    S, _ = _schur(U, V, W, fixed, fast=fast)
    return x, Lp, Lq, cost, it, S


def _global_covariance(S, block=slice(0, 18)):
    """(6, 3, 3) covariance of the A_i from the Schur complement S (information of the globals)."""
    cov = np.linalg.inv(S)[block, block]
    return np.stack([cov[3 * i:3 * i + 3, 3 * i:3 * i + 3] for i in range(6)])


def rigid_fit(P: np.ndarray, Q: np.ndarray) -> Pose:
    """The rigid X with Q ~ X P in the least-squares sense (SVD; imported lazily: it pulls in scipy)."""

    return absolute_orientation(P, Q)


def rigid_fit_batch(P: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`rigid_fit` of the points P (m, 3) to each set Q (n, m, 3) at once: R (n, 3, 3), t (n, 3) with Q_j ~ R_j P + t_j."""
    cP, cQ = P.mean(axis=0), Q.mean(axis=1)
    U, _, Vt = np.linalg.svd(np.swapaxes(Q - cQ[:, None], 1, 2) @ (P - cP))
    D = np.ones((len(Q), 3))
    D[:, 2] = np.sign(np.linalg.det(U @ Vt))
    R = (U * D[:, None, :]) @ Vt
    return R, cQ - R @ cP


def camera_to_base_from_design(p_CA: np.ndarray, p_WA_design: np.ndarray) -> Pose:
    """X_CW with W the frame in which the estimated A_i best fit the nominal design (the gauge of W)."""
    return rigid_fit(p_WA_design, p_CA)


def _initial_bundle(edges, q, p_CA, visible=None, batched=True):
    """Start of the bundle from the linear A_i: B_ij = A_i + q_ij u_ij (eq. 17), E = C at config 0.

    With hidden legs (visible (n, 6)): B_i from config 0 where seen, else carried from the first
    configuration seeing leg i and three known points; a pose from its seen known points (>= 3),
    else the previous configuration's (Gray order: one leg moved).
    """
    if visible is None:
        u = direction_from_edges(edges[..., 0, :], edges[..., 1, :])
        p_CB = p_CA[None] + q[..., None] * u
        B = p_CB[0]
        if batched:
            R, t = rigid_fit_batch(B, p_CB)
        else:
            poses = [rigid_fit(B, p_CB[j]) for j in range(len(q))]
            R, t = np.stack([X.R for X in poses]), np.stack([X.p for X in poses])
    else:
        B, poses = _initial_bundle_partial(edges, q, p_CA, visible)
        R = np.stack([X.R for X in poses])
        t = np.stack([X.p for X in poses])
    R[0], t[0] = np.eye(3), np.zeros(3)
    return np.concatenate([p_CA.ravel(), B.ravel(), np.zeros(6)]), R, t


def _initial_bundle_partial(edges, q, p_CA, visible):
    """B (6, 3) in E = C at config 0 and initial poses X_CE_j (list of Pose) from the seen legs only."""
    u = direction_from_edges(edges[..., 0, :], edges[..., 1, :])
    p_CB = p_CA[None] + q[..., None] * np.where(visible[..., None], u, 0.0)
    B = np.zeros((6, 3))
    known = visible[0].copy()
    B[known] = p_CB[0, known]
    for j in range(1, len(q)):  # carry the B_i hidden at config 0 through configurations seeing them
        common = visible[j] & known
        new = visible[j] & ~known
        if new.any() and common.sum() >= 3:
            X = rigid_fit(B[common], p_CB[j, common])
            B[new] = X.inverse().apply(p_CB[j, new])
            known |= new
    if not known.all():
        raise CalibrationError(f"cannot start the bundle: legs {np.flatnonzero(~known).tolist()} never seen "
                               "beside three legs of known platform points")
    poses = [Pose(np.eye(3), np.zeros(3))]
    for j in range(1, len(q)):
        seen = visible[j]
        poses.append(rigid_fit(B[seen], p_CB[j, seen]) if seen.sum() >= 3 else poses[-1])
    return B, poses


IMPLEMENTATIONS = ("fast", "reference")


def _is_fast(implementation: str) -> bool:
    if implementation not in IMPLEMENTATIONS:
        raise CalibrationError(f"unknown bundle implementation {implementation!r} (known: {', '.join(IMPLEMENTATIONS)})")
    return implementation == "fast"


def estimate_refined(edges: np.ndarray, q: np.ndarray, radius: float, amplitude_rad: float,
                     initial: CalibrationEstimate | None = None, p_WA_design: np.ndarray | None = None,
                     max_iterations: int = 50, visible: np.ndarray | None = None,
                     implementation: str = "fast") -> CalibrationEstimate:
    """Maximum-likelihood bundle adjustment (see the module docstring), started from eq. (39).

    implementation "fast" (analytic sparse Jacobian, `_BundleModel.normal_blocks`) or "reference" (the
    estimator before issue 16: central-difference Jacobian, 96 residual evaluations each; einsum reductions).
    Both run the same Levenberg-Marquardt iterations from the same start.

    edges (n, 6, 2, 3), q (n, 6) encoder lengths, visible (n, 6) seen legs (None: all): edge
    residuals only for the seen legs, the six encoder lengths and a platform pose for every
    configuration (gauge: E = C at configuration 0). The covariance is (J^T J)^-1 of the weighted
    problem scaled by the a-posteriori variance factor.
    """
    mask = partial_mask(visible)
    initial = initial or estimate_linear(edges, radius, mask)
    sigma = max(noise_sigma(amplitude_rad), 1e-9)
    model = _BundleModel(edges, q, radius, sigma, visible=mask)
    x, R, t = _initial_bundle(edges, q, initial.p_CA, mask, batched=implementation == "fast")
    fixed = np.zeros(len(q), dtype=bool)
    fixed[0] = True
    x, R, t, cost, iterations, S = _levenberg_marquardt(model, x, R, t, fixed, max_iterations, fast=_is_fast(implementation))
    n_res = edges.shape[0] * 30 if mask is None else 4 * int(mask.sum()) + 6 * edges.shape[0]
    dof = n_res - (model.n_global + model.n_local * (len(q) - 1))
    factor = cost / dof
    A, B, dq = model.unpack(x)
    extra = {"p_EB_gauge_config0": B, "joint_offsets": dq, "iterations": iterations,
             "variance_factor": factor, "initial_p_CA": initial.p_CA}
    if p_WA_design is not None:
        X_CW = camera_to_base_from_design(A, p_WA_design)
        extra["X_CW"] = {"R": X_CW.R, "p": X_CW.p}
    return CalibrationEstimate("refined", A.copy(), _global_covariance(S) * factor, extra)


def estimate_refined_reference(edges, q, radius, amplitude_rad, **kwargs) -> CalibrationEstimate:
    """The refined estimator with central-difference Jacobians (as before issue 16), for comparisons."""
    return estimate_refined(edges, q, radius, amplitude_rad, implementation="reference", **kwargs)


def estimate(method: str, edges, q, radius, amplitude_rad, p_WA_design=None, visible=None) -> CalibrationEstimate:
    if method == "linear":
        return estimate_linear(edges, radius, visible)
    if method == "refined":
        return estimate_refined(edges, q, radius, amplitude_rad, p_WA_design=p_WA_design, visible=visible)
    raise CalibrationError(f"unknown calibration method {method!r} (known: {', '.join(METHODS)})")
