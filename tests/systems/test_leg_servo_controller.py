import numpy as np
import pytest

from legvision.models.errors import ConfigError
from legvision.models.gain import GainSchedule
from legvision.models.hexapod import inverse_kinematics
from legvision.models.vision_kinematics import adaptive_gain, platform_twist_from_camera_twist
from legvision.systems.desired_leg_directions import desired_leg_directions
from legvision.systems.leg_servo_controller import (
    STATUS_OK,
    STATUS_SINGULAR,
    STATUS_TOO_FEW_LEGS,
    LegServoController,
    check_leg_selection,
    servo_step,
)
from tests.systems.conftest import near_goal_pose, set_vector_inputs


def camera_view(cfg, X_WE):
    q, u_W = inverse_kinematics(cfg.geometry, X_WE)
    return cfg.camera.X_CW.rotate(u_W), q


def p_CA(cfg):
    return cfg.camera.X_CW.apply(cfg.geometry.p_WA)


def update(ctrl, context, u_C, valid, u_d, q):
    set_vector_inputs(ctrl, context, leg_directions=u_C, leg_validity=valid, desired_leg_directions=u_d, leg_lengths=q)
    context.SetDiscreteState(ctrl.EvalUniquePeriodicDiscreteUpdate(context))
    return {name: ctrl.GetOutputPort(name).Eval(context).copy()
            for name in ("leg_velocity_command", "servo_error", "camera_twist", "servo_status")}


def moved(cfg, X_WE, tau_c, dt):
    """X_WE after the platform moves for dt with the twist -tau_c relative to C (module convention)."""
    omega_C, v_CO = platform_twist_from_camera_twist(tau_c)
    X_CE = cfg.camera.X_CW @ X_WE
    return cfg.camera.X_WC @ X_CE.moved_by_spatial_twist(omega_C, v_CO, dt)


def run_once(cfg, X_WE, legs=range(6), gain=1.0, use_joint_sensors=True, valid=np.ones(6)):
    ctrl = LegServoController(p_CA(cfg), cfg.geometry, gain, legs, use_joint_sensors, rate_hz=50.0)
    context = ctrl.CreateDefaultContext()
    u_C, q = camera_view(cfg, X_WE)
    u_d = desired_leg_directions(cfg.geometry, cfg.camera, cfg.goal_pose())
    return ctrl, context, update(ctrl, context, u_C, valid, u_d, q), u_d


def central_difference(f, cfg, X_WE, tau_c, dt=1e-6):
    return (f(moved(cfg, X_WE, tau_c, dt)) - f(moved(cfg, X_WE, tau_c, -dt))) / (2 * dt)


def test_ports_and_timing(cfg):
    ctrl = LegServoController(p_CA(cfg), cfg.geometry, rate_hz=25.0, latency_s=0.002)
    names_in = [ctrl.get_input_port(i).get_name() for i in range(ctrl.num_input_ports())]
    assert names_in == ["leg_directions", "leg_validity", "desired_leg_directions", "leg_lengths",
                        "desired_leg_direction_rates"]
    sizes = {ctrl.get_output_port(i).get_name(): ctrl.get_output_port(i).size() for i in range(ctrl.num_output_ports())}
    assert sizes == {"leg_velocity_command": 6, "servo_error": 18, "camera_twist": 6, "servo_status": 3, "qp_status": 3}
    attr = ctrl.GetUniquePeriodicDiscreteUpdateAttribute()
    assert attr.period_sec() == pytest.approx(0.04) and attr.offset_sec() == pytest.approx(0.002)


def test_command_moves_the_legs_as_commanded_and_decays_the_error(cfg):
    """Finite differences of the true kinematics under the commanded motion: eq. (32) and (28)."""
    X = near_goal_pose(cfg, 0.95)
    _, _, out, u_d = run_once(cfg, X)
    tau_c = out["camera_twist"]
    assert out["servo_status"][0] == STATUS_OK
    q_rate = central_difference(lambda P: inverse_kinematics(cfg.geometry, P)[0], cfg, X, tau_c)
    np.testing.assert_allclose(out["leg_velocity_command"], q_rate, atol=1e-8)
    E = out["servo_error"]
    E_rate = central_difference(lambda P: np.cross(camera_view(cfg, P)[0], u_d).reshape(18), cfg, X, tau_c)
    # Near the goal E lies (almost) in the range of N^T, so dE/dt = -lambda E (eq. 28).
    np.testing.assert_allclose(E_rate, -E, atol=0.03 * np.abs(E).max())
    assert E_rate @ E < 0


def test_error_is_eq20_and_zero_at_the_goal(cfg):
    _, _, out, _ = run_once(cfg, cfg.goal_pose())
    assert np.abs(out["servo_error"]).max() < 1e-12 and np.abs(out["leg_velocity_command"]).max() < 1e-12
    X = near_goal_pose(cfg, 0.5)
    u_C, _ = camera_view(cfg, X)
    _, _, out, u_d = run_once(cfg, X)
    for i in range(6):
        np.testing.assert_allclose(out["servo_error"][3 * i:3 * i + 3], np.cross(u_C[i], u_d[i]), atol=1e-15)


