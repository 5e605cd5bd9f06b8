"""The constrained servo (models.constrained_servo): the classic law away from the limits, an independent
bounded least squares at the limits, limits kept over a run, a stop when blocked, the feed-forward term."""
import numpy as np
import pytest
from scipy.optimize import lsq_linear

from legvision.models.constrained_servo import (
    ConstrainedServoLaw,
    ServoLimits,
    servo_problem,
    singularity_measure_and_gradient,
)
from legvision.models.hexapod import forward_kinematics, inverse_kinematics
from legvision.models.leg_path import desired_directions_and_rates, path_from_offsets
from legvision.models.pose import Pose
from legvision.models.vision_kinematics import leg_errors, servo_twist
from tests.models.helpers import random_reachable_poses
from tests.models.test_vision_kinematics import camera_frame_state, legs_in_camera, moved

ALL = np.ones(6, dtype=bool)


def problem(cfg, X, goal, servoed=ALL, gain=1.0):
    _, q, u_C, p_CA = camera_frame_state(cfg, X)
    _, _, u_d, _ = camera_frame_state(cfg, goal)
    return servo_problem(u_C, u_d, q, p_CA, servoed, gain), q


def wide_limits(cfg, period=0.02):
    g = cfg.geometry
    return ServoLimits(g.stroke_min - 1.0, g.stroke_max + 1.0, 0.0, 100.0, period)


@pytest.mark.parametrize("solver", ["osqp", "clarabel"])
def test_qp_gives_the_classic_command_away_from_the_constraints(cfg, rng, solver):
    law = ConstrainedServoLaw(solver)
    for X, goal in zip(random_reachable_poses(cfg.geometry, rng, 4), random_reachable_poses(cfg.geometry, rng, 4)):
        (N_T, r, D), q = problem(cfg, X, goal)
        classic = servo_twist(N_T, r, 1.0)
        sol = law.solve(N_T, r, D, q, wide_limits(cfg))
        assert sol.active == 0 and not sol.blocked
        assert np.allclose(sol.tau_c, classic, atol=1e-7 * np.abs(classic).max())


@pytest.mark.parametrize("solver", ["osqp", "clarabel"])
def test_qp_at_the_limits_is_the_bounded_least_squares_in_leg_speeds(cfg, rng, solver):
    """D_inv is invertible: with q_dot = D_inv tau the QP is min ||N^T D_inv^-1 q_dot + r|| over a box (scipy's lsq_linear)."""
    g = cfg.geometry
    X, goal = random_reachable_poses(g, rng, 2)
    (N_T, r, D), q = problem(cfg, X, goal)
    classic_speed = np.abs(D @ servo_twist(N_T, r, 1.0))
    limits = ServoLimits(g.stroke_min, q.max() + 0.5 * 0.02 * classic_speed.max(), 0.0, 0.6 * classic_speed.max(), 0.02)
    low, high = limits.speed_bounds(q)
    expected = lsq_linear(N_T @ np.linalg.inv(D), -r, bounds=(low, high), tol=1e-12, method="bvls").x
    sol = ConstrainedServoLaw(solver).solve(N_T, r, D, q, limits)
    q_dot = D @ sol.tau_c
    assert sol.active > 0
    assert np.all(q_dot >= low - 1e-7) and np.all(q_dot <= high + 1e-7)
    assert np.allclose(q_dot, expected, atol=1e-6 * limits.max_speed)


def test_speed_bounds_hold_a_leg_inside_the_margin_without_pushing_it():
    """A leg already inside the margin band (the start at the stop) may stay, not go deeper: 0 is always admissible."""
    lim = ServoLimits(0.3, 0.5, 0.01, 0.1, 0.02)
    low, high = lim.speed_bounds(np.array([0.3, 0.305, 0.4, 0.495, 0.5, 0.491]))
    assert np.allclose(low, [0.0, 0.0, -0.1, -0.1, -0.1, -0.1])
    assert np.allclose(high, [0.1, 0.1, 0.1, 0.0, 0.0, 0.0])


