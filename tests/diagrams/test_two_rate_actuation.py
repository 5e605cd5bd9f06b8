"""The experiment's two rates (Section VI-E): controller at the 15 Hz camera rate, position setpoints every 20 ms.

Sampled between plant steps, the setpoint may change only across a multiple of 20 ms, by 20 ms x the velocity
command held at that instant (the integrated command, zero-order hold between camera samples), and the command
only across a camera sample k / 15 s (plus the controller's latency).
"""
import numpy as np
from pydrake.systems.analysis import Simulator

from legvision.diagrams.closed_loop import build_closed_loop, new_run_context, scenario_poses
from legvision.models.config import load_config, scenario_overrides


def sampled_run(cfg, duration: float):
    loop = build_closed_loop(cfg)
    context = new_run_context(loop, cfg)
    start, _ = scenario_poses(cfg)
    loop.hexapod.set_initial_pose(context, start)
    simulator = Simulator(loop.diagram, context)
    simulator.Initialize()
    step = cfg.simulation.time_step
    times = step * (np.arange(int(round(duration / step))) + 0.5)  # between plant steps
    setpoint_port = loop.hexapod.actuation.integrator.get_output_port()
    setpoint_context = loop.hexapod.actuation.integrator.GetMyContextFromRoot(context)
    command_port = loop.controller.GetOutputPort("leg_velocity_command")
    command_context = loop.controller.GetMyContextFromRoot(context)
    setpoints, commands = [], []
    for t in times:
        simulator.AdvanceTo(t)
        setpoints.append(setpoint_port.Eval(setpoint_context).copy())
        commands.append(command_port.Eval(command_context).copy())
    return loop, times, np.array(setpoints), np.array(commands)


def crosses(t0: float, t1: float, period: float, offset: float = 0.0) -> bool:
    """Whether (t0, t1] holds an instant offset + k period."""
    return np.floor((t1 - offset) / period + 1e-9) > np.floor((t0 - offset) / period + 1e-9)


def test_setpoints_every_20_ms_and_the_controller_at_15_hz():
    base = load_config()
    cfg = base.with_overrides([*scenario_overrides(base, "experiment"), ("noise", "amplitude_deg", 0.0)])
    assert cfg.drive.setpoint_rate_hz == 50.0 and cfg.camera_settings.rate_hz == 15.0
    loop, times, setpoints, commands = sampled_run(cfg, 0.6)
    h, T = 1.0 / cfg.drive.setpoint_rate_hz, 1.0 / loop.rate_hz
    setpoint_changes = np.nonzero(np.any(np.diff(setpoints, axis=0) != 0.0, axis=1))[0]
    command_changes = np.nonzero(np.any(np.diff(commands, axis=0) != 0.0, axis=1))[0]
    assert len(setpoint_changes) >= 20 and len(command_changes) >= 7  # the loop is moving
    for k in setpoint_changes:
        assert crosses(times[k], times[k + 1], h), f"setpoint changed between {times[k]:.4f} and {times[k + 1]:.4f} s"
    for k in command_changes:
        assert crosses(times[k], times[k + 1], T, loop.latency_s), f"command changed at {times[k + 1]:.4f} s"
    # Each setpoint step is h x the command held then, clamped to the stroke (legs at q_min are commanded below it);
    # not speed-limited here: the command stays below 0.08 m/s.
    assert np.max(np.abs(commands)) < cfg.robot.max_leg_speed
    g = cfg.geometry
    for k in setpoint_changes:
        np.testing.assert_allclose(setpoints[k + 1], np.clip(setpoints[k] + h * commands[k], g.stroke_min, g.stroke_max),
                                   atol=1e-12)


def test_the_stiff_drive_moves_its_target_at_every_plant_step():
    """The default drive (Section VI-B) integrates at the plant step: its target changes between every two samples."""
    cfg = load_config().with_overrides([("noise", "amplitude_deg", 0.0)])
    _, times, targets, _ = sampled_run(cfg, 0.2)
    moving = np.any(np.diff(targets, axis=0) != 0.0, axis=1)
    assert moving[int(0.05 / cfg.simulation.time_step):].all()
