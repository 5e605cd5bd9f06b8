"""Stability conditions eq. (33)-(36) and the loop linearization, checked independently."""
import json

import numpy as np
import pytest

from legvision.analysis import linearization as lin
from legvision.analysis import stability as st
from legvision.models.config import load_config
from tests.cli.helpers import assert_one_line_error, run
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec
from legvision.models.so3 import skew
from legvision.models.vision_kinematics import interaction_matrices_M, leg_errors
from tests.analysis.test_stability_conditions_independent import _fd_inverse_jacobian as fd_inverse_jacobian


@pytest.fixture(scope="module")
def cfg():
    return load_config()


@pytest.fixture(scope="module")
def sample(cfg):
    g, cam = cfg.geometry, cfg.camera
    R, p = st.sample_reachable_poses(g, st.default_box(g), 60, np.random.default_rng(3))
    return R, p, st.legs_in_camera(g, cam, R, p)


def goal_directions(cfg, shape):
    goal = cfg.goal_pose()
    return np.broadcast_to(st.legs_in_camera(cfg.geometry, cfg.camera, goal.R[None], goal.p[None]).u_C, shape)


def test_positivity_margin_is_the_minimum_of_the_quadratic_form():
    rng = np.random.default_rng(0)
    P = rng.normal(size=(6, 6)) + 2 * np.eye(6)
    m = st.positivity_margin(P)
    x = rng.normal(size=(5000, 6))
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    assert np.all(np.einsum("ni,ij,nj->n", x, P, x) >= m - 1e-12)
    # Known value: both eigenvalues are 1 but x^T P x = 1 - 5 < 0 at x = (1, -1)/sqrt 2.
    assert st.positivity_margin(np.array([[1.0, 10.0], [0.0, 1.0]])) == pytest.approx(-4.0)


def test_perfect_calibration_no_noise_all_conditions_hold(cfg, sample):
    _, _, true = sample
    u_d = goal_directions(cfg, true.u_C.shape)
    m = st.condition_margins(true, true.u_C, true.p_CA, true.q, u_d)
    for k in ("34", "35", "36"):
        np.testing.assert_allclose(m[k], 1.0, atol=1e-9)


def test_noisy_measurement_lowers_but_keeps_margins(cfg, sample):
    R, p, true = sample
    u_hat, visible = st.measured_directions(cfg.geometry, cfg.camera, R, p, np.deg2rad(0.1), np.random.default_rng(1))
    assert visible.all()
    angles = np.arccos(np.clip(np.sum(u_hat * true.u_C, axis=-1), -1, 1))
    # eq. (17) amplifies edge noise (edges nearly parallel, R/h ~ 1 deg apart): measured 3.48 deg at 0.1 deg; 2x margin
    assert np.deg2rad(1.0) < angles.max() < np.deg2rad(7.0)
    m = st.condition_margins(true, u_hat, true.p_CA, true.q, goal_directions(cfg, true.u_C.shape))
    assert 0.5 < np.min(m["36"]) < 1.0 - 1e-6


def test_eq33_predicts_the_derivative_of_E_prime(cfg):
    """dE'/dt = -lambda P34 E' (eq. 33) against a finite difference along the kinematic loop."""
    g, cam = cfg.geometry, cfg.camera
    goal = cfg.goal_pose()
    rng = np.random.default_rng(5)
    p_CA_hat = cam.X_CW.apply(g.p_WA) + 0.01 * st.perturbation_directions(rng, 1)[0]
    loop = lin.ServoLoop(g, cam, goal, p_CA_hat=p_CA_hat, gain=1.3)
    X = Pose(rotation_from_rotvec([2e-4, -1e-4, 3e-4]) @ goal.R, goal.p + [3e-4, -2e-4, 1e-4])
    u_d = st.legs_in_camera(g, cam, goal.R[None], goal.p[None]).u_C[0]

    def E_prime(X):
        t = st.legs_in_camera(g, cam, X.R[None], X.p[None])
        return -loop.leg_velocity_command(X) / loop.gain, t

    def moved(X, dt):
        v = loop.platform_velocity(X)
        return Pose(rotation_from_rotvec(v[3:] * dt) @ X.R, X.p + v[:3] * dt)

    e0, t0 = E_prime(X)
    dt = 1e-5
    d_num = (E_prime(moved(X, dt))[0] - E_prime(moved(X, -dt))[0]) / (2 * dt)
    P34 = st.condition_matrices(t0, t0.u_C, p_CA_hat[None], t0.q, u_d[None])["34"][0]
    np.testing.assert_allclose(d_num, -loop.gain * P34 @ e0, rtol=2e-2, atol=1e-3 * np.abs(e0).max())
    assert np.abs(leg_errors(t0.u_C[0], u_d)).max() > 1e-5  # away from the goal: the check is not trivial


