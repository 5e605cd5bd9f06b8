"""The fused camera + estimator + servo (systems/leg_vision_servo.py, models/leg_vision_kernel.py) against the functions
of the separate systems: LegEdgeMeasurement (eq. 15-16 and the noise), estimate_leg_directions (eq. 17), the
controller's choice of directions and classic_servo_step (eq. 20, 27, 29-32), on random poses and degenerate cases."""
import dataclasses

import numpy as np
import pytest
from pydrake.math import RotationMatrix

from legvision.models import leg_vision_kernel as kernel
from legvision.models.camera import MIN_AXIS_DISTANCE_FACTOR
from legvision.models.errors import ConfigError
from legvision.models.gain import GainSchedule
from legvision.models.hexapod import inverse_kinematics
from legvision.models.measurement import LegEdgeMeasurement
from legvision.models.noise import NoiseStream
from legvision.models.pose import Pose, pose_between
from legvision.models.so3 import rotation_from_rotvec, unit
from legvision.systems.desired_leg_directions import desired_leg_directions
from legvision.systems.leg_direction_estimator import estimate_leg_directions
from legvision.systems.leg_servo_controller import (
    STATUS_OK,
    STATUS_SINGULAR,
    STATUS_TOO_FEW_LEGS,
    classic_servo_step,
    gain_vector,
)
from legvision.systems.leg_vision_servo import LegVisionServo


def random_poses(cfg, rng, n):
    home, goal = cfg.geometry.home_pose(), cfg.goal_pose()
    for _ in range(n):
        X = pose_between(home, goal, rng.uniform(-0.5, 1.5))
        yield Pose(rotation_from_rotvec(rng.normal(size=3) * 0.15) @ X.R, X.p + rng.normal(size=3) * 0.03)


def pose_q(X: Pose, q=None, scale: float = 1.0) -> np.ndarray:
    """The kernel's input: the quaternion of X.R (times `scale`: Drake's quaternion need not be unit), position, q."""
    quat = RotationMatrix(X.R).ToQuaternion()
    return np.concatenate([scale * np.array([quat.w(), quat.x(), quat.y(), quat.z()]), X.p, np.zeros(6) if q is None else q])


def constants(cfg, camera=None, servoed=None, use_q=True):
    servoed = np.ones(6, bool) if servoed is None else servoed
    return kernel.pack_constants(cfg.geometry, camera or cfg.camera, servoed, use_q, MIN_AXIS_DISTANCE_FACTOR)


def test_camera_sample_is_leg_edge_measurement(cfg, rng):
    narrow = dataclasses.replace(cfg.camera, width=500, cx=249.5)  # some legs leave the image
    seen = []
    for camera, amplitude in ((cfg.camera, 0.0), (narrow, 0.0), (cfg.camera, np.deg2rad(0.1)), (narrow, np.deg2rad(2.0))):
        m, stream, c = LegEdgeMeasurement(cfg.geometry, camera), NoiseStream(4), constants(cfg, camera)
        for k, X in enumerate(random_poses(cfg, rng, 150)):
            draws = stream.draws(k)
            want_edges, want_visible = m.measure(X.R, X.p, amplitude, draws)
            edges, visibility = np.full(36, np.nan), np.full(6, np.nan)
            assert kernel.measure_edges(pose_q(X, scale=rng.uniform(0.5, 2.0)), c, amplitude, *draws, edges, visibility) == kernel.OK
            assert np.array_equal(visibility > 0.5, want_visible) and np.all((visibility == 0) | (visibility == 1))
            np.testing.assert_allclose(edges, want_edges.reshape(36), rtol=0, atol=2e-15)
            seen.append(want_visible.sum())
    assert min(seen) < 6 and max(seen) == 6


def test_direction_estimate_is_eq_17_of_the_estimator(cfg, rng):
    c = constants(cfg)
    up_C = cfg.camera.X_CW.rotate(np.array([0.0, 0.0, 1.0]))
    cases = 0
    for _ in range(300):
        e = unit(rng.normal(size=(6, 2, 3)))
        visible = rng.uniform(size=6) > 0.2
        e[0, 1] = e[0, 0] * (1 + 1e-9)  # parallel edges: invalid
        e[1] = 0.0  # zero edges (not visible in the camera's output)
        if rng.uniform() < 0.3:
            e[2, 0, 1] = np.nan
        want_u, want_valid = estimate_leg_directions(e[:, 0], e[:, 1], visible, up_C)
        directions, validity = np.full(18, np.nan), np.full(6, np.nan)
        kernel.estimate_directions(e.reshape(36), visible.astype(float), c, directions, validity)
        assert np.array_equal(validity > 0.5, want_valid)
        np.testing.assert_allclose(directions, want_u.reshape(18), rtol=0, atol=1e-15)
        cases += want_valid.sum()
    assert cases > 0


