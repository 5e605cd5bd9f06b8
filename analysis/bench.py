"""Benchmarks: the bare plant's real-time factor, the actuation's tracking (docs/plant.md), one control step of the
closed loop, the rendered camera's render + tracking per frame, and the figures of docs/performance.md (refined
calibration against its reference implementation, singularity scans, the batched kinematic loop and its agreement
with the Drake loop)."""
from __future__ import annotations

import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from legvision.analysis.batched_loop import simulate_batched_loop
from legvision.analysis.calibration import (
    crlb_refined,
    estimate_linear,
    estimate_refined,
    estimate_refined_reference,
    extremal_configurations,
    kinematic_edges,
    partial_mask,
    rms_point_error_bound,
)
from legvision.analysis.campaign import repetition_rng
from legvision.analysis.image_noise import timing_ms
from legvision.analysis.singularity import camera_leg_directions, camera_leg_map, d_inv_gram, pose_grid, scan_measures
from legvision.analysis.stability import default_box
from legvision.diagrams.bare_plant import run_bare_plant, run_plant_only
from legvision.diagrams.closed_loop import default_fused, scenario_poses, simulate_closed_loop
from legvision.diagrams.plant import add_actuated_hexapod
from legvision.diagrams.rendered_camera import add_rendered_leg_camera
from legvision.models.camera import observe_legs
from legvision.models.hexapod import forward_kinematics, inverse_kinematics
from legvision.models.pose import Pose, pose_between
from legvision.models.so3 import angle_between, rotation_angle_between, rotation_from_rotvec, rotvec_from_rotation
from legvision.systems.desired_leg_directions import desired_leg_directions
from legvision.systems.leg_camera import LegCamera
from legvision.systems.leg_direction_estimator import LegDirectionEstimator
from legvision.systems.leg_servo_controller import LegServoController
from legvision.systems.leg_vision_servo import LegVisionServo

FULLY_VISIBLE = 0.99  # share of the tube's silhouette showing its own label


def benchmark_bare_plant(cfg, duration: float = 10.0) -> dict:
    """Real-time factor of the bare plant (plant + actuation, zero command) holding the home pose."""
    run = run_bare_plant(cfg, np.zeros(6), duration, sample_period=duration)
    steps = int(round(duration / run.time_step))
    return {
        "duration_s": float(duration),
        "time_step_s": run.time_step,
        "wall_time_s": run.wall_time_s,
        "cpu_time_s": run.cpu_time_s,
        "real_time_factor": float(duration / run.wall_time_s),
        "time_per_step_ms": 1e3 * run.wall_time_s / steps,
        "final_constraint_violation_m": float(run.constraint_violation[-1]),
        "final_leg_error_m": float(np.max(np.abs(run.leg_lengths[-1] - run.targets[-1]))),
    }


def measure_actuation(cfg, speed: float = 0.02, duration: float = 5.0) -> dict:
    """The figures of docs/plant.md: tracking, ball-constraint violation, FK agreement, first step.

    Three runs: all legs at +`speed` from home; the legs driven linearly from the home to the goal
    lengths in `duration`; the goal pose held with zero command (first-step jump, sag).
    """

    g = cfg.geometry
    goal = cfg.goal_pose()
    q_home, _ = inverse_kinematics(g, g.home_pose())
    q_goal, _ = inverse_kinematics(g, goal)
    runs = {
        "constant_speed": run_bare_plant(cfg, np.full(6, speed), duration),
        "home_to_goal": run_bare_plant(cfg, (q_goal - q_home) / duration, duration),
        "hold_goal": run_bare_plant(cfg, np.zeros(6), min(duration, 2.0), X_WE0=goal),
    }
    out = {"speed_m_per_s": speed, "duration_s": duration, "time_step_s": runs["hold_goal"].time_step}
    for name, run in runs.items():
        position, angle, seed = 0.0, 0.0, run.platform_poses[0]
        for q, X_plant in zip(run.leg_lengths[::10], run.platform_poses[::10]):
            seed = forward_kinematics(g, q, seed=seed, check_stroke=False).X_WE
            position = max(position, float(np.linalg.norm(seed.p - X_plant.p)))
            angle = max(angle, rotation_angle_between(seed.R, X_plant.R))
        out[name] = {
            "max_leg_tracking_error_m": float(np.max(np.abs(run.leg_lengths - run.targets))),
            "max_constraint_violation_m": float(run.constraint_violation.max()),
            "max_fk_position_mismatch_m": position,
            "max_fk_orientation_mismatch_deg": float(np.rad2deg(angle)),
            "first_step_platform_displacement_m": float(np.linalg.norm(run.platform_poses[1].p - run.platform_poses[0].p)),
            "leg_length_range_m": [float(run.leg_lengths.min()), float(run.leg_lengths.max())],
        }
    return out