@pytest.mark.parametrize("gain, legs", [(1.0, (0, 1, 2, 3, 4, 5)), (2.5, (0, 2, 4))])
def test_linearized_loop_has_rate_minus_lambda(cfg, gain, legs):
    loop = lin.ServoLoop(cfg.geometry, cfg.camera, cfg.goal_pose(), gain=gain, legs=legs)
    ev = lin.continuous_eigenvalues(loop)
    assert len(ev) == 6
    np.testing.assert_allclose(ev, -gain, rtol=1e-3)  # well inside the required 1 %
    T = 0.02
    _, rates = lin.sampled_eigenvalues(loop, T)
    np.testing.assert_allclose(rates.real, np.log(1 - gain * T) / T, rtol=1e-4)
    assert abs(rates.real.mean() + gain) > 0.9 * 0.5 * gain**2 * T  # the sampled rate is NOT -lambda


def test_linearized_eigenvalues_are_minus_lambda_times_those_of_P34(cfg):
    g, cam, goal = cfg.geometry, cfg.camera, cfg.goal_pose()
    rng = np.random.default_rng(7)
    for r in (0.01, 0.05):
        p_CA_hat = cam.X_CW.apply(g.p_WA) + r * st.perturbation_directions(rng, 1)[0]
        loop = lin.ServoLoop(g, cam, goal, p_CA_hat=p_CA_hat, gain=1.0)
        ev = lin.continuous_eigenvalues(loop)
        t = st.legs_in_camera(g, cam, goal.R[None], goal.p[None])
        P34 = st.condition_matrices(t, t.u_C, p_CA_hat[None], t.q, t.u_C)["34"][0]
        expected = -np.linalg.eigvals(P34)
        key = lambda z: (round(z.real, 5), round(z.imag, 5))  # noqa: E731
        np.testing.assert_allclose(sorted(ev, key=key), sorted(expected, key=key), atol=1e-5)
        assert np.max(np.abs(ev + 1.0)) > 1e-3  # the calibration error does move the rates
        # A positive margin bounds the real parts: Re(eig(P)) >= smallest eig of the symmetric part.
        assert np.max(ev.real) <= -st.positivity_margin(P34) + 1e-9


def test_robustness_radius_brackets_the_failure(cfg, sample):
    _, _, true = sample
    u_d = goal_directions(cfg, true.u_C.shape)
    dirs = st.perturbation_directions(np.random.default_rng(2), 4)
    r, radii, curve = st.robustness_radius(true, true.u_C, true.q, u_d, dirs, tolerance=1e-4)
    assert 0 < r < radii[-1]
    assert curve[0] == pytest.approx(1.0)

    def worst_independent(radius):
        """min over poses and direction sets of the (35) and (36) margins, built without analysis.stability:
        D from finite differences of the leg lengths, N^T from eq. (27) and (29) leg by leg."""
        worst = np.inf
        for k in range(len(true.q)):
            B_C = true.p_CA[k] + true.q[k][:, None] * true.u_C[k]
            D = fd_inverse_jacobian(true.p_CA[k], B_C)
            for d in dirs:
                A_hat = true.p_CA[k] + radius * d
                D_hat = fd_inverse_jacobian(A_hat, A_hat + true.q[k][:, None] * true.u_C[k])
                N_T = np.vstack([-skew(u_d[k, i]) @ interaction_matrices_M(true.u_C[k, i], true.p_CA[k, i], true.q[k, i])
                                 for i in range(6)])
                N_T_hat = np.vstack([-skew(u_d[k, i]) @ interaction_matrices_M(true.u_C[k, i], A_hat[i], true.q[k, i])
                                     for i in range(6)])
                for P in (D_hat @ np.linalg.inv(D), np.linalg.pinv(N_T_hat) @ N_T):
                    worst = min(worst, np.linalg.eigvalsh(0.5 * (P + P.T))[0])
        return worst

    assert worst_independent(r - 1e-3) > 0 > worst_independent(r + 1e-3)


def test_kinematic_loop_converges_to_the_goal(cfg):
    goal = cfg.goal_pose()
    loop = lin.ServoLoop(cfg.geometry, cfg.camera, goal, gain=2.0)
    poses = lin.simulate(loop, cfg.geometry.home_pose(), 0.02, 3.0)
    e0 = np.linalg.norm(poses[0].p - goal.p)
    e1 = np.linalg.norm(poses[-1].p - goal.p)
    assert e1 < 0.05 * e0  # exp(-2 * 3) ~ 0.0025 ideally