def controller_directions(u, valid, last, u_d):
    """LegServoController._update's choice of u: the sample where valid, else the last valid one, else u_d."""
    if valid.all():
        return u
    known = np.where(np.any(last != 0.0, axis=1)[:, None], last, u_d)
    return np.where(valid[:, None], u, known)


def run_servo_update(cfg, u, valid, q, A, gain, u_d, last, servoed, use_q=True):
    servo = np.concatenate([A.reshape(18), gain_vector(gain), u_d.reshape(18)])
    out = {name: np.full(size, np.nan) for name, size in
           (("command", 6), ("error", 18), ("twist", 6), ("status", 3))}
    last_u = last.reshape(18).copy()
    kernel.servo_update(u.reshape(18), valid.astype(float), q, servo, constants(cfg, servoed=servoed, use_q=use_q),
                        last_u, out["command"], out["error"], out["twist"], out["status"])
    return out, last_u


def test_servo_update_is_classic_servo_step_of_the_controller(cfg, rng):
    u_d = desired_leg_directions(cfg.geometry, cfg.camera, cfg.goal_pose())
    statuses = set()
    for k in range(400):
        X = pose_between(cfg.geometry.home_pose(), cfg.goal_pose(), rng.uniform(0.0, 1.0))
        q, u_W = inverse_kinematics(cfg.geometry, X)
        u = cfg.camera.X_CW.rotate(u_W)
        valid = rng.uniform(size=6) > 0.15
        servoed = rng.uniform(size=6) > 0.2
        last = u + rng.normal(size=(6, 3)) * 1e-3 if k % 3 else np.zeros((6, 3))
        gain = GainSchedule(rng.uniform(0.5, 2.0), bool(k % 2), rng.uniform(2.0, 5.0), rng.uniform(0.5, 1.5), 30.0)
        A = cfg.camera.X_CW.apply(cfg.geometry.p_WA) + rng.normal(size=(6, 3)) * 1e-3
        use_q = bool(k % 4)
        used = controller_directions(u, valid, last, u_d)
        want = classic_servo_step(used, u_d, q if use_q else np.full(6, cfg.geometry.q_median), A, servoed & valid, gain)
        got, last_u = run_servo_update(cfg, np.where(valid[:, None], u, 0.0), valid, q, A, gain, u_d, last, servoed, use_q)
        assert np.array_equal(last_u, used.reshape(18))
        assert got["status"][0] == want.status and got["status"][1] == want.legs_used
        assert got["status"][2] == pytest.approx(want.gain, rel=1e-14, abs=0)
        for name, value in (("command", want.q_dot), ("error", want.E), ("twist", want.tau_c)):
            np.testing.assert_allclose(got[name], value.reshape(-1), rtol=0, atol=1e-11 * max(np.abs(value).max(), 1e-300))
        statuses.add(want.status)
    assert statuses == {STATUS_OK, STATUS_TOO_FEW_LEGS}
    # rank-deficient N^T (six legs through one base point with one direction): the safe stop of classic_servo_step
    X = pose_between(cfg.geometry.home_pose(), cfg.goal_pose(), 0.5)
    q, u_W = inverse_kinematics(cfg.geometry, X)
    u = np.repeat(cfg.camera.X_CW.rotate(u_W)[:1], 6, axis=0)
    same = (u, np.repeat(u_d[:1], 6, axis=0), np.full(6, q[0]), np.repeat(cfg.camera.X_CW.apply(cfg.geometry.p_WA)[:1], 6, axis=0))
    want = classic_servo_step(*same, np.ones(6, dtype=bool), GainSchedule(1.0))
    got, _ = run_servo_update(cfg, same[0], np.ones(6, bool), same[2], same[3], 1.0, same[1], np.zeros((6, 3)), np.ones(6, bool))
    assert want.status == got["status"][0] == STATUS_SINGULAR
    assert np.all(got["command"] == 0) and np.all(got["twist"] == 0)
    np.testing.assert_allclose(got["error"], want.E.reshape(18), rtol=0, atol=1e-15)


