"""The closed loop with the fused LegVisionServo (the default where it applies) against the separate camera, estimator,
desired directions and controller systems: the same logged signals on the same seed, to rounding."""
import numpy as np
import pytest

from legvision.diagrams.closed_loop import (
    build_closed_loop,
    new_run_context,
    run_and_log,
    scenario_poses,
    simulate_closed_loop,
)
from legvision.models.config import load_config
from legvision.models.errors import ConfigError
from legvision.systems.leg_vision_servo import LegVisionServo


@pytest.fixture(scope="module")
def short_cfg():
    return load_config(None, ["scenario.duration=2.0"])


@pytest.mark.parametrize("noise_deg, seed", [(0.0, 0), (0.05, 3)])
def test_fused_loop_logs_the_separate_systems_signals(short_cfg, noise_deg, seed):
    cfg = short_cfg.with_overrides([("noise", "amplitude_deg", noise_deg), ("noise", "seed", seed)])
    fused, separate = build_closed_loop(cfg), build_closed_loop(cfg, fused=False)
    assert isinstance(fused.controller, LegVisionServo) and fused.controller is fused.camera is fused.desired
    assert not isinstance(separate.controller, LegVisionServo)
    assert set(fused.logged) == set(separate.logged)
    a, b = simulate_closed_loop(cfg, loop=separate), simulate_closed_loop(cfg, loop=fused)
    assert set(a.signals) == set(b.signals) and len(a.times) == len(b.times) == 101
    for name, x in a.signals.items():
        scale = max(np.abs(x).max(), 1.0)  # unit vectors, m, m/s, rad/s, pixels; the violations are differences of m
        np.testing.assert_allclose(b.signals[name], x, rtol=0, atol=1e-13 * scale, err_msg=name)
    np.testing.assert_allclose([X.p for X in b.platform_poses], [X.p for X in a.platform_poses], rtol=0, atol=1e-14)
    assert b.summary["final_position_error_mm"] == pytest.approx(a.summary["final_position_error_mm"], rel=1e-9)
    assert b.summary["final_servo_status"] == a.summary["final_servo_status"]
    if noise_deg:  # the noise moved the edges: the comparison above saw the stream, not only the exact edges
        exact = simulate_closed_loop(cfg.with_overrides(["noise.amplitude_deg=0"]), loop=fused)
        assert np.abs(exact.signals["leg_edges"] - b.signals["leg_edges"]).max() > 1e-5


def test_logged_pixel_lines_are_those_the_port_gives(short_cfg):
    """run_and_log computes leg_edges_pixels from the logged edges after the run: the port's value at the last sample."""
    cfg = short_cfg.with_overrides(["noise.amplitude_deg=0.05"])
    start = scenario_poses(cfg)[0]
    for loop in (build_closed_loop(cfg), build_closed_loop(cfg, fused=False)):
        context = new_run_context(loop, cfg)
        run = run_and_log(loop, start, 0.3, context=context)
        port = loop.logged["leg_edges_pixels"]
        want = port.Eval(port.get_system().GetMyContextFromRoot(context))
        assert np.array_equal(run.signals["leg_edges_pixels"][-1], want) and np.abs(want).max() > 1.0
        assert run.signals["leg_edges_pixels"].shape == (len(run.times), 36)


def test_one_fused_loop_serves_runs_with_other_parameters(short_cfg):
    """new_run_context sets the goal, ^cA_i, gain and noise of the fused system as of the separate ones."""
    loop, separate = build_closed_loop(short_cfg), build_closed_loop(short_cfg, fused=False)
    start, goal = scenario_poses(short_cfg)
    cfg = short_cfg.with_overrides(["controller.gain=2.0", "noise.amplitude_deg=0.05", "noise.seed=8"])
    other_goal = type(goal)(goal.R, goal.p + np.array([0.005, -0.004, 0.003]))
    p_CA = short_cfg.p_CA_true + 5e-4
    runs = [run_and_log(l, start, 1.0, context=new_run_context(l, cfg, other_goal, p_CA)) for l in (loop, separate)]
    for name in ("servo_error", "leg_velocity_command", "leg_edges"):
        np.testing.assert_allclose(runs[0].signals[name], runs[1].signals[name], rtol=0,
                                   atol=1e-13 * np.abs(runs[1].signals[name]).max(), err_msg=name)
    context = new_run_context(loop, cfg, other_goal, p_CA)
    servo = loop.controller
    own = servo.GetMyContextFromRoot(context)
    assert servo.noise(own) == (0.05, 8) and servo.gain(own).gain == 2.0
    np.testing.assert_array_equal(servo.p_CA_estimate(own), p_CA)
    np.testing.assert_array_equal(servo.u_desired_C(own), servo.directions_at(other_goal))


@pytest.mark.parametrize("overrides, why", [
    (["controller.law=qp"], "qp"),
    (["camera.model_occlusions=true"], "occlusion"),
    (["camera.phase_s=0.002"], "phase"),
    (["simulation.time_step=0.0005"], "plant steps"),
])
def test_the_separate_systems_run_what_the_fused_one_cannot(short_cfg, overrides, why):
    cfg = short_cfg.with_overrides(overrides)
    assert not isinstance(build_closed_loop(cfg).controller, LegVisionServo)
    with pytest.raises(ConfigError, match=why):
        build_closed_loop(cfg, fused=True)
