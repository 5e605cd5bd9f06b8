"""The batched kinematic loop (eq. 32 vectorized over runs) against the Drake systems' own functions and the Drake loop."""
import numpy as np
import pytest

from legvision.analysis import batched_loop as bl
from legvision.diagrams.closed_loop import fitted_log_slope, simulate_closed_loop
from legvision.models.config import load_config
from legvision.models.errors import ConfigError, KinematicsError
from legvision.models.gain import GainSchedule
from legvision.models.hexapod import forward_kinematics_batch, inverse_kinematics_batch
from legvision.models.noise import perturb_unit_vectors
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rpy
from legvision.systems.leg_servo_controller import servo_step


@pytest.fixture(scope="module")
def cfg():
    return load_config(None)


def test_noise_is_the_leg_cameras_stream(rng):
    """Two samples of three runs: each run draws what perturb_unit_vectors draws from a Generator of its seed."""
    edges = rng.normal(size=(3, 6, 2, 3))
    edges /= np.linalg.norm(edges, axis=-1, keepdims=True)
    amp = np.deg2rad(0.05)
    seeds = [3, 4, 10]
    rngs = [np.random.default_rng(s) for s in seeds]
    references = [np.random.default_rng(s) for s in seeds]
    for _ in range(2):
        got = bl._noisy(edges, amp, rngs)
        for r, ref in enumerate(references):
            np.testing.assert_allclose(got[r], perturb_unit_vectors(edges[r], amp, ref), rtol=0, atol=1e-15)
    assert np.abs(got - edges).max() > 1e-5


def test_servo_equals_the_controllers_servo_step(rng, cfg):
    g, cam = cfg.geometry, cfg.camera
    R = rotation_from_rpy(rng.uniform(-0.2, 0.2, size=(4, 3)))
    p = g.home_pose().p + rng.uniform(-0.03, 0.03, size=(4, 3)) + [0, 0, 0.05]
    q, u_W, _ = inverse_kinematics_batch(g, R, p)
    u = cam.X_CW.rotate(u_W)
    u_d = cam.X_CW.rotate(inverse_kinematics_batch(g, R[::-1], p[::-1])[1])
    A_hat = cam.X_CW.apply(g.p_WA) + 1e-3 * rng.normal(size=(4, 6, 3))
    servoed = np.ones((4, 6), bool)
    servoed[1, 4] = False  # one leg out of the servo
    servoed[2, 1:5] = False  # two legs only: safe stop
    for schedule in (GainSchedule(1.5), GainSchedule(adaptive=True)):
        q_dot, E, stop = bl._servo(u, u_d, q, A_hat, servoed, bl._gain_array(schedule))
        for r in range(4):
            want = servo_step(u[r], u_d[r], q[r], A_hat[r], servoed[r], schedule)
            np.testing.assert_allclose(q_dot[r], want.q_dot, rtol=1e-9, atol=1e-13)
            np.testing.assert_allclose(E[r], want.E, atol=1e-15)
            assert stop[r] == (want.status != 0.0)
    assert stop.tolist() == [False, False, True, False] and np.abs(q_dot[0]).max() > 1e-3


def test_forward_kinematics_batch_round_trip(rng, cfg):
    g = cfg.geometry
    R = rotation_from_rpy(rng.uniform(-0.2, 0.2, size=(5, 3)))
    p = g.home_pose().p + rng.uniform(-0.03, 0.03, size=(5, 3)) + [0, 0, 0.05]
    q = inverse_kinematics_batch(g, R, p)[0]
    seed_R = rotation_from_rpy(rng.uniform(-0.01, 0.01, size=(5, 3))) @ R
    R_fk, p_fk = forward_kinematics_batch(g, q, seed_R, p + 2e-3)
    np.testing.assert_allclose(R_fk, R, atol=1e-11)
    np.testing.assert_allclose(p_fk, p, atol=1e-11)
    with pytest.raises(KinematicsError):
        forward_kinematics_batch(g, q + 0.5, R, p, max_iterations=3)


def test_runs_are_independent_and_noise_free_error_decays_at_minus_two_lambda(cfg):
    c = cfg.with_overrides(["noise.amplitude_deg=0.05", "scenario.duration=1.0"])
    goal = Pose(c.goal_pose().R, c.goal_pose().p + [0.01, 0.0, 0.0])
    A_off = c.p_CA_true + 1e-3
    both = bl.simulate_batched_loop(c, [5, 6], p_CA_estimates=[c.p_CA_true, A_off], goals=[c.goal_pose(), goal])
    alone = bl.simulate_batched_loop(c, [6], p_CA_estimates=[A_off], goals=[goal])
    np.testing.assert_allclose(both.E_sq[1], alone.E_sq[0], rtol=1e-9)  # batched LAPACK calls: rounding only
    np.testing.assert_allclose(both.final_p_WE[1], alone.final_p_WE[0], atol=1e-12)
    assert np.abs(both.E_sq[0] / both.E_sq[1] - 1).max() > 1e-2
    clean = bl.simulate_batched_loop(cfg.with_overrides(["scenario.duration=2.0"]), [0])
    assert fitted_log_slope(clean.times, clean.E_sq[0]) == pytest.approx(-2.0 * cfg.controller.gain, rel=0.05)
    with pytest.raises(ConfigError):
        bl.simulate_batched_loop(cfg.with_overrides(["camera.rate_hz=30"]), [0])


def test_agrees_with_the_drake_loop_on_the_same_seed(cfg):
    """Same seed = same noise draws: E^T E sample by sample within 0.1 %, legs within 20 um, pose within 10 um (1 s)."""
    c = cfg.with_overrides(["noise.amplitude_deg=0.05", "scenario.duration=1.0", "noise.seed=9"])
    drake = simulate_closed_loop(c)
    batched = bl.simulate_batched_loop(c, [9])
    np.testing.assert_allclose(batched.E_sq[0], drake.E_sq, rtol=1e-3)
    np.testing.assert_allclose(batched.leg_lengths[0], drake.leg_lengths, atol=2e-5)
    assert np.linalg.norm(batched.final_p_WE[0] - drake.platform_poses[-1].p) < 1e-5  # the legs lag ~6 um while moving
    assert abs(batched.final_position_error_m()[0] - 1e-3 * drake.summary["final_position_error_mm"]) < 1e-5
    other = bl.simulate_batched_loop(c, [10])  # another seed: other draws, visibly
    assert np.abs(other.E_sq[0] / drake.E_sq - 1).max() > 1e-2
