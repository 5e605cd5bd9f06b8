"""`legvision bench`: real-time factors of the closed loop and of the bare plant, time per control step."""
from __future__ import annotations

HELP = "benchmark: real-time factor of the default closed-loop scenario and of the bare plant, time per control step"
DESCRIPTION = (
    "Runs the default Section VI-B scenario (no Meshcat) and the bare plant (plant + actuation, zero "
    "command) for --duration simulated seconds, best of --repeat runs, and times one control step of "
    "each LeafSystem (camera sample, direction estimate, servo update). Prints a table, or JSON with --json; "
    "--out FILE also writes it. Uses one core; run it on an idle machine for meaningful numbers."
)


def add_arguments(p):
    p.add_argument("--duration", type=float, metavar="S", help="simulated seconds per run (default: config scenario.duration = 10 s)")
    p.add_argument("--repeat", type=int, default=1, metavar="N", help="runs of each benchmark; the fastest is reported (default: %(default)s)")
    p.add_argument("--steps", type=int, default=500, metavar="N", help="calls per LeafSystem timing (default: %(default)s)")
    p.add_argument("--rendered", type=int, default=0, metavar="FRAMES",
                   help="also time render + tracking of the rendered camera (issue 7) over FRAMES frames along the "
                        "default path, region of interest on (about 0.1 s per frame; default: skip)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--out", metavar="FILE", help="also write the results as JSON to FILE")


def time_control_step(cfg, steps: int) -> dict:
    """Mean wall time (ms) of one camera sample, one direction estimate and one servo update, at a pose near the goal."""
    import time

    import numpy as np
    from pydrake.common.value import AbstractValue
    from pydrake.math import RigidTransform

    from legvision.diagrams.closed_loop import scenario_poses
    from legvision.models.camera import observe_legs
    from legvision.models.hexapod import inverse_kinematics
    from legvision.systems.desired_leg_directions import desired_leg_directions
    from legvision.systems.leg_camera import LegCamera
    from legvision.systems.leg_direction_estimator import LegDirectionEstimator
    from legvision.systems.leg_servo_controller import LegServoController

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

    def mean_ms(fn) -> float:
        fn()
        t0 = time.perf_counter()
        for _ in range(steps):
            fn()
        return 1e3 * (time.perf_counter() - t0) / steps

    edges = obs.edges.reshape(36).copy()

    def estimate():
        edges[0] += 1e-12  # a new input each call, as in the loop (invalidates the estimator's cache entry)
        estimator.GetInputPort("leg_edges").FixValue(estimator_context, edges)
        estimator.GetOutputPort("leg_directions").Eval(estimator_context)
        estimator.GetOutputPort("leg_validity").Eval(estimator_context)

    poses = AbstractValue.Make([RigidTransform(), X.to_drake()])
    lengths = q.copy()

    def sample():
        camera.GetInputPort("body_poses").FixValue(camera_context, poses)  # invalidates the cached update
        camera.EvalUniquePeriodicDiscreteUpdate(camera_context)

    def servo():
        lengths[0] += 1e-12
        controller.GetInputPort("leg_lengths").FixValue(controller_context, lengths)
        controller.EvalUniquePeriodicDiscreteUpdate(controller_context)

    camera_ms = mean_ms(sample)
    estimator_ms = mean_ms(estimate)
    controller_ms = mean_ms(servo)
    return {"camera_sample_ms": camera_ms, "direction_estimate_ms": estimator_ms, "servo_update_ms": controller_ms,
            "control_step_ms": camera_ms + estimator_ms + controller_ms}


def pose_between(a, b, fraction: float):
    """The pose a fraction of the way from a to b (translation and rotation vector interpolated)."""
    from legvision.models.pose import Pose
    from legvision.models.so3 import rotation_from_rotvec, rotvec_from_rotation

    w = rotvec_from_rotation(a.R.T @ b.R)
    return Pose(a.R @ rotation_from_rotvec(fraction * w), a.p + fraction * (b.p - a.p))


