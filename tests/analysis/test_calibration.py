"""Estimators of ^cA_i (eq. 37-39 and the bundle adjustment) and their Cramer-Rao bounds."""
import numpy as np
import pytest

from legvision.analysis import calibration as cal
from legvision.models.errors import CalibrationError
from legvision.models.hexapod import inverse_kinematics
from legvision.models.measurement import measure_leg_edges
from legvision.models.noise import perturb_unit_vectors
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec


@pytest.fixture(scope="module")
def problem(cfg):
    return cal.extremal_configurations(cfg.geometry, cfg.camera)


def test_extremal_configurations_are_the_64_stroke_corners_in_gray_order(problem, cfg):
    g = cfg.geometry
    assert problem.n == 64 and not problem.skipped
    labels = [int(lab[::-1], 2) for lab in problem.labels]
    assert sorted(labels) == list(range(64))
    for a, b in zip(problem.labels, problem.labels[1:]):  # one leg moves at a time
        assert sum(x != y for x, y in zip(a, b)) == 1
    for X, lab in zip(problem.X_WE, problem.labels):
        q, _ = inverse_kinematics(g, X)
        expected = np.where(np.array(list(lab)) == "1", g.stroke_max, g.stroke_min)
        np.testing.assert_allclose(q, expected, atol=1e-10)
        assert X.p[2] > 0


def test_kinematic_edges_equal_sequential_measurements(problem, cfg):
    amp = np.deg2rad(0.05)
    batch = cal.kinematic_edges(problem, amp, np.random.default_rng(7))
    rng = np.random.default_rng(7)
    seq = np.stack([measure_leg_edges(cfg.geometry, cfg.camera, X, amp, rng).edges for X in problem.X_WE])
    np.testing.assert_allclose(batch, seq, rtol=0, atol=1e-15)
    assert np.abs(batch - problem.exact_edges).max() > 1e-5


def test_noise_sigma_matches_the_noise_model_second_moment(rng):
    amp = np.deg2rad(0.1)
    v = np.tile([0.0, 0.6, 0.8], (40000, 1))
    d = perturb_unit_vectors(v, amp, rng) - v
    T = cal.tangent_basis(v[0])
    comps = d @ T
    np.testing.assert_allclose(comps.std(axis=0), cal.noise_sigma(amp), rtol=0.02)


@pytest.mark.parametrize("method", ["linear", "refined"])
def test_noise_free_recovers_attachment_points(problem, cfg, method):
    est = cal.estimate(method, problem.exact_edges, problem.q, cfg.geometry.leg_radius, 0.0, cfg.geometry.p_WA)
    assert np.abs(est.p_CA - problem.p_CA_true).max() < 1e-9
    if method == "refined":
        assert np.abs(est.extra["joint_offsets"]).max() < 1e-9
        X_CW = est.extra["X_CW"]
        np.testing.assert_allclose(X_CW["R"], cfg.camera.X_CW.R, atol=1e-9)
        np.testing.assert_allclose(X_CW["p"], cfg.camera.X_CW.p, atol=1e-9)


def test_linear_finds_joint_offset_independent_points_and_refined_finds_offsets(problem, cfg):
    g = cfg.geometry
    offsets = np.array([0.002, -0.001, 0.0, 0.003, -0.002, 0.001])
    est = cal.estimate_refined(problem.exact_edges, problem.q - offsets, g.leg_radius, 0.0)
    np.testing.assert_allclose(est.extra["joint_offsets"], offsets, atol=1e-9)
    assert np.abs(est.p_CA - problem.p_CA_true).max() < 1e-9


def test_rigid_fit_round_trip(rng):
    P = rng.normal(size=(6, 3))
    X = Pose(rotation_from_rotvec(rng.normal(size=3)), rng.normal(size=3))
    Y = cal.rigid_fit(P, X.apply(P))
    np.testing.assert_allclose(Y.R, X.R, atol=1e-12)
    np.testing.assert_allclose(Y.p, X.p, atol=1e-12)


def test_bundle_gauge_is_exactly_the_platform_frame(problem, cfg):
    """Without X_CE_0 fixed the information matrix has a 6-dimensional null space; with it, none."""
    g = cfg.geometry
    model = cal._BundleModel(problem.exact_edges, problem.q, g.leg_radius, 1e-3, encoder_std=1e-3)
    X_CE = [cfg.camera.X_CW @ X for X in problem.X_WE]
    rel = [X @ X_CE[0].inverse() for X in X_CE]
    R, t = np.stack([X.R for X in rel]), np.stack([X.p for X in rel])
    x = np.concatenate([problem.p_CA_true.ravel(), X_CE[0].apply(g.p_EB).ravel(), np.zeros(6)])
    np.testing.assert_allclose(model.residual(x, R, t)[:, :24], 0.0, atol=1e-12)
    J_g, J_l = cal._jacobians(model, x, R, t)
    n = problem.n
    J = np.zeros((n * 30, 42 + 6 * n))
    for j in range(n):
        J[30 * j:30 * j + 30, :42] = J_g[j]
        J[30 * j:30 * j + 30, 42 + 6 * j:48 + 6 * j] = J_l[j]
    s = np.linalg.svd(J, compute_uv=False)
    assert np.sum(s < 1e-6 * s[0]) == 6
    s_fixed = np.linalg.svd(np.delete(J, np.s_[42:48], axis=1), compute_uv=False)
    assert s_fixed[-1] > 1e-6 * s_fixed[0]