def test_least_squares_is_the_pseudo_inverse_with_the_rank_test(rng):
    for m in (9, 12, 18):
        for _ in range(200):
            A = rng.normal(size=(m, 6)) @ np.diag(10.0 ** rng.uniform(-4, 2, size=6)) @ np.linalg.qr(rng.normal(size=(6, 6)))[0]
            b = rng.normal(size=m)
            x = np.full(6, np.nan)
            assert kernel.least_squares(A.copy(), b.copy(), m, x)
            want = np.linalg.pinv(A) @ b
            s = np.linalg.svd(A, compute_uv=False)
            np.testing.assert_allclose(x, want, rtol=0, atol=1e-13 * (s[0] / s[-1]) * np.abs(want).max())
        singular = rng.normal(size=(m, 5)) @ rng.normal(size=(5, 6))  # rank 5
        assert not kernel.least_squares(singular, rng.normal(size=m), m, np.zeros(6))
        graded = rng.normal(size=(m, 6)) @ np.diag([1, 1, 1, 1, 1, 1e-10])  # sigma_min / sigma_max ~1e-10 < 1e-9
        assert not kernel.least_squares(graded, rng.normal(size=m), m, np.zeros(6))


def test_system_sample_follows_the_stream_and_its_setters(cfg):
    goal = cfg.goal_pose()
    A = cfg.camera.X_CW.apply(cfg.geometry.p_WA)
    servo = LegVisionServo(cfg.geometry, cfg.camera, goal, A, 1.5, 0.05, 7, legs=(0, 1, 2, 3, 4, 5))
    context = servo.CreateDefaultContext()
    X = pose_between(cfg.geometry.home_pose(), goal, 0.4)
    q, _ = inverse_kinematics(cfg.geometry, X)
    servo.GetInputPort("pose_and_leg_lengths").FixValue(context, pose_q(X, q))
    assert servo.noise(context) == (0.05, 7) and servo.gain(context) == GainSchedule(1.5)
    np.testing.assert_array_equal(servo.p_CA_estimate(context), A)
    np.testing.assert_array_equal(servo.u_desired_C(context), desired_leg_directions(cfg.geometry, cfg.camera, goal))
    servo.set_noise(context, 0.2, 11)
    servo.set_gain(context, GainSchedule(2.0, True))
    servo.set_goal(context, X)
    servo.set_p_CA_estimate(context, A * 1.001)
    assert servo.noise(context) == (0.2, 11) and servo.gain(context) == GainSchedule(2.0, True)
    np.testing.assert_array_equal(servo.p_CA_estimate(context), A * 1.001)
    np.testing.assert_array_equal(servo.GetOutputPort("desired_leg_directions").Eval(context),
                                  desired_leg_directions(cfg.geometry, cfg.camera, X).reshape(18))
    m, stream = LegEdgeMeasurement(cfg.geometry, cfg.camera), NoiseStream(11)
    state = servo.AllocateDiscreteVariables()
    for k in range(3):  # each forced update is one full control step with the next block of the stream
        servo.CalcForcedDiscreteVariableUpdate(context, state)
        context.SetDiscreteState(state)
        edges, _ = m.measure(X.R, X.p, np.deg2rad(0.2), stream.draws(k))
        np.testing.assert_allclose(servo.GetOutputPort("leg_edges").Eval(context), edges.reshape(36), rtol=0, atol=2e-15)
    # the servo part: classic_servo_step on eq. (17)'s directions of the last sample, towards X, with the set gain
    up_C = cfg.camera.X_CW.rotate(np.array([0.0, 0.0, 1.0]))
    u, valid = estimate_leg_directions(edges[:, 0], edges[:, 1], np.ones(6, bool), up_C)
    want = classic_servo_step(u, desired_leg_directions(cfg.geometry, cfg.camera, X), q, A * 1.001, valid,
                              GainSchedule(2.0, True))
    status = servo.GetOutputPort("servo_status").Eval(context)
    assert status[0] == want.status == STATUS_OK and status[1] == 6 and status[2] == pytest.approx(want.gain, rel=1e-14)
    for name, value in (("leg_velocity_command", want.q_dot), ("servo_error", want.E), ("camera_twist", want.tau_c)):
        np.testing.assert_allclose(servo.GetOutputPort(name).Eval(context), value.reshape(-1), rtol=0,
                                   atol=1e-11 * np.abs(value).max())
    np.testing.assert_array_equal(servo.GetOutputPort("qp_status").Eval(context), [0.0, 0.0, 1.0])


def test_bad_arguments(cfg):
    A = cfg.camera.X_CW.apply(cfg.geometry.p_WA)
    goal = cfg.goal_pose()
    for kwargs in ({"noise_deg": -1.0}, {"seed": 0.5}, {"legs": (0, 1)}, {"rate_hz": 0.0}, {"latency_s": 0.03}):
        with pytest.raises(ConfigError):
            LegVisionServo(cfg.geometry, cfg.camera, goal, A, **kwargs)
    with pytest.raises(ConfigError, match="occlusion"):
        LegVisionServo(cfg.geometry, dataclasses.replace(cfg.camera, model_occlusions=True), goal, A)