def time_control_step(cfg, steps: int) -> dict:
    """Mean wall time (ms) of one camera sample, one direction estimate and one servo update of the separate systems,
    and of one control step of the fused LegVisionServo (camera sample + estimate + servo update in one discrete
    update), at a pose near the goal, and the same in process CPU time (`*_cpu_ms`). `control_step_ms` is the step
    `simulate` runs by default for `cfg`: the fused one where it applies (diagrams.closed_loop.default_fused), else
    the sum of the three."""
    g, cam = cfg.geometry, cfg.camera
    start, goal = scenario_poses(cfg)
    X = pose_between(start, goal, 0.5)
    obs = observe_legs(g, cam, X)
    q, _ = inverse_kinematics(g, X)

    camera = LegCamera(g, cam, 0.05, 50.0, 0, 1)
    camera_context = camera.CreateDefaultContext()
    camera.GetInputPort("body_poses").FixValue(camera_context, AbstractValue.Make([RigidTransform(), X.to_drake()]))
    estimator = LegDirectionEstimator(g, cam)
    estimator_context = estimator.CreateDefaultContext()
    estimator.GetInputPort("leg_visibility").FixValue(estimator_context, np.ones(6))
    controller = LegServoController(cam.X_CW.apply(g.p_WA), g)
    controller_context = controller.CreateDefaultContext()
    for name, value in (("leg_directions", obs.u_C.reshape(18)), ("leg_validity", np.ones(6)),
                        ("desired_leg_directions", desired_leg_directions(g, cam, goal).reshape(18)), ("leg_lengths", q)):
        controller.GetInputPort(name).FixValue(controller_context, value)

    def mean_ms(fn) -> tuple[float, float]:
        fn()
        c0, t0 = time.process_time(), time.perf_counter()
        for _ in range(steps):
            fn()
        return 1e3 * (time.perf_counter() - t0) / steps, 1e3 * (time.process_time() - c0) / steps

    edges = obs.edges.reshape(36).copy()

    def estimate():
        edges[0] += 1e-12  # a new input each call, as in the loop (invalidates the estimator's cache entry)
        estimator.GetInputPort("leg_edges").FixValue(estimator_context, edges)
        estimator.GetOutputPort("leg_directions").Eval(estimator_context)
        estimator.GetOutputPort("leg_validity").Eval(estimator_context)

    poses = AbstractValue.Make([RigidTransform(), X.to_drake()])
    lengths = q.copy()

    camera_state = camera.AllocateDiscreteVariables()

    def sample():
        camera.GetInputPort("body_poses").FixValue(camera_context, poses)
        camera.CalcForcedDiscreteVariableUpdate(camera_context, camera_state)  # one sample, as the periodic event takes it

    def servo():
        lengths[0] += 1e-12
        controller.GetInputPort("leg_lengths").FixValue(controller_context, lengths)
        controller.EvalUniquePeriodicDiscreteUpdate(controller_context)

    fused = LegVisionServo(g, cam, goal, cam.X_CW.apply(g.p_WA), 1.0, 0.05, 0)
    fused_context = fused.CreateDefaultContext()
    quaternion = RotationMatrix(X.R).ToQuaternion()
    pose_q = np.concatenate([[quaternion.w(), quaternion.x(), quaternion.y(), quaternion.z()], X.p, q])
    fused_state = fused.AllocateDiscreteVariables()

    def fused_step():
        pose_q[7] += 1e-12  # a new input each call, as in the loop
        fused.GetInputPort("pose_and_leg_lengths").FixValue(fused_context, pose_q)
        fused.CalcForcedDiscreteVariableUpdate(fused_context, fused_state)  # one control step, as the periodic update

    (camera_ms, camera_cpu), (estimator_ms, estimator_cpu), (controller_ms, controller_cpu), (fused_ms, fused_cpu) = (
        mean_ms(sample), mean_ms(estimate), mean_ms(servo), mean_ms(fused_step))
    separate_ms, separate_cpu = camera_ms + estimator_ms + controller_ms, camera_cpu + estimator_cpu + controller_cpu
    by_default = default_fused(cfg)
    return {"camera_sample_ms": camera_ms, "direction_estimate_ms": estimator_ms, "servo_update_ms": controller_ms,
            "control_step_ms": fused_ms if by_default else separate_ms,
            "camera_sample_cpu_ms": camera_cpu, "direction_estimate_cpu_ms": estimator_cpu,
            "servo_update_cpu_ms": controller_cpu, "control_step_cpu_ms": fused_cpu if by_default else separate_cpu,
            "control_step_fused": by_default, "fused_control_step_ms": fused_ms, "fused_control_step_cpu_ms": fused_cpu,
            "separate_control_step_ms": separate_ms, "separate_control_step_cpu_ms": separate_cpu}


