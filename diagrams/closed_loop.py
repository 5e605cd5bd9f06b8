"""The closed loop of the 2006 paper as a Drake diagram, and the Section VI-B scenario.

    plant --body_poses--> LegCamera --leg_edges--> LegDirectionEstimator --leg_directions--> LegServoController
      ^                                                                                         | leg_velocity_command
      +------------------------------ LegVelocityActuation <------------------------------------+

`simulate_closed_loop` checks the scenario (stroke, singularity of N^T at the goal, visible legs),
builds the diagram (or reuses one), runs it, samples every signal once per camera period and returns
them with the summary of docs/simulate.md.

What changes from one run to the next lives in the context, not in the built systems: the goal
(DesiredLegDirections' parameter), the ^cA_i estimate and the gain schedule (LegServoController's
parameters), the noise amplitude and seed (LegCamera's parameter; the index of its next noise draw is state).
So one `build_closed_loop` serves every run with the same robot, camera, servoed legs and plant
settings (`run_structure`): `new_run_context` then `run_and_log`, or `simulate_closed_loop(loop=...)`.

Several cameras (docs/multi_camera.md): diagrams/leg_cameras.py adds every configured camera, a
FrameGrabber each and the MultiCameraLegFusion in place of the estimator; the controller, its rate
(camera 0's) and its frame C0 are unchanged.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Box, MeshcatVisualizer, MeshcatVisualizerParams, Rgba
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import MatrixGain

from legvision.diagrams.leg_cameras import (
    LegCameras,
    add_leg_cameras,
    camera_kinds,
    camera_rate,
    camera_seed,
    needs_fusion,
)
from legvision.diagrams.plant import add_actuated_hexapod
from legvision.models.camera import observe_legs
from legvision.models.constrained_servo import ServoLimits
from legvision.models.errors import ConfigError, KinematicsError, VisibilityError
from legvision.models.hexapod import inverse_kinematics, within_stroke
from legvision.models.leg_path import PosePath, check_path, path_from_offsets
from legvision.models.pose import Pose
from legvision.models.progress import progress_bar
from legvision.models.so3 import rotation_angle_between
from legvision.models.stick_slip import stick_slip
from legvision.models.vision_kinematics import interaction_matrices_M, interaction_matrices_N, stack_rows
from legvision.systems.desired_leg_directions import DesiredLegDirections, desired_leg_directions
from legvision.systems.desired_leg_trajectory import DesiredLegTrajectory
from legvision.systems.leg_camera import LegCamera
from legvision.systems.leg_servo_controller import (
    STATUS_BLOCKED,
    STATUS_OK,
    STATUS_SINGULAR,
    STATUS_TOO_FEW_LEGS,
    LegServoController,
    QpStatus,
    ServoStatus,
    check_leg_selection,
)
from legvision.systems.leg_vision_servo import LegVisionServo

# N^T at the goal is called singular below this ratio of its extreme singular values.
SINGULAR_RCOND = 1e-6
# The controller updates this long after each camera sample (it uses the sample of the same tick);
# at most a quarter of the camera period.
CONTROLLER_LATENCY_S = 1e-3
# E^T E samples below this are at the floating-point floor and left out of the decay fit.
FIT_FLOOR = 1e-24
CAMERAS = ("geometric", "rendered")
# time_at_stroke_limit_s counts the samples where a leg is this close to a stop (m).
AT_STOP_M = 1e-4
# A run has converged once the platform stays this close to the goal (mm, deg) (convergence_time_s).
CONVERGED_MM, CONVERGED_DEG = 0.1, 0.01
# Divergence, checked at every camera sample (docs/cli_robustness.md): the run stops when a ball
# constraint opens by more than this (m; a sound run stays at micrometres),
DIVERGED_CONSTRAINT_M = 1e-3
# when a leg leaves its stroke by more than this (m; the actuation stops a sound run at its ends),
DIVERGED_STROKE_M = 1e-3
# when the platform leaves the reachable workspace (below the base plane, or farther from the base
# centre than the longest leg plus both radii), or when any state is not finite.
# The tail of a run for the tail_* keys of summary.json: its last 30 % (t >= 7 s of the 10 s default).
TAIL_FRACTION = 0.3


@dataclass
class ClosedLoopResult:
    """Signals sampled once per camera period (row k at times[k]) and the run's summary."""

    times: np.ndarray  # (n,)
    leg_error_sq: np.ndarray  # (n, 6) e_i^T e_i (eq. 20); 0 for legs not servoed
    E_sq: np.ndarray  # (n,) E^T E
    leg_lengths: np.ndarray  # (n, 6) encoders q
    leg_velocity_command: np.ndarray  # (n, 6) q_dot of eq. (32)
    platform_poses: list  # n Pose X_WE
    summary: dict
    signals: dict = field(default_factory=dict)  # every other logged port: name -> (n, size)
    goal: Pose | None = None
    start: Pose | None = None
    u_desired_C: np.ndarray | None = None
    meshcat_html: str | None = None
    path: PosePath | None = None  # the timed path of desired leg directions, when configured


def scenario_poses(cfg) -> tuple[Pose, Pose]:
    """(start, goal) of Section VI-B: all legs at q_min, then the configured goal offset."""
    start = cfg.start_pose()
    return start, cfg.goal_pose(start)