def kinematic_run(cfg, start, goal, law, limits, gain=1.0, steps=300):
    """Ideal actuation: q <- q + T q_dot each period, the pose from forward kinematics."""
    g = cfg.geometry
    X_CW, p_CA = cfg.camera.X_CW, cfg.p_CA_true
    u_d = X_CW.rotate(inverse_kinematics(g, goal)[1])
    X, q = start, inverse_kinematics(g, start)[0]
    qs, blocked = [q], []
    for _ in range(steps):
        u_C = X_CW.rotate(inverse_kinematics(g, X)[1])
        N_T, r, D = servo_problem(u_C, u_d, q, p_CA, ALL, gain)
        sol = law.solve(N_T, r, D, q, limits)
        q = q + limits.period * (D @ sol.tau_c)
        X = forward_kinematics(g, q, seed=X).X_WE
        qs.append(q)
        blocked.append(sol.blocked)
    return np.array(qs), np.array(blocked), X


def test_a_run_pushing_against_the_stroke_band_never_leaves_it_and_stops_blocked(cfg):
    """A goal whose leg 0 lies inside the margin band: the QP holds every leg in the band, then stops (blocked)."""
    g = cfg.geometry
    start = g.home_pose()
    goal = cfg.goal_pose(start)  # inside the stroke: its longest leg is 0.471 m of 0.485 m
    q_goal = inverse_kinematics(g, goal)[0]
    margin = g.stroke_max - q_goal.max() + 0.004  # the longest goal leg 4 mm beyond the band
    limits = ServoLimits(g.stroke_min, g.stroke_max, margin, 0.08, 0.02)
    qs, blocked, X = kinematic_run(cfg, start, goal, ConstrainedServoLaw(), limits, steps=400)
    assert np.all(np.isfinite(qs))
    assert qs.max() <= g.stroke_max - margin + 1e-9 and qs.min() >= g.stroke_min - 1e-12
    assert np.all(np.abs(np.diff(qs, axis=0)) <= 0.08 * 0.02 + 1e-12)
    assert blocked[-20:].all()  # stopped, not oscillating
    assert np.allclose(qs[-1], qs[-20])
    assert np.linalg.norm(X.p - goal.p) > 1e-3


def test_singularity_gradient_is_the_derivative_along_the_platform_motion(cfg, rng):
    X, goal = random_reachable_poses(cfg.geometry, rng, 2)
    X_CE, q, u_C, p_CA = camera_frame_state(cfg, X)
    _, _, u_d, _ = camera_frame_state(cfg, goal)
    servoed = np.array([True, False, True, False, True, False])
    tau = rng.normal(size=6)
    for measure in ("N", "D_inv"):
        s, grad = singularity_measure_and_gradient(measure, u_C, u_d, q, p_CA, servoed)
        eps = 1e-6
        values = []
        for sign in (1, -1):
            qq, uu = legs_in_camera(cfg, moved(X_CE, tau, sign * eps))
            values.append(singularity_measure_and_gradient(measure, uu, u_d, qq, p_CA, servoed)[0])
        assert (values[0] - values[1]) / (2 * eps) == pytest.approx(grad @ tau, rel=1e-4, abs=1e-7)


def test_feed_forward_makes_the_error_decay_at_lambda_about_the_moving_target(cfg):
    """Kinematic loop on a timed geodesic: with u x du_d/dt in r, ||E|| ~ exp(-lambda t); without, it lags the target."""
    g = cfg.geometry
    X_CW, p_CA = cfg.camera.X_CW, cfg.p_CA_true
    start = g.home_pose() @ Pose(np.eye(3), [0.0, 0.0, 0.03])
    path = path_from_offsets(start, [[0.0, 0.0, 0.06, 8.0, 0.0, 0.0]], times=[6.0])
    lam, dt = 1.0, 2e-3
    t = np.arange(0.0, 4.0, dt)
    norms = {}
    for ff in (True, False):
        X = start @ Pose(np.eye(3), [0.004, 0.0, 0.0])  # 4 mm off the path's start
        q = inverse_kinematics(g, X)[0]
        out = []
        for tk in t:
            X_d, w, v = path.state(tk)
            u_d, u_d_rate = desired_directions_and_rates(g, cfg.camera, X_d, w, v)
            u_C = X_CW.rotate(inverse_kinematics(g, X)[1])
            out.append(np.linalg.norm(leg_errors(u_C, u_d)))
            N_T, r, D = servo_problem(u_C, u_d, q, p_CA, ALL, lam, u_d_rate if ff else None)
            q = q + dt * (D @ servo_twist(N_T, r, 1.0))
            X = forward_kinematics(g, q, seed=X).X_WE
        norms[ff] = np.array(out)
    fit = t < 3.0
    slope = np.polyfit(t[fit], np.log(norms[True][fit]), 1)[0]
    assert slope == pytest.approx(-lam, rel=0.03)
    assert norms[False][fit][-1] > 20 * norms[True][fit][-1]