def benchmark_rendered_frames(cfg, frames: int = 30, region_of_interest: bool = True, progress=None) -> dict:
    """Render + tracking time per frame in the closed loop's own systems (diagrams.rendered_camera).

    The plant is posed along the straight path from the start to the goal of the default scenario
    (`frames` camera frames); each frame is one periodic update of the tracker, timed as the render of
    its input image and the tracking. Also the mean angle error of the tracked h^e (eq. 15-16) and the
    share of the image rendered.
    """


    start, goal = scenario_poses(cfg)
    builder = DiagramBuilder()
    hexapod = add_actuated_hexapod(builder, cfg)
    source = builder.AddSystem(ConstantVectorSource(np.zeros(6)))
    builder.Connect(source.get_output_port(), hexapod.command_input)
    cam = add_rendered_leg_camera(builder, hexapod, cfg, start_pose=start, region_of_interest=region_of_interest)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    tracker, tracker_context = cam.tracker, cam.tracker.GetMyMutableContextFromRoot(context)
    frame = tracker.CreateDefaultContext()  # receives each frame's update
    image_port = tracker.get_input_port(0)
    w = rotvec_from_rotation(goal.R @ start.R.T)
    render_s, track_s, errors, share = [], [], [], []
    for k in range(frames):
        s = k / max(frames - 1, 1)
        X = Pose(rotation_from_rotvec(s * w) @ start.R, start.p + s * (goal.p - start.p))
        hexapod.set_initial_pose(context, X)
        t0 = time.perf_counter()
        image = image_port.Eval(tracker_context)
        t1 = time.perf_counter()
        tracker.CalcForcedUnrestrictedUpdate(tracker_context, frame.get_mutable_state())  # tracks the (cached) image
        t2 = time.perf_counter()
        tracker_context.SetStateAndParametersFrom(frame)
        render_s.append(t1 - t0)
        track_s.append(t2 - t1)
        share.append(image.width() * image.height() / (cfg.camera.width * cfg.camera.height))
        edges = cam.leg_edges_output.Eval(tracker_context).reshape(6, 2, 3)
        valid = cam.leg_visibility_output.Eval(tracker_context) > 0.5
        exact = observe_legs(cfg.geometry, cfg.camera, X).edges
        errors += angle_between(edges[valid], exact[valid]).ravel().tolist()
        if progress:
            progress(k + 1, frames)
    return {"frames": frames, "region_of_interest": region_of_interest,
            "render_ms": timing_ms(render_s), "track_ms": timing_ms(track_s),
            "render_plus_track_ms": timing_ms(np.array(render_s) + np.array(track_s)),
            "rendered_image_share_mean": float(np.mean(share)),
            "tracked_edges": len(errors), "angle_error_deg_mean": float(np.degrees(np.mean(errors))) if errors else None}


