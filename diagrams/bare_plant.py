"""The plant and its leg actuation alone, under a constant leg velocity command: what the plant does without the servo."""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from legvision.diagrams.plant import add_actuated_hexapod, build_hexapod_plant, desired_state_input
from legvision.models.pose import Pose
from legvision.systems.leg_velocity_actuation import DEFAULT_MAX_LEG_SPEED


@dataclass
class PlantRun:
    """Samples of a bare-plant run (`run_bare_plant`): one row per sample time."""

    times: np.ndarray  # (n,)
    leg_lengths: np.ndarray  # (n, 6) measured q
    targets: np.ndarray  # (n, 6) integrated, clamped target
    constraint_violation: np.ndarray  # (n,) max_i ||tip - B_i|| (m)
    platform_poses: list  # n Pose X_WE
    wall_time_s: float  # time spent in AdvanceTo
    time_step: float
    cpu_time_s: float = 0.0  # the same, process CPU time


def run_bare_plant(cfg, leg_velocity=np.zeros(6), duration: float = 1.0, X_WE0: Pose | None = None,
                   sample_period: float | None = None,
                   max_leg_speed: float = DEFAULT_MAX_LEG_SPEED) -> PlantRun:
    """Plant + actuation alone under a constant leg velocity command (m/s), from X_WE0 (default home).

    Samples every `sample_period` s (default: the plant step); with sample_period >= duration the
    run is a single AdvanceTo, which is what the real-time factor should time.
    """

    builder = DiagramBuilder()
    hexapod = add_actuated_hexapod(builder, cfg, max_leg_speed=max_leg_speed)
    command = builder.ExportInput(hexapod.command_input, "leg_velocity_command")
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    # A fixed input value, not a ConstantVectorSource: a source's output depends on time, which would make the
    # actuation's cached speed limit recompute at every step.
    diagram.get_input_port(command).FixValue(context, np.asarray(leg_velocity, dtype=float).reshape(6))
    hexapod.set_initial_pose(context, X_WE0 if X_WE0 is not None else cfg.geometry.home_pose())
    simulator.Initialize()
    dt = cfg.simulation.time_step
    period = dt if sample_period is None else min(float(sample_period), duration)
    n = max(1, int(round(duration / period)))
    rows = {"t": [], "q": [], "target": [], "violation": [], "pose": []}

    def sample():
        rows["t"].append(context.get_time())
        rows["q"].append(hexapod.leg_lengths(context))
        rows["target"].append(hexapod.actuation.target(context))
        rows["violation"].append(hexapod.constraint_violation(context))
        rows["pose"].append(hexapod.platform_pose(context))

    sample()
    wall, cpu = 0.0, 0.0
    for k in range(1, n + 1):
        start_cpu = time.process_time()
        start = time.perf_counter()
        simulator.AdvanceTo(min(k * period, duration))
        wall += time.perf_counter() - start
        cpu += time.process_time() - start_cpu
        sample()
    return PlantRun(np.array(rows["t"]), np.array(rows["q"]), np.array(rows["target"]),
                    np.array(rows["violation"]), rows["pose"], wall, dt, cpu)


def run_plant_only(cfg, duration: float = 1.0, cpu_time: bool = False):
    """Wall time (s) of one AdvanceTo(duration) of the MultibodyPlant alone holding the home pose: the PD desired
    state [q_home, 0] from a ConstantVectorSource, no Python system in the diagram (what `run_bare_plant` costs
    without its actuation). With cpu_time: (wall time, process CPU time)."""
    builder = DiagramBuilder()
    plant, _, parts = build_hexapod_plant(builder, cfg)
    q_home = np.array([j.get_default_translation() for j in parts["prismatic_joints"]])
    source = builder.AddSystem(ConstantVectorSource(np.concatenate([q_home, np.zeros(6)])))
    builder.Connect(source.get_output_port(), desired_state_input(builder, plant, parts))
    simulator = Simulator(builder.Build())
    simulator.Initialize()
    start_cpu = time.process_time()
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    wall = time.perf_counter() - start
    cpu = time.process_time() - start_cpu
    return (wall, cpu) if cpu_time else wall