def test_bundle_jacobian_matches_a_first_order_step(problem, cfg):
    """The central-difference Jacobian predicts the residual change of a small random step."""
    g = cfg.geometry
    rng = np.random.default_rng(3)
    edges = cal.kinematic_edges(problem, np.deg2rad(0.05), rng)
    model = cal._BundleModel(edges, problem.q, g.leg_radius, 1e-3)
    x, R, t = cal._initial_bundle(edges, problem.q, cal.estimate_linear(edges, g.leg_radius).p_CA)
    J_g, J_l = cal._jacobians(model, x, R, t)
    dx, dl = 1e-6 * rng.normal(size=42), 1e-6 * rng.normal(size=(problem.n, 6))
    predicted = model.residual(x, R, t) + J_g @ dx + np.einsum("nma,na->nm", J_l, dl)
    actual = model.residual(x + dx, *model.move_local(R, t, dl))
    assert np.abs(actual - predicted).max() < 1e-4 * np.abs(actual - model.residual(x, R, t)).max()


def _monte_carlo(problem, cfg, method, deg, reps):
    """Errors (reps, 6, 3) and reported covariances (reps, 6, 3, 3) of `reps` estimates."""
    amp = np.deg2rad(deg)
    err, cov = [], []
    for r in range(reps):
        edges = cal.kinematic_edges(problem, amp, np.random.default_rng([11, r]))
        est = cal.estimate(method, edges, problem.q, cfg.geometry.leg_radius, amp)
        err.append(est.p_CA - problem.p_CA_true)
        cov.append(est.p_CA_cov)
    return np.array(err), np.array(cov)


def test_linear_rms_error_is_near_its_crlb_and_below_paper_order(problem, cfg):
    err, cov = _monte_carlo(problem, cfg, "linear", 0.05, 40)
    rms = np.sqrt(np.mean(np.sum(err**2, axis=-1)))
    bound = cal.crlb_linear(problem, np.deg2rad(0.05))
    assert 0.8 * cal.rms_point_error_bound(bound) < rms < 1.2 * cal.rms_point_error_bound(bound)
    assert np.median(np.linalg.norm(err, axis=-1)) < 1.5e-3
    # the per-point uncertainty it reports (from its residuals alone) is the bound's
    np.testing.assert_allclose(np.trace(cov.mean(axis=0), axis1=1, axis2=2), np.trace(bound, axis1=1, axis2=2), rtol=0.1)


def test_refined_beats_linear_and_is_near_its_crlb(problem, cfg):
    err_r, cov_r = _monte_carlo(problem, cfg, "refined", 0.1, 6)
    err_l, _ = _monte_carlo(problem, cfg, "linear", 0.1, 6)
    med_r = np.median(np.linalg.norm(err_r, axis=-1))
    med_l = np.median(np.linalg.norm(err_l, axis=-1))
    assert med_r < 0.5 * med_l
    rms = np.sqrt(np.mean(np.sum(err_r**2, axis=-1)))
    bound = cal.crlb_refined(problem, np.deg2rad(0.1))
    assert 0.75 * cal.rms_point_error_bound(bound) < rms < 1.3 * cal.rms_point_error_bound(bound)
    np.testing.assert_allclose(np.trace(cov_r.mean(axis=0), axis1=1, axis2=2), np.trace(bound, axis1=1, axis2=2), rtol=0.15)


def test_crlb_scales_with_the_noise_amplitude(problem):
    a = cal.crlb_refined(problem, np.deg2rad(0.05))
    b = cal.crlb_refined(problem, np.deg2rad(0.1))
    # exact for the edges; the encoder weight (1 um) is fixed, so only nearly 4x
    np.testing.assert_allclose(np.trace(b, axis1=1, axis2=2), 4 * np.trace(a, axis1=1, axis2=2), rtol=1e-3)


def test_linear_covariance_matches_analytic_ols_formula(problem, cfg):
    """Independent check of crlb_linear: for eq. (39) with isotropic edge noise the OLS covariance is
    sigma^2 (|A|^2 - R^2)(H^T H)^-1 per leg, which the free-direction model's bound must equal to first order."""
    g = cfg.geometry
    sigma = cal.noise_sigma(np.deg2rad(0.05))
    bound = cal.crlb_linear(problem, np.deg2rad(0.05))
    A = problem.p_CA_true
    for i in range(6):
        H = problem.exact_edges[:, i].reshape(-1, 3)
        ols = sigma**2 * (A[i] @ A[i] - g.leg_radius**2) * np.linalg.inv(H.T @ H)
        np.testing.assert_allclose(np.trace(bound[i]), np.trace(ols), rtol=0.05)