def benchmark_plant_only(cfg, duration: float = 10.0) -> dict:
    """The MultibodyPlant alone (constant desired state, no Python system) over `duration`: the floor of the bare plant."""
    wall, cpu = run_plant_only(cfg, duration, cpu_time=True)
    steps = int(round(duration / cfg.simulation.time_step))
    return {"wall_time_s": wall, "time_per_step_ms": 1e3 * wall / steps, "real_time_factor": duration / wall,
            "cpu_time_s": cpu, "cpu_time_per_step_ms": 1e3 * cpu / steps}


def benchmark_refined_calibration(cfg, reps: int = 5, noise_deg: float = 0.05, seed: int = 0) -> dict:
    """The refined estimator (analytic sparse Jacobian) against its reference implementation (central differences,
    the estimator before issue 16) on the same `reps` data sets of the 64 extremal configurations."""
    problem = extremal_configurations(cfg.geometry, cfg.camera)
    g, amp = problem.geometry, float(np.deg2rad(noise_deg))
    visible = partial_mask(problem.visible)
    seconds = {"fast": 0.0, "reference": 0.0}
    errors = {"fast": [], "reference": []}
    difference, iterations = 0.0, []
    for rep in range(reps):
        edges = kinematic_edges(problem, amp, repetition_rng(seed, rep))
        initial = estimate_linear(edges, g.leg_radius, visible)
        got = {}
        for name, fn in (("reference", estimate_refined_reference), ("fast", estimate_refined)):
            t0 = time.perf_counter()
            got[name] = fn(edges, problem.q, g.leg_radius, amp, initial=initial, p_WA_design=g.p_WA, visible=visible)
            seconds[name] += time.perf_counter() - t0
            errors[name].append(got[name].p_CA - problem.p_CA_true)
        difference = max(difference, float(np.max(np.abs(got["fast"].p_CA - got["reference"].p_CA))))
        iterations.append(got["fast"].extra["iterations"])
    bound = {"fast": crlb_refined(problem, amp), "reference": crlb_refined(problem, amp, implementation="reference")}
    ratio = {name: float(np.sqrt(np.mean(np.sum(np.array(e) ** 2, axis=-1))) / rms_point_error_bound(bound[name]))
             for name, e in errors.items()}
    return {"reps": reps, "noise_deg": noise_deg, "reference_ms_per_rep": 1e3 * seconds["reference"] / reps,
            "fast_ms_per_rep": 1e3 * seconds["fast"] / reps, "speedup": seconds["reference"] / seconds["fast"],
            "max_estimate_difference_m": difference, "iterations": iterations,
            "rms_over_crlb_fast": ratio["fast"], "rms_over_crlb_reference": ratio["reference"]}


