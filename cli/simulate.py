"""`legvision simulate`: the closed-loop leg-direction servo of Section VI-B in Drake, with figures and Meshcat."""
from __future__ import annotations

from legvision.cli.common import floats, parse_legs

HELP = "run the closed-loop visual servo (2006 paper, Section VI-B) on the multibody hexapod"
DESCRIPTION = (
    "Build plant + leg velocity actuation + camera + leg-direction estimator + servo controller, start "
    "with all legs at minimum length and servo to the goal (default: 10 cm up the platform z axis and "
    "15 deg about its x axis). Writes into --out: summary.json, signals.npz (every logged signal), "
    "leg_errors.png (Fig. 7), joint_velocities.png (Fig. 8), trajectories.png (Fig. 9) and "
    "meshcat_recording.html (a standalone Meshcat replay); with rendered cameras also camera_frame_*.png "
    "(the tracked edges drawn over the camera image) and camera_servo.gif (the servo seen by the camera), per rendered camera. "
    "Several cameras: [[camera]] tables in --config (docs/multi_camera.md). Exit 2 with one line for a goal outside "
    "the workspace, a singular goal, fewer than three legs or bad input."
)


def _num(value) -> str:
    return "n/a" if value is None else f"{value:.4f}"


def add_arguments(p):
    p.add_argument("--scenario", choices=("section-vi-b", "experiment"), default=None,
                   help="a preset: section-vi-b (the defaults) or experiment (Section VI-E: 15 Hz camera, the analog "
                        "position loop with 50 Hz setpoints, joint friction, the adaptive gain, Fig. 11's goal; "
                        "docs/experiment.md); it wins over --config, --set and the flags below win over it")
    p.add_argument("--noise-deg", type=float, metavar="DEG", help="edge noise amplitude, Section VI-A (default: config noise.amplitude_deg)")
    p.add_argument("--duration", type=float, metavar="S", help="simulated time (default: config scenario.duration = 10 s)")
    p.add_argument("--gain", type=float, metavar="LAMBDA", help="lambda of eq. (28) (default: config controller.gain)")
    p.add_argument("--adaptive", action="store_true", help="ViSP-style adaptive gain lambda(||E||_inf) with the config's gain_zero, gain_inf, slope_zero")
    p.add_argument("--legs", metavar="I,J,K", help="servoed legs, at least three (default: config controller.legs)")
    p.add_argument("--no-joint-sensors", action="store_true", help="use q_med instead of the encoders in eq. (27)")
    p.add_argument("--seed", type=int, help="noise seed (default: config noise.seed)")
    p.add_argument("--calibration", metavar="FILE", help="servo with the ^cA_i of this calibration file (legvision calibrate) instead of the true ones")
    p.add_argument("--camera", choices=("geometric", "rendered"), default=None,
                   help="make every configured camera geometric (exact edges + noise model) or rendered (VTK images + "
                        "edge tracker, slow); default: each camera's camera.kind (geometric)")
    p.add_argument("--camera-rate", type=float, metavar="HZ", help="camera 0's (and the controller's) rate (default: config camera.rate_hz = 50, or rendered_rate_hz = 15 for a rendered camera)")
    p.add_argument("--goal-translation", metavar="X,Y,Z", help="goal offset in the start platform frame, m (default: config, 0,0,0.1)")
    p.add_argument("--goal-rotation-deg", metavar="R,P,Y", help="goal roll, pitch, yaw relative to the start, deg (default: config, 15,0,0; negative values as -15,0,0)")
    p.add_argument("--compare", metavar="SECTION.KEY=V1,V2", help="run once per value (e.g. controller.law=classic,qp or "
                   "trajectory.feed_forward=true,false): each run's results in DIR/<value>/, their leg lengths against "
                   "the stops in DIR/leg_lengths.png and the summaries side by side in DIR/compare.json (no Meshcat)")
    p.add_argument("--out", metavar="DIR", default="results/simulate", help="output folder (default: %(default)s)")
    p.add_argument("--json", action="store_true", help="print summary.json on stdout")
    p.add_argument("--no-html", action="store_true", help="skip the Meshcat recording (faster)")
    p.add_argument("--no-media", action="store_true", help="with --camera rendered: skip the annotated frames and the GIF")
    p.add_argument("--record", metavar="FILE.mcap|FILE.db3|DIR", help="with --camera rendered: also write the run as a "
                   "recording (images, camera info, encoder lengths; recording.distortion, recording.jpeg_quality) with "
                   "its ground truth beside it, for 'legvision track --input' (docs/recordings.md)")
    p.add_argument("--meshcat", action="store_true", help="serve the live Meshcat view: print its URL, run at real-time speed, keep serving (with the replay) until Ctrl-C")
    p.add_argument("--meshcat-host", metavar="HOST", default=None,
                   help="interface the Meshcat server listens on (default: localhost only; Meshcat has no "
                        "authentication, so another host is served with a warning)")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")