def scenario_path(cfg, start: Pose, goal: Pose | None = None) -> PosePath | None:
    """The configured path ([trajectory], docs/constrained_servo.md) from `start` through the via-points to the goal,
    or None for the constant goal of Section VI-B. A `goal` other than the configured one ends the path instead."""
    tr = cfg.trajectory
    if tr.path == "none":
        return None
    s = cfg.scenario
    path = path_from_offsets(start, [*tr.via_points, (*s.goal_translation, *s.goal_rotation_deg)], tr.times or None,
                             tr.duration)
    if goal is not None:
        path = PosePath(path.poses[:-1] + (goal,), path.times)
    return path


def goal_conditioning(cfg, goal: Pose, legs, p_CA: np.ndarray) -> float:
    """sigma_min / sigma_max of the stacked N^T (eq. 27, 29) at the goal, with the servoed legs."""
    q, _ = inverse_kinematics(cfg.geometry, goal)
    u_d = desired_leg_directions(cfg.geometry, cfg.camera, goal)
    idx = list(legs)
    N_T = stack_rows(interaction_matrices_N(interaction_matrices_M(u_d[idx], p_CA[idx], q[idx]), u_d[idx]))
    s = np.linalg.svd(N_T, compute_uv=False)
    return float(s[-1] / s[0])


def check_scenario(cfg, start: Pose, goal: Pose, legs, p_CA: np.ndarray, camera: str = "geometric") -> float:
    """Raise a LegvisionError naming the cause if the run cannot work; return N^T's rcond at the goal.

    Checks both poses (stroke, three servoed legs seen, N^T not singular) and, for `camera` "rendered",
    the gain and plant step against the rendered rate (build_config checks the configured camera's).
    """
    if camera == "rendered":
        c = cfg.camera_settings
        unstable = cfg.unstable_reason(c.rendered_rate_hz)
        if unstable and not cfg.controller.allow_unstable:
            raise ConfigError(f"{unstable.replace(' Hz', ' Hz (camera.rendered_rate_hz)', 1)}; set "
                              "controller.allow_unstable = true to run it anyway")
        if cfg.simulation.time_step > 1.0 / c.rendered_rate_hz:
            raise ConfigError(f"simulation.time_step ({cfg.simulation.time_step} s) exceeds the rendered camera period "
                              f"({1.0 / c.rendered_rate_hz:.4g} s = 1/camera.rendered_rate_hz)")
    g = cfg.geometry
    for name, pose in (("start", start), ("goal", goal)):
        q, _ = inverse_kinematics(g, pose)
        if not within_stroke(g, q):
            i = int(np.argmax(np.maximum(g.stroke_min - q, q - g.stroke_max)))
            raise KinematicsError(
                f"{name} pose is outside the workspace: leg {i} would need {q[i]:.4f} m, "
                f"stroke [{g.stroke_min}, {g.stroke_max}] m"
            )
        seen = np.any([observe_legs(g, model, pose).visible for model in cfg.camera_models], axis=0)
        n_seen = int(seen[list(legs)].sum())
        if n_seen < 3:
            who = "the cameras together see" if len(cfg.camera_models) > 1 else "the camera sees"
            raise VisibilityError(f"{who} only {n_seen} of the servoed legs {list(legs)} at the {name} pose (three needed)")
    rcond_start = goal_conditioning(cfg, start, legs, p_CA)
    if rcond_start < SINGULAR_RCOND:
        raise KinematicsError(
            f"singular start: the interaction matrix N^T of legs {list(legs)} is rank-deficient at the start pose "
            f"(sigma_min/sigma_max = {rcond_start:.1e} < {SINGULAR_RCOND:g}); the servo could not move the platform"
        )
    rcond = goal_conditioning(cfg, goal, legs, p_CA)
    if rcond < SINGULAR_RCOND:
        raise KinematicsError(
            f"singular goal: the interaction matrix N^T of legs {list(legs)} is rank-deficient there "
            f"(sigma_min/sigma_max = {rcond:.1e})"
        )
    path = scenario_path(cfg, start, goal)
    if path is not None:
        check_path(g, cfg.camera, path, legs, p_CA, cfg.trajectory.min_rcond)
    return rcond