def test_leg_subset_errors_and_all_legs_moved(cfg):
    X = near_goal_pose(cfg, 0.9)
    _, _, out, _ = run_once(cfg, X, legs=[0, 2, 4])
    E = out["servo_error"].reshape(6, 3)
    assert np.all(E[[1, 3, 5]] == 0) and np.all(np.abs(E[[0, 2, 4]]).sum(axis=1) > 0)
    assert out["servo_status"][1] == 3
    q_rate = central_difference(lambda P: inverse_kinematics(cfg.geometry, P)[0], cfg, X, out["camera_twist"])
    np.testing.assert_allclose(out["leg_velocity_command"], q_rate, atol=1e-8)  # unselected legs follow too


def test_gain_scales_the_command_and_adaptive_gain(cfg):
    X = near_goal_pose(cfg, 0.5)
    one = run_once(cfg, X, gain=1.0)[2]["leg_velocity_command"]
    three = run_once(cfg, X, gain=3.0)[2]["leg_velocity_command"]
    np.testing.assert_allclose(three, 3.0 * one, rtol=1e-12)
    schedule = GainSchedule(adaptive=True, gain_zero=4.0, gain_inf=1.0, slope_zero=30.0)
    out = run_once(cfg, X, gain=schedule)[2]
    lam = adaptive_gain(np.max(np.abs(out["servo_error"])), 4.0, 1.0, 30.0)
    assert 1.0 < lam < 4.0 and out["servo_status"][2] == pytest.approx(lam)
    np.testing.assert_allclose(out["leg_velocity_command"], lam * one, rtol=1e-12)


def test_sensorless_variant_ignores_the_leg_lengths(cfg):
    X = near_goal_pose(cfg, 0.5)
    ctrl = LegServoController(p_CA(cfg), cfg.geometry, 1.0, range(6), use_joint_sensors=False)
    context = ctrl.CreateDefaultContext()
    u_C, q = camera_view(cfg, X)
    u_d = desired_leg_directions(cfg.geometry, cfg.camera, cfg.goal_pose())
    a = update(ctrl, context, u_C, np.ones(6), u_d, q)["leg_velocity_command"]
    b = update(ctrl, context, u_C, np.ones(6), u_d, np.full(6, 0.4))["leg_velocity_command"]
    np.testing.assert_array_equal(a, b)
    with_sensors = run_once(cfg, X)[2]["leg_velocity_command"]
    assert not np.allclose(a, with_sensors)
    # Still a descent direction for E (q_med is only an estimate of q).
    E = run_once(cfg, X)[2]["servo_error"]
    E_rate = central_difference(lambda P: np.cross(camera_view(cfg, P)[0], u_d).reshape(18), cfg, X,
                                update(ctrl, context, u_C, np.ones(6), u_d, q)["camera_twist"])
    assert E_rate @ E < 0


def test_invalid_legs_keep_their_last_direction_and_too_few_legs_stop(cfg):
    X = near_goal_pose(cfg, 0.5)
    ctrl, context, first, u_d = run_once(cfg, X)
    u_C, q = camera_view(cfg, X)
    garbage = u_C.copy()
    garbage[1] = [1.0, 0.0, 0.0]
    valid = np.array([1, 0, 1, 1, 1, 1.0])
    out = update(ctrl, context, garbage, valid, u_d, q)
    assert np.all(out["servo_error"][3:6] == 0) and out["servo_status"][1] == 5
    # Leg 1 moves as its last valid direction says: the true leg rate under the commanded motion.
    q_rate = central_difference(lambda P: inverse_kinematics(cfg.geometry, P)[0], cfg, X, out["camera_twist"])
    np.testing.assert_allclose(out["leg_velocity_command"], q_rate, atol=1e-8)
    out = update(ctrl, context, u_C, np.array([1, 1, 0, 0, 0, 0.0]), u_d, q)
    assert out["servo_status"][0] == STATUS_TOO_FEW_LEGS
    assert np.all(out["leg_velocity_command"] == 0)


def test_leg_selection_needs_three_distinct_legs(cfg):
    assert check_leg_selection([5, 0, 2]) == (5, 0, 2)
    for bad in ([0, 1], [0, 0, 1], [0, 1, 6]):
        with pytest.raises(ConfigError):
            check_leg_selection(bad)
    with pytest.raises(ConfigError):
        LegServoController(p_CA(cfg), cfg.geometry, legs=[0, 1])