def shorthand_overrides(args, kind: str = "geometric") -> list[tuple[str, str, object]]:
    """The command's own flags as configuration overrides (they win over --config and --set); `kind`: camera 0's,
    whose rate --camera-rate sets."""
    rate_key = "rendered_rate_hz" if kind == "rendered" else "rate_hz"
    flags = [("noise", "amplitude_deg", args.noise_deg), ("scenario", "duration", args.duration),
             ("controller", "gain", args.gain), ("noise", "seed", args.seed), ("camera", rate_key, args.camera_rate),
             ("controller", "adaptive", True if args.adaptive else None),
             ("controller", "use_joint_sensors", False if args.no_joint_sensors else None),
             ("controller", "legs", parse_legs(args.legs) if args.legs is not None else None),
             ("scenario", "goal_translation",
              floats(args.goal_translation, 3, "--goal-translation") if args.goal_translation is not None else None),
             ("scenario", "goal_rotation_deg",
              floats(args.goal_rotation_deg, 3, "--goal-rotation-deg") if args.goal_rotation_deg is not None else None)]
    return [(section, key, value) for section, key, value in flags if value is not None]


LOCAL_HOSTS = ("localhost", "127.0.0.1", "::1")
# Summary line printed on stderr when a run's goal is nearly singular (threshold of N^T's rcond).
NEAR_SINGULAR_RCOND = 1e-4


def make_meshcat(host: str | None, live: bool):
    """A Meshcat server on `host` (default localhost): Drake's default listens on every interface.

    Drake's Meshcat always runs its server, even when only the recording (StaticHtml) is wanted.
    """
    import logging
    import sys

    from pydrake.geometry import Meshcat, MeshcatParams

    if not live:
        logging.getLogger("drake").setLevel(logging.WARNING)  # no "Meshcat listening" line when only the recording is wanted
    host = host or "localhost"
    if host not in LOCAL_HOSTS:
        print(f"simulate: warning: Meshcat serves {host} without authentication", file=sys.stderr, flush=True)
    params = MeshcatParams()
    params.host = host
    return Meshcat(params)


def check_memory(cfg, camera: str) -> None:
    """Refuse a run whose logged samples (or rendered frames) cannot fit in the memory available."""
    from legvision.models.config import camera_rate_hz
    from legvision.models.limits import check_fits

    c = cfg.camera_settings
    rate = c.rendered_rate_hz if camera == "rendered" else camera_rate_hz(c)
    samples = cfg.scenario.duration * rate + 1
    check_fits(samples * SAMPLE_BYTES, f"{samples:.3g} logged samples", "scenario.duration")
    if camera == "rendered":
        check_fits(c.width * c.height * PIXEL_BYTES, f"a {c.width} x {c.height} rendered image", "camera.width/camera.height")


# Memory a logged camera sample takes (every port, the platform pose; measured about 1.5 kB), and a
# rendered pixel (RGBA, depth, label and the grey and annotated copies), with a margin.
SAMPLE_BYTES = 4096
PIXEL_BYTES = 64


def write_results(out, result, summary: dict, cfg, write_html: bool = True) -> None:
    """summary.json, signals.npz, the three figures and the Meshcat recording into `out`, each atomically."""
    import io

    import numpy as np

    from legvision.diagrams.figures import save_figures
    from legvision.models.io import write_bytes_atomic, write_json_atomic, write_text_atomic

    out.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    np.savez_compressed(buf, times=result.times, leg_error_sq=result.leg_error_sq, E_sq=result.E_sq,
                        platform_R=np.array([X.R for X in result.platform_poses]),
                        platform_p=np.array([X.p for X in result.platform_poses]),
                        **result.signals)
    write_bytes_atomic(out / "signals.npz", buf.getvalue())
    save_figures(result, cfg, out)
    if result.meshcat_html is not None and write_html:
        write_text_atomic(out / "meshcat_recording.html", result.meshcat_html)
    write_json_atomic(out / "summary.json", summary)


