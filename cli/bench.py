"""`legvision bench`: real-time factors of the closed loop and of the bare plant, time per control step."""
from __future__ import annotations

HELP = "benchmark: real-time factors (closed loop, bare plant, plant alone), control step, refined calibration, scans, batched loop"
DESCRIPTION = (
    "Runs the default Section VI-B scenario (no Meshcat), the bare plant (plant + actuation, zero "
    "command) and the plant alone (constant desired state, no Python system) for --duration simulated seconds, "
    "best of --repeat runs, and times one control step of each LeafSystem (camera sample, direction estimate, "
    "servo update, and the fused LegVisionServo's step that simulate runs by default). Then (docs/performance.md): "
    "the refined calibration against its reference implementation "
    "(--refined-reps data sets), the D_inv and N^T singularity scans (--scan-resolution), the batched kinematic "
    "loop (--batched-runs runs) and its agreement with the Drake loop on the same seeds (--agreement-seeds). "
    "Prints a table, or JSON with --json; --out DIR also writes DIR/bench.json. Uses one core; the ratios "
    "(same run) hold on a busy machine, the absolute speeds do not."
)


def add_arguments(p):
    p.add_argument("--duration", type=float, metavar="S", help="simulated seconds per run (default: config scenario.duration = 10 s)")
    p.add_argument("--repeat", type=int, default=1, metavar="N", help="runs of each benchmark; the fastest is reported (default: %(default)s)")
    p.add_argument("--steps", type=int, default=500, metavar="N", help="calls per LeafSystem timing (default: %(default)s)")
    p.add_argument("--rendered", type=int, default=0, metavar="FRAMES",
                   help="also time render + tracking of the rendered camera over FRAMES frames along the "
                        "default path, region of interest on (about 0.1 s per frame; default: skip)")
    p.add_argument("--refined-reps", type=int, default=5, metavar="N",
                   help="data sets for the refined calibration against its reference (default: %(default)s)")
    p.add_argument("--scan-resolution", type=int, default=7, metavar="N",
                   help="grid values per axis of the timed scans, N^6 poses (default: %(default)s)")
    p.add_argument("--batched-runs", type=int, default=1000, metavar="N",
                   help="runs of the batched kinematic loop, at the scenario's duration (default: %(default)s)")
    p.add_argument("--agreement-seeds", type=int, default=4, metavar="N",
                   help="seeds run in both the Drake and the batched loop for their agreement (default: %(default)s)")
    p.add_argument("--noise-deg", type=float, default=0.05, metavar="DEG",
                   help="noise of the refined calibration, batched loop and agreement runs (default: %(default)s)")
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
    from legvision.analysis.bench import (
        batched_agreement,
        benchmark_bare_plant,
        benchmark_batched_loop,
        benchmark_plant_only,
        benchmark_refined_calibration,
        benchmark_rendered_frames,
        benchmark_scans,
        measure_actuation,
        time_control_step,
    )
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
    for flag in ("refined_reps", "scan_resolution", "batched_runs", "agreement_seeds"):
        if getattr(args, flag) < 1:
            raise ConfigError(f"--{flag.replace('_', '-')} must be at least 1, got {getattr(args, flag)}")
    if not (math.isfinite(args.noise_deg) and args.noise_deg >= 0):
        raise ConfigError(f"--noise-deg must be a non-negative angle, got {args.noise_deg}")
    if args.out:
        claim_output_folder(args.out, args)
    closed, bare, alone = None, None, None
    cpu = {"closed": math.inf, "bare": math.inf, "alone": math.inf}  # best CPU time of each (the machine may be shared)
    # compiles (or loads from numba's cache) the fused loop's kernel before anything is timed
    simulate_closed_loop(cfg.with_overrides([("scenario", "duration", 0.04)]))
    for k in range(args.repeat):
        sys.stderr.write(f"bench: closed loop, run {k + 1}/{args.repeat} ({duration:g} s simulated)\n")
        s = simulate_closed_loop(cfg.with_overrides([("scenario", "duration", duration)])).summary
        if closed is None or s["wall_time_s"] < closed["wall_time_s"]:
            closed = s
        cpu["closed"] = min(cpu["closed"], s["cpu_time_s"])
        sys.stderr.write(f"bench: bare plant, run {k + 1}/{args.repeat}\n")
        b = benchmark_bare_plant(cfg, duration)
        if bare is None or b["wall_time_s"] < bare["wall_time_s"]:
            bare = b
        cpu["bare"] = min(cpu["bare"], b["cpu_time_s"])
        sys.stderr.write(f"bench: plant alone, run {k + 1}/{args.repeat}\n")
        a = benchmark_plant_only(cfg, duration)
        if alone is None or a["wall_time_s"] < alone["wall_time_s"]:
            alone = a
        cpu["alone"] = min(cpu["alone"], a["cpu_time_s"])
    sys.stderr.write("bench: LeafSystem control step timings\n")
    steps = time_control_step(cfg, args.steps)
    sys.stderr.write(f"bench: refined calibration, {args.refined_reps} data sets, fast and reference\n")
    refined = benchmark_refined_calibration(cfg, args.refined_reps, args.noise_deg)
    sys.stderr.write(f"bench: singularity scans, {args.scan_resolution ** 6} poses\n")
    scans = benchmark_scans(cfg, args.scan_resolution)
    sys.stderr.write(f"bench: batched loop, {args.batched_runs} runs of {duration:g} s\n")
    batched = benchmark_batched_loop(cfg, args.batched_runs, args.noise_deg, duration)
    sys.stderr.write(f"bench: batched loop against the Drake loop, {args.agreement_seeds} seeds\n")
    agreement = batched_agreement(cfg, args.agreement_seeds, args.noise_deg, duration)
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
        "plant_only_wall_time_s": alone["wall_time_s"],
        "plant_step_ms": alone["time_per_step_ms"],
        **steps,
        "closed_loop_over_bare_plant": closed["wall_time_s"] / bare["wall_time_s"],
        "bare_plant_over_plant_only": bare["wall_time_s"] / alone["wall_time_s"],
        "control_step_over_plant_step": steps["control_step_ms"] / alone["time_per_step_ms"],
        "closed_loop_over_bare_plant_cpu": cpu["closed"] / cpu["bare"],
        "bare_plant_over_plant_only_cpu": cpu["bare"] / cpu["alone"],
        "control_step_over_plant_step_cpu": steps["control_step_cpu_ms"] / (1e3 * cpu["alone"] / round(duration / closed["time_step_s"])),
        "closed_loop_cpu_time_s": cpu["closed"],
        "bare_plant_cpu_time_s": cpu["bare"],
        "plant_only_cpu_time_s": cpu["alone"],
        "refined_speedup": refined["speedup"],
        "scan_dinv_poses_per_s": scans["dinv_poses_per_s"],
        "scan_n_poses_per_s": scans["n_poses_per_s"],
        "scan_dinv_poses_per_s_cpu": scans["dinv_cpu_poses_per_s"],
        "scan_n_poses_per_s_cpu": scans["n_cpu_poses_per_s"],
        "batched_runs_per_s": batched["runs_per_s"],
        "batched_agreement_tail_E_sq_max_rel_diff": agreement["tail_E_sq_max_rel_diff"],
        "refined_calibration": refined,
        "scans": scans,
        "batched_loop": batched,
        "batched_agreement": agreement,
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
        print(f"per control step: fused {steps['fused_control_step_ms']:.3f} ms; separate systems: camera "
              f"{steps['camera_sample_ms']:.3f} ms + estimator {steps['direction_estimate_ms']:.3f} ms + controller "
              f"{steps['servo_update_ms']:.3f} ms = {steps['separate_control_step_ms']:.3f} ms; simulate runs the "
              f"{'fused' if steps['control_step_fused'] else 'separate'} one ({steps['control_step_ms']:.3f} ms); "
              f"closed-loop overhead over the bare plant {result['closed_loop_overhead_per_control_step_ms']:.3f} ms")
        if result["qp"]:
            q = result["qp"]
            print(f"qp law: real-time factor {q['closed_loop_real_time_factor']:.1f} (wall time x{q['wall_time_ratio_to_classic']:.2f} "
                  f"the classic law's); {q['solver']} {q['solve_time_ms_median']:.3f} ms median per update "
                  f"(max {q['solve_time_ms_max']:.3f} ms)")
            for name, v in q["solvers"].items():
                print(f"  {name}: {v['solve_ms_median_with_update']:.3f} ms median, {v['iterations_median']:.0f} iterations, "
                      f"leg speeds within {v['max_leg_speed_error_m_s']:.1e} m/s of scipy's bounded least squares")
        print(f"plant alone ({duration:g} s): {result['plant_only_wall_time_s']:.3f} s wall, {result['plant_step_ms']:.3f} ms per step; "
              f"closed loop / bare plant {result['closed_loop_over_bare_plant']:.2f}, bare plant / plant alone "
              f"{result['bare_plant_over_plant_only']:.2f}, control step / plant step {result['control_step_over_plant_step']:.2f}")
        print(f"in CPU time: closed loop / bare plant {result['closed_loop_over_bare_plant_cpu']:.2f}, bare plant / plant alone "
              f"{result['bare_plant_over_plant_only_cpu']:.2f}, control step / plant step "
              f"{result['control_step_over_plant_step_cpu']:.2f}")
        print(f"refined calibration: {refined['fast_ms_per_rep']:.1f} ms per repetition against {refined['reference_ms_per_rep']:.1f} "
              f"(reference), {refined['speedup']:.1f}x; estimates within {refined['max_estimate_difference_m']:.1e} m; RMS/CRLB "
              f"{refined['rms_over_crlb_fast']:.4f} (reference {refined['rms_over_crlb_reference']:.4f})")
        print(f"scans ({scans['poses']} poses): D_inv {scans['dinv_poses_per_s'] / 1e6:.2f} M poses/s, N^T "
              f"{scans['n_poses_per_s'] / 1e6:.2f} M/s (eigvalsh alone {scans['eigvalsh_only_poses_per_s'] / 1e6:.2f} M/s); "
              f"in CPU time {scans['dinv_cpu_poses_per_s'] / 1e6:.2f} and {scans['n_cpu_poses_per_s'] / 1e6:.2f} M/s")
        print(f"batched loop: {batched['runs']} runs of {batched['duration_s']:g} s in {batched['wall_time_s']:.2f} s "
              f"({batched['runs_per_s']:.0f} runs/s); against the Drake loop on {agreement['seeds']} seeds: tail E^T E within "
              f"{100 * agreement['tail_E_sq_max_rel_diff']:.3f} %, final position within {agreement['final_position_error_max_diff_um']:.3f} um")
        if rendered:
            t, r, k = rendered["render_plus_track_ms"], rendered["render_ms"], rendered["track_ms"]
            print(f"rendered camera ({rendered['frames']} frames, {100 * rendered['rendered_image_share_mean']:.0f} % of the "
                  f"image rendered): render + tracking {t['median']:.1f} ms median ({r['median']:.1f} + {k['median']:.1f}), "
                  f"p90 {t['p90']:.1f} ms; budget at 15 Hz 66.7 ms")
    return 0
