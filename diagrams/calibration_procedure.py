"""The calibration procedure in the Drake diagram (2006 paper, Section VI-C).

The actuated plant is driven through the extremal configurations (Gray-code order, one leg moves at
a time) by leg velocity commands through the actuation subsystem: each leg is commanded at
+-v_max towards its stroke limit, where the clamped integrator of the actuation stops it exactly.
The `LegCamera` samples once per dwell, at the end of it, when the robot has settled; a zero-order
hold samples the encoders at the same instants. Configuration 0 (all legs short) is the initial
pose and is recorded by the camera's initialization sample, so the k-th camera sample is
configuration k and the camera's random stream is drawn in the same order as on the kinematic
path (analysis.calibration.kinematic_edges with default_rng(seed)).
"""
from __future__ import annotations

import sys
import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ZeroOrderHold

from legvision.diagrams.plant import add_actuated_hexapod
from legvision.models.calibration_problem import CalibrationProblem
from legvision.models.errors import VisibilityError
from legvision.systems.extremal_leg_command import ExtremalLegCommand
from legvision.systems.leg_camera import LegCamera

DWELL_S = 1.2  # time per configuration: 0.7 s of travel at V_MAX, then settling
SETTLE_READ_S = 0.05  # read the held samples this long after they were taken, before the next move starts
V_MAX = 0.2  # leg speed command (m/s)


def record_extremal_edges(cfg, problem: CalibrationProblem, noise_deg: float, seed: int,
                          progress: bool = False, dwell_s: float = DWELL_S):
    """Drive the plant through problem's configurations; return (edges (n,6,2,3), q (n,6), X_WE list).

    The camera is a LegCamera with `noise_deg` and `seed`, sampled at 1/dwell_s; its edges are zeros
    for hidden legs, as kinematic_edges marks them. Raises VisibilityError if a leg that the problem's
    mask (problem.seen) expects visible is not visible when its configuration is recorded.
    """


    builder = DiagramBuilder()
    hexapod = add_actuated_hexapod(builder, cfg, max_leg_speed=V_MAX)  # a drive fast enough for the schedule
    at_max = np.array([[c == "1" for c in lab] for lab in problem.labels])
    command = builder.AddNamedSystem("extremal_leg_command", ExtremalLegCommand(at_max, dwell_s, SETTLE_READ_S, V_MAX))
    builder.Connect(command.get_output_port(0), hexapod.command_input)
    camera = builder.AddNamedSystem("leg_camera", LegCamera(cfg.geometry, cfg.camera, noise_deg, 1.0 / dwell_s,
                                                            seed, hexapod.platform_body_index))
    builder.Connect(hexapod.body_poses_output, camera.GetInputPort("body_poses"))
    encoders = builder.AddNamedSystem("encoder_hold", ZeroOrderHold(dwell_s, 6))
    builder.Connect(hexapod.leg_lengths_output, encoders.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    hexapod.set_initial_pose(root, problem.X_WE[0])
    simulator.Initialize()
    edges_port, vis_port = camera.GetOutputPort("leg_edges"), camera.GetOutputPort("leg_visibility")
    cam_ctx = camera.GetMyContextFromRoot(root)
    enc_ctx = encoders.GetMyContextFromRoot(root)
    edges, q, poses = [], [], []
    expected = problem.seen
    t0 = time.perf_counter()
    for k in range(problem.n):
        simulator.AdvanceTo(k * dwell_s + SETTLE_READ_S)
        visible = vis_port.Eval(cam_ctx) > 0.5
        missing = expected[k] & ~visible
        if missing.any():
            raise VisibilityError(f"configuration {problem.labels[k]}: legs {np.flatnonzero(missing).tolist()} "
                                  "not visible when recorded")
        edges.append(np.where(expected[k][:, None, None], edges_port.Eval(cam_ctx).reshape(6, 2, 3), 0.0))
        q.append(encoders.get_output_port().Eval(enc_ctx).copy())
        poses.append(hexapod.platform_pose(root))
        if progress:
            sys.stderr.write(f"\rcalibration procedure: configuration {k + 1}/{problem.n} recorded, "
                             f"{time.perf_counter() - t0:.1f} s")
    if progress:
        sys.stderr.write("\n")
    return np.array(edges), np.array(q), poses

