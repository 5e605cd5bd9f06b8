"""`legvision bench`: real-time factors of the closed loop and of the bare plant, time per control step."""
from __future__ import annotations

HELP = "benchmark: real-time factor of the default closed-loop scenario and of the bare plant, time per control step"
DESCRIPTION = (
    "Runs the default Section VI-B scenario (no Meshcat) and the bare plant (plant + actuation, zero "
    "command) for --duration simulated seconds, best of --repeat runs, and times one control step of "
    "each LeafSystem (camera sample, direction estimate, servo update). Prints a table, or JSON with --json; "
    "--out DIR also writes DIR/bench.json. Uses one core; run it on an idle machine for meaningful numbers."
)


def add_arguments(p):
    p.add_argument("--duration", type=float, metavar="S", help="simulated seconds per run (default: config scenario.duration = 10 s)")
    p.add_argument("--repeat", type=int, default=1, metavar="N", help="runs of each benchmark; the fastest is reported (default: %(default)s)")
    p.add_argument("--steps", type=int, default=500, metavar="N", help="calls per LeafSystem timing (default: %(default)s)")
    p.add_argument("--rendered", type=int, default=0, metavar="FRAMES",
                   help="also time render + tracking of the rendered camera over FRAMES frames along the "
                        "default path, region of interest on (about 0.1 s per frame; default: skip)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--actuation", action="store_true",
                   help="also measure the leg actuation's tracking, ball-constraint violation and FK agreement (docs/plant.md)")
    p.add_argument("--qp", action="store_true",
                   help="also the closed loop with controller.law=qp (its real-time factor and QP solve time per update) "
                        "and the Drake QP solvers compared, warm and cold started (docs/constrained_servo.md)")
    p.add_argument("--out", metavar="DIR", help="also write the results to DIR/bench.json")


def run(args) -> int:
    import math
    import sys

    from legvision.cli.common import claim_output_folder
    from legvision.diagrams.closed_loop import simulate_closed_loop
    from legvision.analysis.bench import benchmark_bare_plant, benchmark_rendered_frames, measure_actuation, time_control_step
    from legvision.models.config import load_config
    from legvision.models.errors import ConfigError
    from legvision.models.io import to_json_text, write_json_atomic

    cfg = load_config(args.config, args.set)
    duration = float(cfg.scenario.duration if args.duration is None else args.duration)
    if not (math.isfinite(duration) and duration > 0):
        raise ConfigError(f"--duration must be a positive number of seconds, got {duration}")
    if args.repeat < 1 or args.steps < 1:
        raise ConfigError(f"--repeat and --steps must be at least 1, got {args.repeat} and {args.steps}")
    if args.rendered < 0:
        raise ConfigError(f"--rendered must be a number of frames >= 0, got {args.rendered}")
    if args.out:
        claim_output_folder(args.out, args)
    closed, bare = None, None
    for k in range(args.repeat):
        sys.stderr.write(f"bench: closed loop, run {k + 1}/{args.repeat} ({duration:g} s simulated)\n")
        s = simulate_closed_loop(cfg.with_overrides([("scenario", "duration", duration)])).summary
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
        "actuation": None,
    }
    if args.actuation:
        sys.stderr.write("bench: actuation tracking (three bare-plant runs)\n")
        result["actuation"] = measure_actuation(cfg)
    result["qp"] = None
    if args.qp:
        from legvision.analysis.constrained_servo import compare_qp_solvers

        qp = None
        qp_cfg = cfg.with_overrides([("scenario", "duration", duration), ("controller", "law", "qp")])
        for k in range(args.repeat):
            sys.stderr.write(f"bench: closed loop with the qp law, run {k + 1}/{args.repeat}\n")
            q = simulate_closed_loop(qp_cfg).summary
            if qp is None or q["wall_time_s"] < qp["wall_time_s"]:
                qp = q
        sys.stderr.write("bench: QP solvers on the states of one path\n")
        result["qp"] = {"closed_loop_real_time_factor": qp["real_time_factor"],
                        "closed_loop_wall_time_s": qp["wall_time_s"],
                        "wall_time_ratio_to_classic": qp["wall_time_s"] / closed["wall_time_s"],
                        "solver": qp["qp_solver"], "solve_time_ms_median": qp["qp_solve_time_ms_median"],
                        "solve_time_ms_max": qp["qp_solve_time_ms_max"],
                        "final_position_error_mm": qp["final_position_error_mm"],
                        "solvers": compare_qp_solvers(cfg)}
    if args.out:
        write_json_atomic(f"{args.out}/bench.json", result)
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
        if result["qp"]:
            q = result["qp"]
            print(f"qp law: real-time factor {q['closed_loop_real_time_factor']:.1f} (wall time x{q['wall_time_ratio_to_classic']:.2f} "
                  f"the classic law's); {q['solver']} {q['solve_time_ms_median']:.3f} ms median per update "
                  f"(max {q['solve_time_ms_max']:.3f} ms)")
            for name, v in q["solvers"].items():
                print(f"  {name}: {v['solve_ms_median_with_update']:.3f} ms median, {v['iterations_median']:.0f} iterations, "
                      f"leg speeds within {v['max_leg_speed_error_m_s']:.1e} m/s of scipy's bounded least squares")
        if rendered:
            t, r, k = rendered["render_plus_track_ms"], rendered["render_ms"], rendered["track_ms"]
            print(f"rendered camera ({rendered['frames']} frames, {100 * rendered['rendered_image_share_mean']:.0f} % of the "
                  f"image rendered): render + tracking {t['median']:.1f} ms median ({r['median']:.1f} + {k['median']:.1f}), "
                  f"p90 {t['p90']:.1f} ms; budget at 15 Hz 66.7 ms")
    return 0