def test_drake_loop_slow_rates_match_the_sampled_kinematic_prediction(cfg):
    """Perfect calibration: the six slow rates of the Drake loop are ln(1 - lambda T)/T, not -lambda."""
    d = lin.drake_loop_linearization(cfg, settle_periods=2, window_periods=3)
    gain, T = float(cfg.controller.gain), d.period
    ideal = np.log(1 - gain * T) / T
    assert d.rates.shape == (6,) and np.abs(d.rates.imag).max() < 1e-3
    np.testing.assert_allclose(d.rates.real, ideal, rtol=2e-3)  # measured: 1.1e-4
    assert np.all(np.abs(d.rates.real + gain) > 0.5 * 0.5 * gain**2 * T)  # resolves the sampling shift from -lambda
    np.testing.assert_allclose(np.sort(np.abs(d.z) ** d.window_periods), np.sort(np.abs(np.linalg.eigvals(d.Phi_k))), rtol=1e-9)


def test_drake_loop_rates_with_calibration_error_follow_the_kinematic_loop(cfg):
    g, cam, goal = cfg.geometry, cfg.camera, cfg.goal_pose()
    p_CA_hat = cam.X_CW.apply(g.p_WA) + 0.04 * st.perturbation_directions(np.random.default_rng(0), 1)[0]
    d = lin.drake_loop_linearization(cfg, p_CA_hat, settle_periods=2, window_periods=3)
    _, kinematic = lin.sampled_eigenvalues(lin.ServoLoop(g, cam, goal, p_CA_hat=p_CA_hat), d.period)
    assert lin.matched_difference(d.rates, kinematic) < 2e-3  # measured ~1e-4
    assert d.rates[0].real > -0.95 and np.abs(d.rates.imag).max() > 0.05  # the error does slow and rotate modes
    # One diagram serves both estimates: the estimate is a parameter of each run's context.
    loop = lin.drake_linearization_loop(cfg)
    perfect = lin.drake_loop_linearization(cfg, settle_periods=2, window_periods=3, loop=loop)
    again = lin.drake_loop_linearization(cfg, p_CA_hat, settle_periods=2, window_periods=3, loop=loop)
    np.testing.assert_array_equal(again.Phi_k, d.Phi_k)
    assert lin.matched_difference(perfect.rates, d.rates) > 0.05


def test_matched_difference_pairs_nearest_eigenvalues():
    a = np.array([1.0, 2.0 + 1j, 2.0 - 1j])
    assert lin.matched_difference(a, np.array([2.0 - 1.1j, 1.05, 2.0 + 1j])) == pytest.approx(0.1)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--calib-error-mm", "nan"], "--calib-error-mm must be a non-negative number"),
        (["--noise-deg", "-1"], "--noise-deg must be a non-negative number"),
        (["--samples", "0"], "--samples and --directions must be at least 1"),
        (["--drake-window-periods", "0"], "--drake-window-periods must be at least 1"),
        (["--z", "1.0", "2.0"], "no pose with all legs within the stroke"),
    ],
)
def test_cli_bad_input_one_line_exit_2(tmp_path, capsys, args, message):
    assert_one_line_error("stability", args, message, tmp_path, capsys)


def test_cli_small_run_writes_json_and_figures(tmp_path, capsys):
    conf = tmp_path / "c.toml"
    conf.write_text("[scenario]\nduration = 0.5\n")
    out = tmp_path / "o"
    code, stdout, _ = run(["stability", "--config", str(conf), "--samples", "15", "--directions", "2",
                           "--calib-error-mm", "3", "--noise-deg", "0.05", "--json", "--out", str(out)], capsys)
    assert code == 0
    data = json.loads((out / "stability.json").read_text())
    assert json.loads(stdout) == data
    for key in ("condition_35_min_margin", "condition_36_min_margin", "fraction_of_workspace_stable",
                "robustness_radius_mm", "linearized_eigenvalues"):
        assert key in data
    assert 0 < data["condition_35_min_margin"] < 1 and data["fraction_of_workspace_stable"] == 1.0
    np.testing.assert_allclose(np.array(data["linearized_eigenvalues_perfect_calibration"])[:, 0], -1.0, rtol=1e-3)
    drake = np.array(data["linearized_eigenvalues_drake_perfect_calibration"])
    np.testing.assert_allclose(drake[:, 0], data["linearized_drake"]["ideal_sampled_rate"], rtol=2e-3)
    # The reported relative distance from the ideal rate, recomputed from the reported (real, imaginary) pairs.
    ideal = data["linearized_drake"]["ideal_sampled_rate"]
    assert data["linearized_drake"]["max_relative_difference_from_ideal_sampled_perfect_calibration"] == pytest.approx(
        np.max(np.hypot(drake[:, 0] - ideal, drake[:, 1])) / abs(ideal), rel=1e-9, abs=1e-15)
    assert len(data["linearized_eigenvalues_drake"]) == 6
    assert data["linearized_drake"]["max_abs_difference_from_kinematic_sampled"] < 2e-3
    for f in data["figures"]:
        assert (out / f).stat().st_size > 1000