def benchmark_scans(cfg, resolution: int = 7) -> dict:
    """Poses per second of the D_inv and N^T scans (analysis/singularity.py, its compiled kernels) over the default box,
    and of numpy's eigvalsh alone on the D_inv Gram matrices (the LAPACK floor of the numpy path the kernels replace)."""
    g, cam = cfg.geometry, cfg.camera
    R, p, _ = pose_grid(default_box(g), resolution)
    scan_measures(g, cam, R[:1], p[:1], measures=("D_inv_camera", "N_camera"))  # compiles the kernels if not cached
    legs = list(cfg.controller.legs)
    _, _, seconds = scan_measures(g, cam, R, p, measures=("D_inv_camera", "N_camera"), legs=legs)
    cpu = {}
    for m in ("D_inv_camera", "N_camera"):  # the same in process CPU time, one measure at a time
        c0 = time.process_time()
        scan_measures(g, cam, R, p, measures=(m,), legs=legs)
        cpu[m] = time.process_time() - c0
    G = d_inv_gram(camera_leg_directions(camera_leg_map(g, cam), R, p)[1], cam.X_CW.apply(g.p_WA))
    t0, c0 = time.perf_counter(), time.process_time()
    np.linalg.eigvalsh(G)
    eig, eig_cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"poses": len(p), "dinv_poses_per_s": len(p) / seconds["D_inv_camera"],
            "n_poses_per_s": len(p) / seconds["N_camera"], "eigvalsh_only_poses_per_s": len(p) / eig,
            "dinv_cpu_poses_per_s": len(p) / cpu["D_inv_camera"], "n_cpu_poses_per_s": len(p) / cpu["N_camera"],
            "eigvalsh_only_cpu_poses_per_s": len(p) / eig_cpu}


def benchmark_batched_loop(cfg, runs: int = 1000, noise_deg: float = 0.05, duration: float | None = None) -> dict:
    """`runs` runs of the kinematic loop (seeds 0..runs-1) at `noise_deg`, the scenario's duration and camera rate."""
    c = cfg.with_overrides([("noise", "amplitude_deg", noise_deg)])
    result = simulate_batched_loop(c, np.arange(runs), duration=duration)
    final = result.final_position_error_m()
    return {"runs": runs, "noise_deg": noise_deg, "duration_s": float(result.times[-1]), "samples": len(result.times),
            "wall_time_s": result.wall_time_s, "runs_per_s": runs / result.wall_time_s,
            "median_final_position_error_mm": 1e3 * float(np.median(final)),
            "median_tail_E_sq": float(np.median(result.tail_E_sq()))}


def batched_agreement(cfg, seeds: int = 4, noise_deg: float = 0.05, duration: float | None = None) -> dict:
    """The batched loop against the Drake loop on the same seeds (0..seeds-1, so the same noise draws): per seed the
    mean E^T E over the last quarter of the run and the final position error, and their largest differences."""
    c = cfg.with_overrides([("noise", "amplitude_deg", noise_deg)])
    if duration is not None:
        c = c.with_overrides([("scenario", "duration", duration)])
    batched = simulate_batched_loop(c, np.arange(seeds))
    b_tail, b_final = batched.tail_E_sq(), batched.final_position_error_m()
    d_tail, d_final = [], []
    for s in range(seeds):
        run = simulate_closed_loop(c.with_overrides([("noise", "seed", s)]))
        d_tail.append(float(np.mean(run.E_sq[-max(1, int(round(0.25 * len(run.E_sq)))):])))  # = tail_E_sq()
        d_final.append(1e-3 * run.summary["final_position_error_mm"])
    d_tail, d_final = np.array(d_tail), np.array(d_final)
    return {"seeds": seeds, "noise_deg": noise_deg, "duration_s": float(batched.times[-1]),
            "tail_E_sq_drake": d_tail.tolist(), "tail_E_sq_batched": b_tail.tolist(),
            "tail_E_sq_max_rel_diff": float(np.max(np.abs(b_tail / d_tail - 1.0))),
            "final_position_error_drake_mm": (1e3 * d_final).tolist(),
            "final_position_error_batched_mm": (1e3 * b_final).tolist(),
            "final_position_error_max_diff_um": float(1e6 * np.max(np.abs(b_final - d_final)))}