COMPARED_KEYS = ("final_position_error_mm", "final_orientation_error_deg", "convergence_time_s", "time_at_stroke_limit_s",
                 "min_stroke_margin_mm", "max_leg_speed_m_s", "max_actual_leg_speed_m_s", "final_servo_status",
                 "blocked_samples", "fitted_decay_rate", "fitted_decay_rate_before_floor", "decay_rate_ratio",
                 "qp_solve_time_ms_median", "tracking_max_position_error_mm", "tracking_rms_position_error_mm",
                 "tracking_max_orientation_error_deg", "tracking_rms_orientation_error_deg", "real_time_factor")


def parse_compare(text: str) -> tuple[str, list[str]]:
    """'controller.law=classic,qp' -> ('controller.law', ['classic', 'qp'])."""
    from legvision.models.errors import ConfigError

    key, sep, values = text.partition("=")
    names = [v.strip() for v in values.split(",") if v.strip()]
    if not sep or "." not in key or len(names) < 2:
        raise ConfigError(f"--compare {text!r}: expected SECTION.KEY=V1,V2[,...] (two values at least)")
    return key.strip(), names


def run_comparison(args, cfg, p_CA, out) -> int:
    """--compare: one run per value, each written into out/<value>/, then the leg-length figure and compare.json."""
    import sys

    from legvision.analysis.constrained_servo import leg_length_figure
    from legvision.diagrams.closed_loop import check_scenario, scenario_poses, simulate_closed_loop
    from legvision.models.io import to_json_text, write_json_atomic

    key, values = parse_compare(args.compare)
    configs = {v: cfg.with_overrides([f"{key}={v}"]) for v in values}  # every value checked before any run
    for c in configs.values():
        start, goal = scenario_poses(c)
        check_scenario(c, start, goal, c.controller.legs, c.p_CA_true if p_CA is None else p_CA)
    results, table = {}, {}
    for value, c in configs.items():
        print(f"simulate: {key} = {value}", file=sys.stderr, flush=True)
        result = simulate_closed_loop(c, p_CA_estimate=p_CA, camera=args.camera, progress=True)
        write_results(out / value, result, dict(result.summary, calibration_file=args.calibration), c, write_html=False)
        results[f"{key} = {value}"] = result
        table[value] = {k: result.summary.get(k) for k in COMPARED_KEYS}
    margins = [c.controller.stroke_margin for c in configs.values() if c.controller.law == "qp"]
    leg_length_figure(results, cfg, out / "leg_lengths.png", margins[0] if margins else None)
    write_json_atomic(out / "compare.json", {"key": key, "runs": table, "config": cfg.source})
    if args.json:
        print(to_json_text(table), end="")
    else:
        for value, row in table.items():
            conv = row["convergence_time_s"]
            print(f"{key} = {value}: final {row['final_position_error_mm']:.4f} mm, {row['final_orientation_error_deg']:.5f} deg; "
                  f"converged at {'never' if conv is None else f'{conv:.2f} s'}; {row['time_at_stroke_limit_s']:.2f} s at a stop; "
                  f"min stroke margin {row['min_stroke_margin_mm']:.2f} mm; status {row['final_servo_status']}")
        print(f"results in {out}/ (leg_lengths.png, compare.json)")
    return 0