def transient_log_slope(times: np.ndarray, values: np.ndarray, margin: float = 10.0) -> float | None:
    """Slope of log(values) before they reach their floor (the median of the last quarter): with noise,
    E^T E decays at -2 lambda until the measurement noise floor, then stays there."""
    floor = float(np.median(values[-max(1, len(values) // 4):]))
    below = np.nonzero(values < margin * floor)[0]
    end = int(below[0]) if below.size else len(values)
    return fitted_log_slope(times[:end], values[:end])


def fitted_log_slope(times: np.ndarray, values: np.ndarray) -> float | None:
    """Least-squares slope of log(values) against time (1/s), over samples above FIT_FLOOR."""
    keep = np.isfinite(values) & (values > FIT_FLOOR)
    if keep.sum() < 2:
        return None
    return float(np.polyfit(times[keep], np.log(values[keep]), 1)[0])


@dataclass
class ClosedLoopDiagram:
    """The built diagram and the handles the run needs (`build_closed_loop`)."""

    diagram: object
    hexapod: object  # diagrams.plant.ActuatedHexapod
    desired: DesiredLegDirections
    controller: LegServoController
    camera: LegCamera | None  # the geometric camera (None with the rendered one)
    rendered: object  # diagrams.rendered_camera.RenderedLegCamera or None
    structure: tuple  # run_structure(cfg, camera) of the configuration it was built for
    rate_hz: float  # camera = controller rate
    latency_s: float  # controller update delay after each camera sample
    logged: dict  # name -> OutputPort, every signal sampled by `run_and_log`
    visualizer: object = None  # MeshcatVisualizer or None
    cameras: LegCameras | None = None  # every camera (diagrams/leg_cameras.py); camera/rendered above are camera 0's


def run_structure(cfg, camera: str | None) -> tuple:
    """What a built closed loop fixes: camera kinds, robot, [[camera]] tables, servoed legs, joint sensors, plant
    settings, the control law and its limits, a configured path, the legs' drive and friction.
    Two configurations with the same structure can share one diagram (noise, seed, gain, goal, duration differ per run)."""
    s = cfg.settings
    c, sc = s.controller, s.scenario
    law = (c.law, c.stroke_margin, c.min_singularity, c.singularity_measure, c.qp_solver) if c.law == "qp" else ("classic",)
    # A configured path is built into the diagram, with its start and goal.
    path = ((s.trajectory, sc.start_translation, sc.start_rotation_deg, sc.goal_translation, sc.goal_rotation_deg)
            if s.trajectory.path != "none" else ("none",))
    return (tuple(camera_kinds(cfg, camera)), s.robot, s.camera, tuple(c.legs), c.use_joint_sensors, s.simulation, law,
            path, s.drive, s.friction)


def camera_label(kinds) -> str:
    """summary.json's "camera": the kind of every camera, or "mixed"."""
    return kinds[0] if len(set(kinds)) == 1 else "mixed"


def show_leg_camera(meshcat, camera, target_W, path: str = "leg_camera", set_view: bool = True) -> None:
    """Draw a leg camera (a box along its optical axis) at `path`; with set_view, view the scene from behind its shoulder."""
    X_WC = camera.X_WC.to_drake()
    meshcat.SetObject(f"{path}/body", Box(0.06, 0.05, 0.09), Rgba(0.15, 0.35, 0.8, 1.0))
    meshcat.SetTransform(f"{path}/body", X_WC @ RigidTransform([0.0, 0.0, -0.045]))
    meshcat.SetObject(f"{path}/lens", Box(0.03, 0.03, 0.02), Rgba(0.05, 0.05, 0.05, 1.0))
    meshcat.SetTransform(f"{path}/lens", X_WC @ RigidTransform([0.0, 0.0, 0.01]))
    if not set_view:
        return
    R = camera.X_WC.R
    eye = camera.X_WC.p - 0.3 * R[:, 2] + 0.8 * R[:, 0] + np.array([0.0, 0.0, 0.4])
    meshcat.SetCameraPose(eye, target_W)


def fused_loop_reason(cfg, kinds, path, rate: float, latency: float) -> str | None:
    """Why this loop needs the separate camera, estimator, desired directions and controller systems, or None when the
    fused LegVisionServo (systems/leg_vision_servo.py) computes the same samples: one geometric camera without
    self-occlusions, fusion or faults, sampled on the tick (phase 0), the classic law towards a fixed goal, and no
    plant step between a tick and the controller's update (the camera period a multiple of the plant step, the latency
    shorter than a step), so that sampling at the update time sees the state LegCamera sees 1e-5 s after the tick."""
    c, dt = cfg.camera_settings, cfg.simulation.time_step
    steps = (1.0 / rate) / dt
    reasons = (
        (list(kinds) != ["geometric"], "not one geometric camera"),
        (needs_fusion(cfg), "camera fusion or faults"),
        (c.model_occlusions, "the self-occlusion model"),
        (c.phase_s != 0.0, "a camera phase"),
        (cfg.controller.law != "classic", f"the {cfg.controller.law} law"),
        (path is not None, "a trajectory"),
        (abs(steps - round(steps)) > 1e-9 * steps or latency >= dt,
         "plant steps between the camera sample and the controller update"),
    )
    return next((why for bad, why in reasons if bad), None)


def default_fused(cfg, camera: str | None = None) -> bool:
    """Whether `build_closed_loop(cfg, camera=camera)` (and so `simulate`) runs the fused LegVisionServo."""
    kinds = camera_kinds(cfg, camera)
    rate = camera_rate(cfg.camera_settings, kinds[0])
    start = cfg.start_pose()
    path = scenario_path(cfg, start, scenario_poses(cfg)[1])
    return fused_loop_reason(cfg, kinds, path, rate, min(CONTROLLER_LATENCY_S, 0.25 / rate)) is None


def pose_and_leg_lengths(hexapod) -> MatrixGain:
    """The platform's quaternion and position and the six leg lengths (13), selected from the plant state (C++)."""
    plant = hexapod.plant
    start = plant.get_body(hexapod.platform_body_index).floating_positions_start()
    selection = np.zeros((13, plant.num_multibody_states()))
    selection[np.arange(7), start + np.arange(7)] = 1.0
    selection[7 + np.arange(6), [j.position_start() for j in hexapod.prismatic_joints]] = 1.0
    return MatrixGain(selection)


def build_closed_loop(cfg, goal: Pose | None = None, p_CA: np.ndarray | None = None, camera: str | None = None,
                      meshcat=None, start: Pose | None = None, R_C0C=None, fused: bool | None = None) -> ClosedLoopDiagram:
    """Plant + actuation + cameras + estimator (or fusion) + desired directions + controller (+ Meshcat), wired.

    The servoed legs and joint sensors come from `cfg`; the default context's per-run parameters
    too (gain schedule, noise, seed), with `goal` (default: the scenario's) and `p_CA`, the ^cA_i the
    controller uses (default: the true ones), and R_C0C, the camera rotations the fusion uses (default:
    the true ones). `new_run_context` sets them for another run. camera: "geometric"/"rendered" makes
    every camera that kind; None: each camera's camera.kind.
    fused: None uses the fused LegVisionServo where it computes the same samples (`fused_loop_reason`), the separate
    systems elsewhere; False always the separate systems; True the fused one or a ConfigError naming why not.
    Either way the ClosedLoopDiagram has the same logged signals and context setters.
    """
    kinds = camera_kinds(cfg, camera)
    ctrl = cfg.controller
    legs = check_leg_selection(ctrl.legs)
    use_joint_sensors = ctrl.use_joint_sensors

    g = cfg.geometry
    goal = scenario_poses(cfg)[1] if goal is None else goal
    p_CA = cfg.p_CA_true if p_CA is None else p_CA
    path = scenario_path(cfg, start if start is not None else cfg.start_pose(), goal)
    rate = camera_rate(cfg.camera_settings, kinds[0])
    latency = min(CONTROLLER_LATENCY_S, 0.25 / rate)
    reason = fused_loop_reason(cfg, kinds, path, rate, latency) if fused is not False else "not asked for"
    if fused and reason is not None:
        raise ConfigError(f"the fused camera and servo system cannot run this loop: {reason}")
    builder = DiagramBuilder()
    hexapod = add_actuated_hexapod(builder, cfg)
    if reason is None:
        servo = builder.AddNamedSystem("leg_vision_servo", LegVisionServo(
            g, cfg.camera, goal, p_CA, ctrl.gain_schedule(), cfg.noise_deg, camera_seed(cfg.seed, 0), legs,
            use_joint_sensors, rate_hz=rate, latency_s=latency))
        state = builder.AddNamedSystem("pose_and_leg_lengths", pose_and_leg_lengths(hexapod))
        builder.Connect(hexapod.plant.get_state_output_port(), state.get_input_port(0))
        builder.Connect(state.get_output_port(0), servo.GetInputPort("pose_and_leg_lengths"))
        camera_ports = {name: servo.GetOutputPort(name) for name in ("leg_edges", "leg_visibility", "leg_edges_pixels")}
        cameras = LegCameras(kinds, [servo], [None], [], servo, rate, camera_ports)
        desired = controller = cam = servo
        rendered = None
    else:
        cameras = add_leg_cameras(builder, hexapod, cfg, camera, start, R_C0C)
        cam, rendered = cameras.geometric[0], cameras.rendered[0]
        if path is None:
            desired = builder.AddNamedSystem("desired_leg_directions", DesiredLegDirections(g, cfg.camera, goal))
        else:
            desired = builder.AddNamedSystem("desired_leg_directions", DesiredLegTrajectory(g, cfg.camera, path))
        limits = ServoLimits(g.stroke_min, g.stroke_max, ctrl.stroke_margin, cfg.robot.max_leg_speed, 1.0 / rate,
                             ctrl.min_singularity)
        controller = builder.AddNamedSystem("leg_servo_controller", LegServoController(
            p_CA, g, ctrl.gain_schedule(), legs, use_joint_sensors, rate_hz=rate, latency_s=latency,
            law=ctrl.law, limits=limits, qp_solver=ctrl.qp_solver, singularity_measure=ctrl.singularity_measure))
        builder.Connect(cameras.leg_directions_output, controller.GetInputPort("leg_directions"))
        builder.Connect(cameras.leg_validity_output, controller.GetInputPort("leg_validity"))
        builder.Connect(desired.GetOutputPort("desired_leg_directions"), controller.GetInputPort("desired_leg_directions"))
        if path is not None and cfg.trajectory.feed_forward:
            builder.Connect(desired.GetOutputPort("desired_leg_direction_rates"),
                            controller.GetInputPort("desired_leg_direction_rates"))
        if use_joint_sensors or ctrl.law == "qp":  # the qp law's stroke band needs the encoders
            builder.Connect(hexapod.leg_lengths_output, controller.GetInputPort("leg_lengths"))
    builder.Connect(controller.GetOutputPort("leg_velocity_command"), hexapod.command_input)
    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(builder, hexapod.scene_graph, meshcat,
                                                    MeshcatVisualizerParams(publish_period=1.0 / 30.0))
        for k, model in enumerate(cfg.camera_models):
            show_leg_camera(meshcat, model, np.asarray(cfg.camera_settings.target, dtype=float),
                            "leg_camera" if k == 0 else f"leg_camera_{k}", set_view=k == 0)
    logged = {**cameras.logged,
              "leg_directions": cameras.leg_directions_output, "leg_validity": cameras.leg_validity_output,
              **{name: controller.GetOutputPort(name) for name in
                 ("leg_velocity_command", "servo_error", "camera_twist", "servo_status", "qp_status")},
              "leg_lengths": hexapod.leg_lengths_output, "leg_setpoints": hexapod.actuation.integrator.get_output_port()}
    return ClosedLoopDiagram(builder.Build(), hexapod, desired, controller, cam, rendered, run_structure(cfg, camera),
                             rate, latency, logged, visualizer, cameras)


def new_run_context(loop: ClosedLoopDiagram, cfg, goal: Pose | None = None, p_CA: np.ndarray | None = None,
                    R_C0C=None):
    """A fresh root context of `loop.diagram` with one run's goal (default: the scenario's), ^cA_i estimate
    (default: the true ones), gain schedule, noise amplitude and seed (from `cfg`), and with several cameras
    the camera rotations in C0 of the fusion (default: as built).

    Raises ConfigError when `cfg` needs another diagram (a different `run_structure`).
    """
    if (loop.structure[0],) + run_structure(cfg, None)[1:] != loop.structure:
        raise ConfigError("this closed-loop diagram was built for another robot, camera, leg selection or plant "
                          "settings than the configuration of the run")
    context = loop.diagram.CreateDefaultContext()
    goal = scenario_poses(cfg)[1] if goal is None else goal
    loop.desired.set_goal(loop.desired.GetMyMutableContextFromRoot(context), goal)
    controller_context = loop.controller.GetMyMutableContextFromRoot(context)
    loop.controller.set_p_CA_estimate(controller_context, cfg.p_CA_true if p_CA is None else p_CA)
    loop.controller.set_gain(controller_context, cfg.controller.gain_schedule())
    for k, cam in enumerate(loop.cameras.geometric if loop.cameras is not None else [loop.camera]):
        if cam is not None:
            cam.set_noise(cam.GetMyMutableContextFromRoot(context), cfg.noise_deg, camera_seed(cfg.seed, k))
    if R_C0C is not None:
        fusion = loop.cameras.estimator
        if not hasattr(fusion, "set_camera_rotations"):
            raise ConfigError("camera rotations apply to a loop with several cameras")
        fusion.set_camera_rotations(fusion.GetMyMutableContextFromRoot(context), R_C0C)
    return context


def divergence(geometry, pose: Pose, q: np.ndarray, violation: float) -> str | None:
    """Why the sampled state shows a run that blew up, or None (thresholds above)."""
    if not (np.all(np.isfinite(pose.p)) and np.all(np.isfinite(pose.R)) and np.all(np.isfinite(q))
            and np.isfinite(violation)):
        return "non-finite state"
    if violation > DIVERGED_CONSTRAINT_M:
        return f"ball constraints open by {1e3 * violation:.3g} mm (tolerance {1e3 * DIVERGED_CONSTRAINT_M:g} mm)"
    out = np.maximum(geometry.stroke_min - q, q - geometry.stroke_max)
    if np.max(out) > DIVERGED_STROKE_M:
        i = int(np.argmax(out))
        return (f"leg {i} at {q[i]:.4f} m, outside its stroke [{geometry.stroke_min}, {geometry.stroke_max}] m "
                f"by more than {1e3 * DIVERGED_STROKE_M:g} mm")
    reach = geometry.stroke_max + float(np.max(np.linalg.norm(geometry.p_WA, axis=1))) + float(
        np.max(np.linalg.norm(geometry.p_EB, axis=1)))
    if pose.p[2] < 0.0 or np.linalg.norm(pose.p) > reach:
        return f"platform left the workspace (at {np.round(pose.p, 4).tolist()} m)"
    return None


def sound_state_test(geometry):
    """A fast test (scalars) that a sampled state is none of `divergence`'s cases, with margins: fn(pose, q, violation)
    -> True when sound; when False, `divergence` decides (and names the cause)."""
    q_low, q_high = geometry.stroke_min - 0.5 * DIVERGED_STROKE_M, geometry.stroke_max + 0.5 * DIVERGED_STROKE_M
    reach = 0.999 * (geometry.stroke_max + float(np.max(np.linalg.norm(geometry.p_WA, axis=1))) + float(
        np.max(np.linalg.norm(geometry.p_EB, axis=1))))

    def sound(pose: Pose, q: np.ndarray, violation: float) -> bool:
        x, y, z = (float(v) for v in pose.p)
        # a sum of finite numbers is finite (the state's numbers are far below overflow)
        finite = math.isfinite(x + y + z + float(pose.R.sum()) + float(q.sum()) + violation)
        return (finite and violation <= 0.5 * DIVERGED_CONSTRAINT_M and q_low <= float(q.min())
                and float(q.max()) <= q_high and z > 0.0 and math.sqrt(x * x + y * y + z * z) <= reach)

    return sound


@dataclass
class ClosedLoopRun:
    """What `run_and_log` recorded: one row per camera sample, and the timings."""

    times: np.ndarray
    signals: dict  # name -> (n, size), plus constraint_violation and actuation_tracking_error (n,)
    platform_poses: list
    wall_time_s: float  # inside Simulator.AdvanceTo
    cpu_time_s: float  # the same, process CPU time
    wall_time_with_logging_s: float
    meshcat_html: str | None
    diverged: str | None = None  # why the run was stopped early (`divergence`), None if it ran to the end
    diverged_at_s: float | None = None


def run_and_log(loop: ClosedLoopDiagram, start: Pose, duration: float, progress: bool = False,
                realtime_rate: float | None = None, meshcat=None, record_html: bool = False,
                context=None) -> ClosedLoopRun:
    """Simulate from `start` for `duration` s, sampling every logged port once per camera period.

    context: a root context of loop.diagram (`new_run_context`); default the diagram's default context.
    """
    hexapod = loop.hexapod
    context = loop.diagram.CreateDefaultContext() if context is None else context
    simulator = Simulator(loop.diagram, context)
    if realtime_rate is not None:
        simulator.set_target_realtime_rate(float(realtime_rate))
    hexapod.set_initial_pose(context, start)
    for rendered in loop.cameras.rendered if loop.cameras is not None else [loop.rendered]:
        if rendered is not None:
            rendered.initialize(context, start)
    # The pixel lines are a function of the logged edges (LegCamera.edges_to_pixels): computed after the run, so the
    # Python between two samples stays small (it slows the plant's next steps, docs/performance.md).
    after = {name: port for name, port in loop.logged.items()
             if name.startswith("leg_edges_pixels") and hasattr(port.get_system(), "edges_to_pixels")}
    sampled = {name: port for name, port in loop.logged.items() if name not in after}
    port_contexts = {name: port.get_system().GetMyContextFromRoot(context) for name, port in sampled.items()}
    period = 1.0 / loop.rate_hz
    n = int(np.floor(duration / period + 1e-9)) + 1
    rows = {name: np.empty((n, port.size())) for name, port in sampled.items()}
    rows["constraint_violation"], rows["actuation_tracking_error"] = np.empty(n), np.empty(n)
    times, poses = period * np.arange(n), []
    recording = loop.visualizer is not None and record_html
    if recording:
        loop.visualizer.StartRecording()
    loop_start = time.perf_counter()
    simulator.Initialize()
    wall, cpu, diverged = 0.0, 0.0, None
    sound = sound_state_test(hexapod.geometry)
    bar = progress_bar(n, "simulate", progress, unit="sample")
    for k in range(n):
        start_cpu = time.process_time()  # before the wall clock: process_time itself is not the simulation's time
        start_wall = time.perf_counter()
        # Read just after the controller's update of sample k (it happens loop.latency_s after).
        simulator.AdvanceTo(times[k] + 2 * loop.latency_s)
        wall += time.perf_counter() - start_wall
        cpu += time.process_time() - start_cpu
        for name, port in sampled.items():
            rows[name][k] = port.Eval(port_contexts[name])
        poses.append(hexapod.platform_pose(context))
        rows["constraint_violation"][k] = hexapod.constraint_violation(context, poses[-1])
        rows["actuation_tracking_error"][k] = np.max(np.abs(hexapod.actuation.target(context) - rows["leg_lengths"][k]))
        if not sound(poses[-1], rows["leg_lengths"][k], rows["constraint_violation"][k]):
            diverged = divergence(hexapod.geometry, poses[-1], rows["leg_lengths"][k], rows["constraint_violation"][k])
        if diverged is not None:
            n = k + 1
            times, rows = times[:n], {name: v[:n] for name, v in rows.items()}
            break
        bar.update()
    bar.close()
    for name, port in after.items():
        suffix = name[len("leg_edges_pixels"):]
        edges, visibility = rows[f"leg_edges{suffix}"], rows[f"leg_visibility{suffix}"]
        rows[name] = np.array([port.get_system().edges_to_pixels(e, v) for e, v in zip(edges, visibility)]).reshape(n, -1)
    total_wall = time.perf_counter() - loop_start
    html = None
    if recording:
        loop.visualizer.StopRecording()
        loop.visualizer.PublishRecording()
        html = meshcat.StaticHtml()
    return ClosedLoopRun(times, rows, poses, wall, cpu, total_wall, html, diverged,
                         float(times[-1]) if diverged else None)


def simulate_closed_loop(cfg, *, p_CA_estimate=None, camera: str | None = None, R_C0C=None, meshcat=None,
                         goal: Pose | None = None, record_html: bool = False, progress: bool = False,
                         realtime_rate: float | None = None, loop: ClosedLoopDiagram | None = None) -> ClosedLoopResult:
    """Run the leg-direction servo (eq. 32) on the multibody hexapod, with the settings of `cfg`.

    Args:
        cfg: the configuration (noise, gain, legs, duration, ...: `cfg.with_overrides` changes them).
        p_CA_estimate: the ^cA_i the controller uses (6, 3); default the true ones.
        camera: "geometric" (exact edges + noise model) or "rendered" (VTK images + edge tracker) for every
            camera; None: each camera's camera.kind.
        R_C0C: several cameras: their rotations in C0 (K, 3, 3) the fusion uses, e.g. a calibration's; default the true ones.
        goal: default cfg.goal_pose of the home pose.
        record_html: with meshcat, a standalone Meshcat recording in result.meshcat_html.
        progress: report the simulated time on stderr.
        realtime_rate: pace the simulation, e.g. 1.0 to watch it live in Meshcat.
        loop: a diagram from `build_closed_loop` with the same `run_structure` (built with `meshcat`
            if one is given) to run again with this run's parameters; default: build one.
    """
    ctrl = cfg.controller
    noise_deg, duration, gain, seed = cfg.noise_deg, cfg.scenario.duration, ctrl.gain, cfg.seed
    legs = check_leg_selection(ctrl.legs)
    use_joint_sensors = ctrl.use_joint_sensors
    true_p_CA = cfg.p_CA_true
    p_CA = true_p_CA if p_CA_estimate is None else np.asarray(p_CA_estimate, dtype=float).reshape(6, 3)
    start, default_goal = scenario_poses(cfg)
    goal = default_goal if goal is None else goal
    rcond = check_scenario(cfg, start, goal, legs, p_CA, camera)
    schedule = ctrl.gain_schedule()
    if loop is None:
        loop = build_closed_loop(cfg, goal, p_CA, camera, meshcat, start)
    elif loop.structure[0] != tuple(camera_kinds(cfg, camera)):
        raise ConfigError(f"this closed-loop diagram has the {camera_label(loop.structure[0])} camera, "
                          f"not the {camera_label(camera_kinds(cfg, camera))} one")
    several = len(cfg.cameras) > 1 or loop.cameras.grabbers
    context = new_run_context(loop, cfg, goal, p_CA, R_C0C if several else None)
    u_desired_C = loop.desired.u_desired_C(loop.desired.GetMyContextFromRoot(context))
    run = run_and_log(loop, start, duration, progress, realtime_rate, meshcat, record_html, context)
    n = len(run.times)
    leg_error_sq = np.sum(run.signals["servo_error"].reshape(n, 6, 3) ** 2, axis=2)
    result = ClosedLoopResult(run.times, leg_error_sq, leg_error_sq.sum(axis=1), run.signals["leg_lengths"],
                              run.signals["leg_velocity_command"], run.platform_poses, {}, run.signals, goal, start,
                              u_desired_C, run.meshcat_html, getattr(loop.desired, "path", None))
    simulated = duration + 2 * loop.latency_s
    result.summary = summarize(cfg, result, dict(
        gain=gain, adaptive_gain=schedule.adaptive, noise_deg=noise_deg, duration_s=duration, legs=list(legs),
        use_joint_sensors=use_joint_sensors, seed=seed, camera=camera_label(loop.structure[0]), camera_rate_hz=loop.rate_hz,
        **camera_summary(cfg, loop, run.signals),
        calibrated_p_CA=p_CA_estimate is not None,
        p_CA_estimate_error_max_mm=float(1e3 * np.max(np.linalg.norm(p_CA - true_p_CA, axis=1))),
        goal_rcond=rcond, time_step_s=cfg.simulation.time_step, law=ctrl.law,
        stroke_margin_m=ctrl.stroke_margin if ctrl.law == "qp" else None,
        wall_time_s=run.wall_time_s, real_time_factor=simulated / run.wall_time_s,
        wall_time_with_logging_s=run.wall_time_with_logging_s, cpu_time_s=run.cpu_time_s,
        cpu_real_time_factor=simulated / max(run.cpu_time_s, 1e-9),
        status="diverged" if run.diverged else "done", reason=run.diverged, diverged_at_s=run.diverged_at_s,
    ))
    unstable = cfg.unstable_reason(loop.rate_hz)
    if unstable and run.diverged is None and not result.summary["converged"]:
        result.summary.update(status="diverged", reason=f"{unstable}; did not converge")
    return result


def camera_summary(cfg, loop: ClosedLoopDiagram, signals: dict) -> dict:
    """summary.json's camera keys: count, names, kinds, rates, and per camera the legs it saw (mean, min over samples)."""
    K = len(cfg.cameras)
    if "legs_seen_per_camera" in signals:
        seen = signals["legs_seen_per_camera"].reshape(-1, K, 6).sum(axis=2)
    else:
        seen = signals["leg_validity"].sum(axis=1)[:, None]
    kinds = loop.structure[0]
    return {"cameras": K, "camera_names": list(cfg.camera_names), "camera_kinds": list(kinds),
            "camera_rates_hz": [c.rendered_rate_hz if kind == "rendered" else c.rate_hz for c, kind in zip(cfg.cameras, kinds)],
            "legs_seen_per_camera": {name: {"mean": float(seen[:, k].mean()), "min": int(seen[:, k].min())}
                                     for k, name in enumerate(cfg.camera_names)}}


def tail_errors(times: np.ndarray, poses, goal: Pose, fraction: float = TAIL_FRACTION) -> dict:
    """Mean and max platform position (mm) and orientation (deg) error over the samples with t >= (1 - fraction) t_end."""
    keep = np.asarray(times) >= times[-1] * (1.0 - fraction) - 1e-9
    tail = [X for X, k in zip(poses, keep) if k]
    position = 1e3 * np.array([np.linalg.norm(X.p - goal.p) for X in tail])
    orientation = np.rad2deg([rotation_angle_between(X.R, goal.R) for X in tail])
    return {"tail_start_s": float(np.asarray(times)[keep][0]),
            "tail_mean_position_error_mm": float(position.mean()), "tail_max_position_error_mm": float(position.max()),
            "tail_mean_orientation_error_deg": float(orientation.mean()),
            "tail_max_orientation_error_deg": float(orientation.max())}


def convergence_time(times: np.ndarray, poses, goal: Pose, position_mm: float = CONVERGED_MM,
                     orientation_deg: float | None = CONVERGED_DEG) -> float | None:
    """First sample time after which the platform stays within position_mm and orientation_deg of the goal
    (orientation_deg None: position only); None if it is not there at the end."""
    ok = np.array([np.linalg.norm(X.p - goal.p) * 1e3 < position_mm
                   and (orientation_deg is None or np.rad2deg(rotation_angle_between(X.R, goal.R)) < orientation_deg)
                   for X in poses])
    if not ok[-1]:
        return None
    bad = np.nonzero(~ok)[0]
    return float(times[bad[-1] + 1]) if bad.size else float(times[0])


def stroke_and_law_summary(cfg, result: ClosedLoopResult) -> dict:
    """Stroke use, leg speeds, the law's status and the QP's solve time; tracking errors along a configured path."""
    g = cfg.geometry
    q, times = result.leg_lengths, result.times
    period = float(times[1] - times[0]) if len(times) > 1 else 0.0
    margin = np.minimum(q - g.stroke_min, g.stroke_max - q).min(axis=1)
    status = ServoStatus(result.signals["servo_status"].T).code
    names = {STATUS_OK: "ok", STATUS_TOO_FEW_LEGS: "safe_stop_too_few_legs", STATUS_SINGULAR: "safe_stop_singular",
             STATUS_BLOCKED: "blocked_by_constraints"}
    out = {
        "time_at_stroke_limit_s": float(period * np.count_nonzero(margin < AT_STOP_M)),
        "min_stroke_margin_mm": float(1e3 * margin.min()),
        "max_actual_leg_speed_m_s": float(np.max(np.abs(np.diff(q, axis=0))) / period) if period else 0.0,
        "blocked_samples": int(np.count_nonzero(status == STATUS_BLOCKED)),
        "final_servo_status": names.get(float(status[-1]), str(status[-1])),
        "convergence_time_s": convergence_time(times, result.platform_poses, result.goal, cfg.scenario.settled_position_mm,
                                               cfg.scenario.settled_orientation_deg),
    }
    if cfg.controller.law == "qp":
        qp = QpStatus(result.signals["qp_status"][1:].T)  # row 0 is the initial state, before any update
        out.update(qp_solver=cfg.controller.qp_solver, qp_solve_time_ms_median=float(1e3 * np.median(qp.solve_time_s)),
                   qp_solve_time_ms_max=float(1e3 * np.max(qp.solve_time_s)),
                   qp_active_constraint_samples=int(np.count_nonzero(qp.active > 0)))
    if result.path is not None:
        along = times <= result.path.duration + 1e-9
        targets = [result.path.state(t)[0] for t in times[along]]
        poses = [X for X, k in zip(result.platform_poses, along) if k]
        pos = 1e3 * np.array([np.linalg.norm(X.p - T.p) for X, T in zip(poses, targets)])
        ori = np.rad2deg([rotation_angle_between(X.R, T.R) for X, T in zip(poses, targets)])
        out.update(path_duration_s=result.path.duration, feed_forward=cfg.trajectory.feed_forward,
                   tracking_max_position_error_mm=float(pos.max()),
                   tracking_rms_position_error_mm=float(np.sqrt(np.mean(pos**2))),
                   tracking_max_orientation_error_deg=float(ori.max()),
                   tracking_rms_orientation_error_deg=float(np.sqrt(np.mean(ori**2))))
    return out


def drive_summary(cfg, result: ClosedLoopResult) -> dict:
    """The legs' drive and friction, and their stick-slip in the run (models/stick_slip.py)."""
    d, f = cfg.drive, cfg.friction
    out = {"position_loop": d.position_loop, "coulomb_friction_n": f.coulomb_n, "viscous_friction_ns_per_m": f.viscous_ns_per_m}
    if d.position_loop == "analog":
        out.update(setpoint_rate_hz=d.setpoint_rate_hz, position_loop_kp_n_per_m=d.kp_n_per_m,
                   position_loop_force_limit_n=d.force_limit_n)
    return {**out, **stick_slip(result.times, result.leg_lengths, result.signals["leg_setpoints"], cfg.controller.legs,
                                   (cfg.geometry.stroke_min, cfg.geometry.stroke_max))}


def summarize(cfg, result: ClosedLoopResult, run: dict) -> dict:
    """The summary.json (docs/simulate.md): final errors, decay rate, run parameters, constraint and stroke checks."""
    g = cfg.geometry
    final, goal = result.platform_poses[-1], result.goal
    servoed = run["legs"]
    expected = None if run["adaptive_gain"] else -2.0 * run["gain"]
    slope = fitted_log_slope(result.times, result.E_sq)
    status = ServoStatus(result.signals["servo_status"].T).code
    q = result.leg_lengths
    position_mm = float(1e3 * np.linalg.norm(final.p - goal.p))
    orientation_deg = float(np.rad2deg(rotation_angle_between(final.R, goal.R)))
    tol = cfg.scenario
    return {
        "scenario": cfg.scenario.name,
        "converged": bool(position_mm <= tol.converged_position_mm and orientation_deg <= tol.converged_orientation_deg),
        "convergence_tolerance": {"position_mm": tol.converged_position_mm, "orientation_deg": tol.converged_orientation_deg},
        "final_position_error_mm": position_mm,
        "final_orientation_error_deg": orientation_deg,
        "final_error_norm_sq": float(result.E_sq[-1]),
        **tail_errors(result.times, result.platform_poses, goal),
        **stroke_and_law_summary(cfg, result),
        "fitted_decay_rate": slope,
        "fitted_decay_rate_before_floor": transient_log_slope(result.times, result.E_sq),
        "expected_decay_rate": expected,
        "decay_rate_ratio": None if slope is None or expected is None else slope / expected,
        "leg_decay_rates": [fitted_log_slope(result.times, result.leg_error_sq[:, i]) if i in servoed else None
                            for i in range(6)],
        **{k: run[k] for k in ("gain", "noise_deg", "duration_s", "wall_time_s", "real_time_factor")},
        "constraint_violation_max_m": float(np.max(result.signals["constraint_violation"])),
        "stroke_ok": bool(np.all(within_stroke(g, q, tol=1e-6))),
        **drive_summary(cfg, result),
        "leg_length_range_m": [float(q.min()), float(q.max())],
        "max_leg_speed_m_s": float(np.max(np.abs(result.leg_velocity_command))),
        "actuation_tracking_error_max_m": float(np.max(result.signals["actuation_tracking_error"])),
        "safe_stop_samples": int(np.count_nonzero(status == STATUS_TOO_FEW_LEGS)),
        "singular_samples": int(np.count_nonzero(status == STATUS_SINGULAR)),
        "min_valid_legs": int(result.signals["leg_validity"].sum(axis=1).min()),
        "samples": int(len(result.times)),
        **{k: v for k, v in run.items() if k not in ("gain", "noise_deg", "duration_s", "wall_time_s", "real_time_factor")},
        "start_position_m": result.start.p, "goal_position_m": goal.p, "final_position_m": final.p,
        "config": cfg.source,
    }
