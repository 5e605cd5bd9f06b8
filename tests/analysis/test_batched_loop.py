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


def test_no_perturbation_is_the_unperturbed_loop_and_a_zero_offset_changes_nothing(cfg):
    c = cfg.with_overrides(["noise.amplitude_deg=0.05", "scenario.duration=0.5"])
    plain = bl.simulate_batched_loop(c, [3, 4])
    zero = bl.simulate_batched_loop(c, [3, 4], perturbation=bl.LoopPerturbation(encoder_offsets=(0.0,) * 6))
    np.testing.assert_array_equal(zero.leg_lengths, plain.leg_lengths)
    # The nominal camera passed as the real one: K^T K^-T = I, rounding only.
    same = bl.simulate_batched_loop(c, [3, 4], perturbation=bl.LoopPerturbation(camera=c.camera))
    np.testing.assert_allclose(same.leg_lengths, plain.leg_lengths, atol=1e-12)
    offset = bl.simulate_batched_loop(c, [3, 4], perturbation=bl.LoopPerturbation(encoder_offsets=(0.005,) * 6))
    assert np.abs(offset.leg_lengths - plain.leg_lengths).max() > 1e-6  # the offsets reach eq. (27)


def test_perceived_edges_through_other_intrinsics_and_a_distorted_lens(rng, cfg):
    """Other intrinsics: h_hat ~ K_nominal^T K_real^-T h (the image line read through the wrong K). A distorted lens:
    the line through the distorted edge points is OpenCV's total-least-squares fitLine of those points."""
    from dataclasses import replace

    import cv2

    from legvision.models.lens import Lens

    g, cam = cfg.geometry, cfg.camera
    q, u_W, p_WB = inverse_kinematics_batch(g, g.home_pose().R[None], g.home_pose().p[None])
    u_C, p_CA, p_CB = cam.X_CW.rotate(u_W), cam.X_CW.apply(g.p_WA)[None], cam.X_CW.apply(p_WB)
    edges, _ = bl._camera_edges(p_CA, u_C, g.leg_radius)
    real = replace(cam, fx=cam.fx * 1.02, fy=cam.fy * 1.02, cx=cam.cx + 5.0)
    got = bl.perceived_edges(edges, p_CA, p_CB, real, cam)
    want = edges @ np.linalg.inv(real.K) @ cam.K  # (K_nom^T K_real^-T h)^T
    want /= np.linalg.norm(want, axis=-1, keepdims=True)
    np.testing.assert_allclose(got, want, atol=1e-12)
    assert np.abs(got - edges).max() > 1e-4

    D = (-0.2, 0.0, 0.0, 0.0, 0.0)
    got = bl.perceived_edges(edges, p_CA, p_CB, cam, cam, D)
    lines = cam.line_to_pixels(edges)
    s = np.linspace(0.0, 1.0, bl.EDGE_SAMPLES)[:, None]
    for leg in (0, 3):
        for side in range(2):
            axis = cam.project(p_CA[0, leg] + s * (p_CB[0, leg] - p_CA[0, leg]))
            l = lines[0, leg, side]
            feet = axis - (axis @ l[:2] + l[2])[:, None] * l[:2]
            pts = Lens(cam.K, D).distort(feet).astype(np.float32)
            vx, vy, x0, y0 = cv2.fitLine(pts, cv2.DIST_L2, 0, 1e-9, 1e-9).ravel()
            normal = np.array([-vy, vx]) * np.sign(np.dot([-vy, vx], l[:2]))
            want = cam.line_from_pixels(np.array([normal[0], normal[1], -(normal[0] * x0 + normal[1] * y0)]))
            np.testing.assert_allclose(got[0, leg, side], want, atol=1e-5)
            assert np.abs(got[0, leg, side] - edges[0, leg, side]).max() > 1e-5


def test_a_camera_moved_after_calibration(cfg):
    """Leg directions do not depend on where the camera is, and ^cA_hat off by the camera's translation t moves the
    reference point of the controller's twist in N^T (B_i = A_i + q_i u_i) and in D_inv (A_i x u_i) alike: a translation
    after calibration leaves the legs' velocities, the path and the goal as they were. A rotation turns the directions the loop regulates, unless the goal is taught
    through the moved camera (its own image at the goal), which brings the loop back to the goal."""
    from dataclasses import replace

    from legvision.models.so3 import rotation_from_rotvec

    c = cfg.with_overrides(["scenario.duration=4", "controller.gain=5"])
    cam = c.camera
    shifted = replace(cam, X_WC=Pose(cam.X_WC.R, cam.X_WC.p + [0.02, -0.01, 0.015]))
    turned = replace(cam, X_WC=Pose(rotation_from_rotvec([np.deg2rad(0.5), 0.0, 0.0]) @ cam.X_WC.R, cam.X_WC.p))
    runs = {name: bl.simulate_batched_loop(c, [0], perturbation=p) for name, p in (
        ("plain", None), ("shifted", bl.LoopPerturbation(camera=shifted)), ("turned", bl.LoopPerturbation(camera=turned)),
        ("taught", bl.LoopPerturbation(camera=turned, taught_goal=True)))}
    assert runs["plain"].final_position_error_m()[0] < 1e-7
    np.testing.assert_allclose(runs["shifted"].leg_lengths, runs["plain"].leg_lengths, atol=1e-12)
    assert runs["turned"].final_position_error_m()[0] > 1e-3
    assert runs["taught"].final_position_error_m()[0] < 1e-6