def run(args) -> int:
    import math
    import sys

    from legvision.diagrams.closed_loop import simulate_closed_loop
    from legvision.diagrams.plant import benchmark_bare_plant
    from legvision.models.config import load_config
    from legvision.models.errors import ConfigError
    from legvision.models.io import to_json_text, write_json_atomic
    from legvision.cli.common import check_output_file

    cfg = load_config(args.config)
    duration = float(cfg.raw["scenario"]["duration"] if args.duration is None else args.duration)
    if not (math.isfinite(duration) and duration > 0):
        raise ConfigError(f"--duration must be a positive number of seconds, got {duration}")
    if args.repeat < 1 or args.steps < 1:
        raise ConfigError(f"--repeat and --steps must be at least 1, got {args.repeat} and {args.steps}")
    if args.rendered < 0:
        raise ConfigError(f"--rendered must be a number of frames >= 0, got {args.rendered}")
    if args.out:
        check_output_file(args.out)
    closed, bare = None, None
    for k in range(args.repeat):
        sys.stderr.write(f"bench: closed loop, run {k + 1}/{args.repeat} ({duration:g} s simulated)\n")
        s = simulate_closed_loop(cfg, duration=duration).summary
        if closed is None or s["wall_time_s"] < closed["wall_time_s"]:
            closed = s
        sys.stderr.write(f"bench: bare plant, run {k + 1}/{args.repeat}\n")
        b = benchmark_bare_plant(cfg, duration)
        if bare is None or b["wall_time_s"] < bare["wall_time_s"]:
            bare = b
    sys.stderr.write("bench: LeafSystem control step timings\n")
    steps = time_control_step(cfg, args.steps)
    rendered = None
    if args.rendered:
        from legvision.analysis.image_noise import benchmark_rendered_frames

        sys.stderr.write(f"bench: rendered camera, {args.rendered} frames\n")
        rendered = benchmark_rendered_frames(cfg, frames=args.rendered)
    samples = closed["samples"]
    result = {
        "duration_s": duration,
        "time_step_s": closed["time_step_s"],
        "camera_rate_hz": closed["camera_rate_hz"],
        "closed_loop_real_time_factor": closed["real_time_factor"],
        "closed_loop_wall_time_s": closed["wall_time_s"],
        "closed_loop_cpu_real_time_factor": closed["cpu_real_time_factor"],
        "bare_plant_real_time_factor": bare["real_time_factor"],
        "bare_plant_wall_time_s": bare["wall_time_s"],
        "closed_loop_overhead_per_control_step_ms": 1e3 * (closed["wall_time_s"] - bare["wall_time_s"]) / samples,
        **steps,
        "closed_loop_final_position_error_mm": closed["final_position_error_mm"],
        "closed_loop_fitted_decay_rate": closed["fitted_decay_rate"],
        "repeat": args.repeat,
        "rendered_camera": rendered,
    }
    if args.out:
        write_json_atomic(args.out, result)
    if args.json:
        print(to_json_text(result), end="")
    else:
        print(f"closed loop ({duration:g} s, {samples} control steps): real-time factor {result['closed_loop_real_time_factor']:.1f} "
              f"({result['closed_loop_wall_time_s']:.3f} s wall; {result['closed_loop_cpu_real_time_factor']:.1f} in CPU time)")
        print(f"bare plant  ({duration:g} s, step {result['time_step_s'] * 1e3:g} ms): real-time factor "
              f"{result['bare_plant_real_time_factor']:.1f} ({result['bare_plant_wall_time_s']:.3f} s wall)")
        print(f"per control step: camera {steps['camera_sample_ms']:.3f} ms + estimator {steps['direction_estimate_ms']:.3f} ms "
              f"+ controller {steps['servo_update_ms']:.3f} ms = {steps['control_step_ms']:.3f} ms; "
              f"closed-loop overhead over the bare plant {result['closed_loop_overhead_per_control_step_ms']:.3f} ms")
        if rendered:
            t, r, k = rendered["render_plus_track_ms"], rendered["render_ms"], rendered["track_ms"]
            print(f"rendered camera ({rendered['frames']} frames, {100 * rendered['rendered_image_share_mean']:.0f} % of the "
                  f"image rendered): render + tracking {t['median']:.1f} ms median ({r['median']:.1f} + {k['median']:.1f}), "
                  f"p90 {t['p90']:.1f} ms; budget at 15 Hz 66.7 ms")
    return 0