def test_a_leg_invalid_twice_keeps_its_last_valid_direction_not_the_raw_sample(cfg):
    """Two invalid samples in a row: the second must still use the direction of the last *valid* sample."""
    X = near_goal_pose(cfg, 0.5)
    ctrl, context, _, u_d = run_once(cfg, X)
    u_C, q = camera_view(cfg, X)
    garbage = u_C.copy()
    garbage[1] = [1.0, 0.0, 0.0]
    valid = np.array([1, 0, 1, 1, 1, 1.0])
    update(ctrl, context, garbage, valid, u_d, q)
    out = update(ctrl, context, garbage, valid, u_d, q)
    q_rate = central_difference(lambda P: inverse_kinematics(cfg.geometry, P)[0], cfg, X, out["camera_twist"])
    np.testing.assert_allclose(out["leg_velocity_command"], q_rate, atol=1e-8)


def test_a_leg_never_seen_moves_along_its_desired_direction(cfg):
    """Before any valid sample of a leg, D_inv (eq. 13) uses its desired direction u_d: the commanded rate of that
    leg is -u_d^T V - (A x u_d)^T Omega for the commanded twist, computed here from the twist itself."""
    X = near_goal_pose(cfg, 0.5)
    ctrl = LegServoController(p_CA(cfg), cfg.geometry, 1.0, range(6), True, rate_hz=50.0)
    context = ctrl.CreateDefaultContext()
    u_C, q = camera_view(cfg, X)
    u_d = desired_leg_directions(cfg.geometry, cfg.camera, cfg.goal_pose())
    out = update(ctrl, context, u_C, np.array([1, 1, 1, 1, 1, 0.0]), u_d, q)
    V, W = out["camera_twist"][:3], out["camera_twist"][3:]
    A5, d5 = p_CA(cfg)[5], u_d[5]
    assert np.linalg.norm(out["camera_twist"]) > 1e-4
    assert out["leg_velocity_command"][5] == pytest.approx(-(d5 @ V) - np.cross(A5, d5) @ W, abs=1e-12)
    assert abs(out["leg_velocity_command"][5]) > 1e-5  # the formula above is not trivially zero


def test_singular_interaction_matrix_stops_with_a_status_not_a_crash(cfg):
    """Three servoed legs whose rows of N^T (eq. 29) coincide make it rank-deficient: zero command, STATUS_SINGULAR."""
    X = near_goal_pose(cfg, 0.5)
    u_C, q = camera_view(cfg, X)
    u_d = desired_leg_directions(cfg.geometry, cfg.camera, cfg.goal_pose())
    same_A = np.repeat(p_CA(cfg)[:1], 6, axis=0)  # six legs through one base point with one direction
    u_same, ud_same, q_same = np.repeat(u_C[:1], 6, axis=0), np.repeat(u_d[:1], 6, axis=0), np.full(6, q[0])
    step = servo_step(u_same, ud_same, q_same, same_A, np.ones(6, dtype=bool), GainSchedule(1.0))
    assert step.status == STATUS_SINGULAR and np.all(step.q_dot == 0) and np.all(step.tau_c == 0)
    ctrl = LegServoController(same_A, cfg.geometry, 1.0, (0, 1, 2), True, rate_hz=50.0)
    context = ctrl.CreateDefaultContext()
    out = update(ctrl, context, u_same, np.ones(6), ud_same, q_same)
    assert out["servo_status"][0] == STATUS_SINGULAR and np.all(out["leg_velocity_command"] == 0)


def test_classic_servo_step_equals_servo_step(cfg, rng):
    """The controller's per-sample path (classic law, fixed target) against servo_step: same statuses, legs, gain and,
    to rounding, command, error and twist; on random poses, leg subsets, ^cA_i errors and gain schedules."""
    from legvision.systems.leg_servo_controller import classic_servo_step

    u_d = desired_leg_directions(cfg.geometry, cfg.camera, cfg.goal_pose())
    statuses = set()
    for k in range(400):
        u_C, q = camera_view(cfg, near_goal_pose(cfg, rng.uniform(0.0, 1.0)))
        servoed = rng.uniform(size=6) > 0.2
        gain = GainSchedule(rng.uniform(0.5, 2.0), bool(k % 2))
        A = p_CA(cfg) + rng.normal(size=(6, 3)) * 1e-3
        want, got = servo_step(u_C, u_d, q, A, servoed, gain), classic_servo_step(u_C, u_d, q, A, servoed, gain)
        assert (got.status, got.legs_used) == (want.status, want.legs_used)
        assert got.gain == pytest.approx(want.gain, rel=1e-14, abs=0)
        for name in ("q_dot", "E", "tau_c"):
            a, b = getattr(want, name), getattr(got, name)
            np.testing.assert_allclose(b, a, rtol=0, atol=1e-11 * max(np.abs(a).max(), 1e-300))
        statuses.add(want.status)
    assert statuses == {STATUS_OK, STATUS_TOO_FEW_LEGS}
    X = near_goal_pose(cfg, 0.5)
    u_C, q = camera_view(cfg, X)
    same = (np.repeat(u_C[:1], 6, axis=0), np.repeat(u_d[:1], 6, axis=0), np.full(6, q[0]), np.repeat(p_CA(cfg)[:1], 6, axis=0))
    assert classic_servo_step(*same, np.ones(6, dtype=bool), GainSchedule(1.0)).status == STATUS_SINGULAR