def _perturbed_bundle(problem, cfg, visible=None, seed=5):
    """A noisy data set, its bundle model and a point near (not at) the optimum."""
    g = cfg.geometry
    rng = np.random.default_rng(seed)
    edges = cal.kinematic_edges(problem, np.deg2rad(0.1), rng)
    model = cal._BundleModel(edges, problem.q, g.leg_radius, 1e-3, visible=visible)
    x, R, t = cal._initial_bundle(edges, problem.q, cal.estimate_linear(edges, g.leg_radius).p_CA)
    R, t = model.move_local(R, t, 1e-3 * rng.normal(size=(problem.n, 6)))
    return edges, model, x + 1e-3 * rng.normal(size=42), R, t


@pytest.mark.parametrize("hide", [False, True])
def test_analytic_bundle_jacobian_equals_central_differences(problem, cfg, hide):
    visible = None
    if hide:
        visible = np.ones((problem.n, 6), bool)
        visible[::3, 2] = visible[1::5, 4] = False
    _, model, x, R, t = _perturbed_bundle(problem, cfg, visible)
    J_g, J_l = model.jacobians(x, R, t)
    D_g, D_l = cal._jacobians(model, x, R, t)
    # central differences with eps = 1e-7 agree to ~1e-9 of the largest entry (the 1e6 encoder weight)
    np.testing.assert_allclose(J_g, D_g, rtol=0, atol=1e-7 * np.abs(D_g).max())
    np.testing.assert_allclose(J_l, D_l, rtol=0, atol=1e-7 * np.abs(D_l).max())
    edge_rows = np.s_[:, :24]  # the edge rows alone, on their own scale (1/sigma = 1e3)
    np.testing.assert_allclose(J_g[edge_rows], D_g[edge_rows], rtol=0, atol=1e-6 * np.abs(D_g[edge_rows]).max())
    np.testing.assert_allclose(J_l[edge_rows], D_l[edge_rows], rtol=0, atol=1e-6 * np.abs(D_l[edge_rows]).max())


def test_sparse_normal_blocks_equal_the_dense_products(problem, cfg):
    _, model, x, R, t = _perturbed_bundle(problem, cfg)
    r = model.residual(x, R, t)
    fixed = np.zeros(problem.n, bool)
    fixed[0] = True
    dense = cal._normal_blocks(*model.jacobians(x, R, t), r, fixed)
    for got, want in zip(model.normal_blocks(x, R, t, r, fixed), dense):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


def test_rigid_fit_batch_equals_rigid_fit(rng):
    P = rng.normal(size=(6, 3))
    Q = np.stack([Pose(rotation_from_rotvec(rng.normal(size=3)), rng.normal(size=3)).apply(P) + 1e-3 * rng.normal(size=(6, 3))
                  for _ in range(4)])
    R, t = cal.rigid_fit_batch(P, Q)
    for j in range(4):
        X = cal.rigid_fit(P, Q[j])
        np.testing.assert_allclose(R[j], X.R, atol=1e-14)
        np.testing.assert_allclose(t[j], X.p, atol=1e-14)


def test_fast_refined_estimator_equals_the_reference(problem, cfg):
    """Analytic sparse Jacobian vs the central-difference reference: the same optimum, covariance and iterations."""
    g = cfg.geometry
    amp = np.deg2rad(0.1)
    for seed in (1, 2):
        edges = cal.kinematic_edges(problem, amp, np.random.default_rng([21, seed]))
        fast = cal.estimate_refined(edges, problem.q, g.leg_radius, amp, p_WA_design=g.p_WA)
        ref = cal.estimate_refined_reference(edges, problem.q, g.leg_radius, amp, p_WA_design=g.p_WA)
        assert np.abs(fast.p_CA - ref.p_CA).max() < 1e-9  # m; the error itself is ~1e-4 m
        assert np.abs(ref.p_CA - problem.p_CA_true).max() > 1e-5
        np.testing.assert_allclose(fast.extra["joint_offsets"], ref.extra["joint_offsets"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(fast.p_CA_cov, ref.p_CA_cov, rtol=1e-6, atol=1e-6 * np.abs(ref.p_CA_cov).max())
        assert fast.extra["iterations"] == ref.extra["iterations"]
    np.testing.assert_allclose(cal.crlb_refined(problem, amp), cal.crlb_refined(problem, amp, implementation="reference"),
                               rtol=1e-6, atol=1e-7 * np.abs(cal.crlb_refined(problem, amp)).max())
    with pytest.raises(CalibrationError):
        cal.estimate_refined(edges, problem.q, g.leg_radius, amp, implementation="quick")