def run(args) -> int:
    import sys
    import time
    from pathlib import Path

    from legvision.cli.common import claim_output_folder
    from legvision.models.calibration_file import check_calibration_cameras, load_calibration
    from legvision.models.errors import ConfigError
    from legvision.models.io import to_json_text

    from legvision.cli.common import preset_config

    cfg = preset_config(args.config, args.set, args.scenario)
    cfg = cfg.with_overrides(shorthand_overrides(args, args.camera or cfg.camera_settings.kind))
    p_CA, R_C0C = None, None
    if args.calibration:
        calibration = load_calibration(args.calibration, cfg)
        p_CA = calibration["p_CA"]
        R_C0C = [X.R for X in check_calibration_cameras(args.calibration, calibration, len(cfg.cameras))]
    out = Path(args.out)
    if args.record:
        from legvision.cli.recorded import check_record_path

        if args.camera != "rendered":
            raise ConfigError("--record writes the rendered camera's images: use it with --camera rendered")
        check_record_path(args.record)
    claim_output_folder(out, args)  # writable (tried, so it also holds for root and /proc), locked, this run's
    check_memory(cfg, args.camera)

    from legvision.diagrams.closed_loop import check_scenario, scenario_poses, simulate_closed_loop

    if args.compare:
        return run_comparison(args, cfg, p_CA, out)
    # Fail fast (one line, nothing written, no server started) on an impossible scenario.
    start, goal = scenario_poses(cfg)
    rcond = check_scenario(cfg, start, goal, cfg.controller.legs, cfg.p_CA_true if p_CA is None else p_CA,
                           camera=args.camera)
    if rcond < NEAR_SINGULAR_RCOND:
        print(f"simulate: warning: the goal is nearly singular (N^T sigma_min/sigma_max = {rcond:.1e} < "
              f"{NEAR_SINGULAR_RCOND:g}): expect leg speeds at their limit", file=sys.stderr, flush=True)
    meshcat = None
    if args.meshcat or not args.no_html:
        meshcat = make_meshcat(args.meshcat_host, live=args.meshcat)
        if args.meshcat:
            print(f"Meshcat live view: {meshcat.web_url()} (open it now; the run starts in 3 s, in real time)",
                  file=sys.stderr, flush=True)
            time.sleep(3.0)
    result = simulate_closed_loop(
        cfg, p_CA_estimate=p_CA, camera=args.camera, R_C0C=R_C0C, meshcat=meshcat, record_html=meshcat is not None,
        progress=not args.quiet,
        realtime_rate=1.0 if args.meshcat else None,
    )
    summary = dict(result.summary, calibration_file=args.calibration)
    try:
        write_results(out, result, summary, cfg, write_html=not args.no_html)
        rendered = [k for k, kind in enumerate(result.summary["camera_kinds"]) if kind == "rendered"]
        if rendered and not args.no_media:
            from legvision.analysis.render_media import write_servo_media

            print("simulate: rendering the annotated frames and camera_servo*.gif", file=sys.stderr, flush=True)
            for k in rendered:
                write_servo_media(cfg, result, out, camera_index=k)
    except OSError as exc:
        raise ConfigError(f"cannot write the results into {out}: {exc.strerror or exc}") from None
    if args.record:
        from legvision.models.progress import progress_callback
        from legvision.analysis.recordings import record_servo_run

        print(f"simulate: recording the run into {args.record}", file=sys.stderr, flush=True)
        record_servo_run(cfg, result, args.record,
                         progress=progress_callback("simulate --record", not args.quiet, unit="frame"))
    if summary["status"] == "diverged":
        from legvision.models.errors import EXIT_DIVERGED

        if args.json:
            print(to_json_text(summary), end="")
        at = summary.get("diverged_at_s")
        when = f" at t = {at:.3f} s" if at is not None else ""
        print(f"legvision simulate: diverged{when}: {summary['reason']}; summary.json and the signals up to then "
              f"in {out}/", file=sys.stderr)
        return EXIT_DIVERGED
    if not summary["converged"]:
        tol = summary["convergence_tolerance"]
        print(f"simulate: warning: did not converge: final error {summary['final_position_error_mm']:.3g} mm, "
              f"{summary['final_orientation_error_deg']:.3g} deg (tolerance {tol['position_mm']:g} mm, "
              f"{tol['orientation_deg']:g} deg)", file=sys.stderr)
    if args.json:
        print(to_json_text(summary), end="")
    else:
        s = summary
        print(f"final error: {s['final_position_error_mm']:.4f} mm, {s['final_orientation_error_deg']:.5f} deg; "
              f"E^T E = {s['final_error_norm_sq']:.3e}; fitted slope {_num(s['fitted_decay_rate'])} /s "
              f"(expected {_num(s['expected_decay_rate'])}); real-time factor {s['real_time_factor']:.1f}")
        print(f"constraint violation max {1e6 * s['constraint_violation_max_m']:.3f} um; stroke ok: {s['stroke_ok']}; "
              f"{s['time_at_stroke_limit_s']:.2f} s at a stop; law {s['law']}, status {s['final_servo_status']}"
              + (f", QP median {s['qp_solve_time_ms_median']:.3f} ms" if "qp_solve_time_ms_median" in s else "")
              + f"; results in {out}/")
    if args.meshcat:
        print("serving Meshcat (the recording replays in the browser); Ctrl-C to stop", file=sys.stderr, flush=True)
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    return 0