def test_cli_trajectory_margins_on_the_drake_loop(tmp_path, capsys):
    conf = tmp_path / "c.toml"
    conf.write_text("[scenario]\nduration = 0.4\n")
    out = tmp_path / "o"
    code, _, _ = run(["stability", "--config", str(conf), "--drake", "--samples", "5", "--directions", "1",
                      "--calib-error-mm", "5", "--out", str(out)], capsys)
    assert code == 0
    t = json.loads((out / "stability.json").read_text())["trajectory"]
    assert t["source"].startswith("drake")
    assert 0 < t["min_margin_35"] < 1 and 0 < t["min_margin_36"] < 1
    assert t["drake_summary"]["p_CA_estimate_error_max_mm"] == pytest.approx(5.0)


def test_first_crossing_interpolates_the_first_zero():
    x = np.array([0.0, 1.0, 2.0, 3.0])
    assert st.first_crossing(x, np.array([-2.0, -1.0, 1.0, -1.0])) == pytest.approx(1.5)
    assert st.first_crossing(x, np.array([-1.0, -1.0, -1.0, -1.0])) is None
    assert st.first_crossing(x, np.array([0.5, -1.0, 1.0, 1.0])) == 0.0
    assert st.first_crossing(x, np.array([-1.0, np.inf, 1.0, 1.0])) == 1.0  # singular estimate: the grid point


def test_controller_leg_lengths_are_the_joints_or_q_med(cfg):
    g, cam, goal = cfg.geometry, cfg.camera, cfg.goal_pose()
    legs = st.legs_in_camera(g, cam, goal.R[None], goal.p[None])
    np.testing.assert_array_equal(st.controller_leg_lengths(legs, g, True), legs.q)
    np.testing.assert_array_equal(st.controller_leg_lengths(legs, g, False), np.full((1, 6), g.q_median))


def test_slowest_rate_curve_starts_at_minus_lambda_and_grows_with_the_error(cfg):
    g, cam, goal = cfg.geometry, cfg.camera, cfg.goal_pose()
    directions = st.perturbation_directions(np.random.default_rng(1), 3)
    curve = lin.slowest_rate_curve(g, cam, goal, cfg.p_CA_true, directions, np.array([0.0, 0.02, 0.06]), gain=1.5)
    assert curve[0] == pytest.approx(-1.5, abs=1e-6)  # perfect calibration: -lambda (six times)
    worst = max(float(lin.continuous_eigenvalues(lin.ServoLoop(g, cam, goal, p_CA_hat=cfg.p_CA_true + 0.06 * d,
                                                               gain=1.5)).real.max()) for d in directions)
    assert curve[2] == pytest.approx(worst) and curve[2] > curve[0]


def test_drake_rate_curve_at_zero_error_is_the_perfect_linearization(cfg):
    direction = st.perturbation_directions(np.random.default_rng(0), 1)[0]
    loop = lin.drake_linearization_loop(cfg)
    curve = lin.drake_rate_curve(cfg, direction, np.array([0.0, 0.04]), 2, 3, loop)
    perfect = lin.drake_loop_linearization(cfg, settle_periods=2, window_periods=3, loop=loop)
    moved = lin.drake_loop_linearization(cfg, cfg.p_CA_true + 0.04 * direction, settle_periods=2, window_periods=3)
    assert curve["drake_slowest_rate"] == [float(perfect.rates[0].real), float(moved.rates[0].real)]
    T = 1.0 / cfg.camera_settings.rate_hz
    ideal = np.log(1 - cfg.controller.gain * T) / T
    assert curve["kinematic_sampled_slowest_rate"][0] == pytest.approx(ideal, rel=1e-5)  # central differences: ~1e-6
    assert curve["rate_bound_from_goal_margin_34"][0] == pytest.approx(-cfg.controller.gain)  # P34 = I at zero error
