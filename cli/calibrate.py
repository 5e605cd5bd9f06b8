"""`legvision calibrate`: vision-based calibration of the ^cA_i (2006 paper, Section V and VI-C)."""
from __future__ import annotations

import sys

HELP = "calibrate the base attachment points in the camera frame from the 64 extremal configurations"
DESCRIPTION = (
    "Drive the robot through its 64 extremal configurations (each leg at its lower or upper stroke "
    "limit, Section VI-C of the 2006 paper), record the leg edges with the noise of Section VI-A, and "
    "estimate the attachment points ^cA_i: 'linear' is eq. (39) per leg; 'refined' is a maximum-likelihood "
    "bundle adjustment with the encoder lengths and the rigid platform. With --reps N, a Monte Carlo "
    "campaign: each repetition is written to DIR/reps/ as it finishes, and a rerun with the same settings "
    "and --out resumes. Writes DIR/summary.json, DIR/calibration.json (the first repetition's estimate, "
    "for 'legvision simulate --calibration FILE') and prints a summary (--json: the JSON). "
    "With --camera rendered the edges are measured in Drake (VTK) images by the OpenCV leg-edge tracker "
    "instead: images and tracker are deterministic, so there is ONE repetition (DIR/reps/rep_000000.json); "
    "--reps N then sets the repetitions of the geometric camera run beside it at the matched noise "
    "amplitude (--noise-deg, default 0.03 deg, measured by 'legvision image-noise'), and DIR also gets "
    "annotated frames (calibration_frame_*.png) and calibration_configurations.gif. "
    "With several cameras ([[camera]] tables): eq. (39) per camera, each camera's pose in the first camera's "
    "frame from the shared legs, then one joint bundle adjustment over all cameras with its CRLB; "
    "calibration.json then holds the camera poses (docs/multi_camera.md)."
)


def add_arguments(p):
    p.add_argument("--method", default="linear", choices=["linear", "refined"],
                   help="estimator: linear eq. (39), or the refined bundle adjustment (default: linear)")
    p.add_argument("--noise-deg", type=float, default=None, metavar="DEG",
                   help="maximal edge rotation of the noise model, degrees (default: noise.amplitude_deg of the "
                        "configuration; with --camera rendered: the assumed image noise, default 0.03)")
    p.add_argument("--camera", choices=("geometric", "rendered"), default="geometric",
                   help="geometric: exact edges + the Section VI-A noise; rendered: VTK images + edge tracker "
                        "(one deterministic repetition, ~10 s)")
    p.add_argument("--reps", type=int, default=None, metavar="N",
                   help="Monte Carlo repetitions (default: 1); with --camera rendered: repetitions of the "
                        "geometric comparison at the matched noise (default: 50)")
    p.add_argument("--seed", type=int, default=None, help="seed; repetition r draws from a generator seeded by SeedSequence([seed, r]) (default: noise.seed)")
    p.add_argument("--out", default="results/calibration", metavar="DIR",
                   help="result folder (default: results/calibration); an existing campaign there with the same settings is resumed")
    p.add_argument("--json", action="store_true", help="print the JSON summary on stdout")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes (default: all cores; the linear method runs in-process, it is faster)")
    p.add_argument("--dask-scheduler", default=None, metavar="ADDRESS",
                   help="run the repetitions on this dask.distributed scheduler (e.g. tcp://host:8786)")
    p.add_argument("--dask-timeout", type=float, default=5.0, metavar="S",
                   help="seconds to wait for the Dask scheduler before giving up (default: 5)")
    p.add_argument("--path", default="kinematic", choices=["kinematic", "diagram"],
                   help="kinematic: poses from forward kinematics (fast); diagram: drive the Drake plant "
                        "through the configurations with leg commands and record them with the LegCamera")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    p.add_argument("--design", default=None, metavar="CRITERION",
                   help="image only --configurations N chosen by a-optimal | d-optimal (trace | determinant of the "
                        "linear CRLB, greedy + exchange), heuristic (2006: largest angles between leg directions) or random")
    p.add_argument("--configurations", type=int, default=None, metavar="N", help="number of configurations of --design")
    p.add_argument("--candidates", default="extremal", choices=("extremal", "grid"),
                   help="--design candidates: the 64 extremal configurations, or the 729 with each leg at min, middle "
                        "or max length (default: extremal)")
    p.add_argument("--design-curve", action="store_true",
                   help="instead of a campaign: every criterion at 8, 16, ..., 64 configurations (linear method, "
                        "--reps repetitions, default 100); writes DIR/design_curve.json and DIR/design_curve.png")
    p.add_argument("--input", metavar="BAG|DIR", help="calibrate from a recording (ROS 2 bag .mcap/.db3 or a recording "
                   "folder, docs/recordings.md) of a set of configurations instead of a simulation")
    p.add_argument("--record", metavar="FILE.mcap|FILE.db3|DIR", help="with --camera rendered: also write the images and "
                   "encoder lengths as a recording (recording.distortion, recording.jpeg_quality), ground truth beside it")


def run(args) -> int:
    from legvision.analysis.calibration import extremal_configurations
    from legvision.analysis.campaign import check_campaign_inputs, run_campaign
    from legvision.cli.common import claim_output_folder
    from legvision.models.calibration_file import save_calibration
    from legvision.models.config import load_config
    from legvision.models.errors import ConfigError

    cfg = load_config(args.config, args.set)
    seed = cfg.seed if args.seed is None else args.seed
    if seed < 0:
        raise ConfigError(f"--seed must be a non-negative integer, got {seed}")
    if not (args.dask_timeout > 0 and args.dask_timeout != float("inf")):
        raise ConfigError(f"--dask-timeout must be a positive number of seconds, got {args.dask_timeout}")
    if args.input:
        from legvision.cli.recorded import calibrate_input

        return calibrate_input(args, cfg)
    if args.record and args.camera != "rendered":
        raise ConfigError("--record writes the rendered images: use it with --camera rendered")
    if len(cfg.cameras) > 1:
        return run_several_cameras(args, cfg, seed)
    if args.camera == "rendered":
        if args.design or args.configurations is not None or args.design_curve:
            raise ConfigError("--design/--design-curve choose among the geometric camera's configurations; not with --camera rendered")
        return run_rendered(args, cfg, seed)
    noise_deg = cfg.noise_deg if args.noise_deg is None else args.noise_deg
    if args.design_curve:
        return run_design_curve(args, cfg, seed, noise_deg)
    reps = 1 if args.reps is None else args.reps
    check_campaign_inputs(args.method, noise_deg, reps, args.workers)
    design = None
    if args.design is not None or args.configurations is not None:
        from legvision.analysis.calibration_design import designed_problem

        problem, design = designed_problem(cfg.geometry, cfg.camera, args.design, args.configurations, args.candidates, seed, noise_deg)
    else:
        problem = extremal_configurations(cfg.geometry, cfg.camera)
    claim_output_folder(args.out, args)
    result = run_campaign(problem, args.method, noise_deg, reps, seed, out_dir=args.out,
                          workers=args.workers, dask_scheduler=args.dask_scheduler,
                          progress=not args.quiet, config_raw=cfg.as_dict(),
                          dask_timeout_s=args.dask_timeout, path=args.path, cfg=cfg)
    first = result.repetitions[0]
    save_calibration(f"{args.out}/calibration.json", first["p_CA"], args.method, noise_deg, seed, problem.n,
                     p_CA_std=first["p_CA_std"],
                     extra={"repetition": 0, "path": args.path, "configurations": list(problem.labels),
                            "seed_rule": "numpy.random.default_rng(SeedSequence([seed, repetition]).generate_state(1, uint64)[0])"},
                     cfg=cfg)
    if design is not None:
        from legvision.models.io import write_json_atomic

        result.summary["design"] = design
        write_json_atomic(f"{args.out}/summary.json", result.summary)
    _report(args, result.summary, problem)
    return 0


def run_design_curve(args, cfg, seed: int, noise_deg: float) -> int:
    """--design-curve: accuracy against the number of configurations for every design criterion."""
    from pathlib import Path

    from legvision.analysis.calibration_design import candidate_problem, design_curve, plot_design_curve
    from legvision.analysis.campaign import check_campaign_inputs
    from legvision.cli.common import claim_output_folder
    from legvision.models.io import to_json_text, write_json_atomic

    reps = 100 if args.reps is None else args.reps
    check_campaign_inputs("linear", noise_deg, reps, args.workers)
    problem = candidate_problem(cfg.geometry, cfg.camera, args.candidates)
    counts = [c for c in (8, 12, 16, 24, 32, 48, 64) if c <= problem.n]
    say = None if args.quiet else (lambda msg: sys.stderr.write(f"calibrate --design-curve: {msg}\n"))
    out = claim_output_folder(args.out, args)
    curve = design_curve(problem, counts, noise_deg, reps, seed, progress=say)
    curve["candidates"] = args.candidates
    write_json_atomic(out / "design_curve.json", curve)
    plot_design_curve(curve, out / "design_curve.png")
    if args.json:
        print(to_json_text(curve), end="")
    else:
        print(f"{'criterion':>10} {'N':>3} {'median mm':>10} {'RMS mm':>8} {'CRLB RMS mm':>12}")
        for r in curve["rows"]:
            print(f"{r['criterion']:>10} {r['configurations']:>3} {r['median_point_error_mm']:>10.3f} "
                  f"{r['rms_point_error_mm']:>8.3f} {r['crlb_rms_point_error_mm']:>12.3f}")
        print(f"wrote {out / 'design_curve.json'} and {out / 'design_curve.png'}")
    return 0


def _report(args, s: dict, problem) -> None:
    capped = s.get("repetitions_at_iteration_cap")
    if capped:
        sys.stderr.write(f"calibrate: warning: {capped} of {s['reps']} refined repetitions stopped at the iteration cap "
                         f"({s['iteration_cap']}) before converging\n")
    if args.json:
        from legvision.models.io import to_json_text

        print(to_json_text(s), end="")
    else:
        camera = "rendered images, one deterministic repetition" if args.camera == "rendered" else f"{s['reps']} repetition(s)"
        print(f"{s['method']} calibration, noise {s['noise_deg']:g} deg, {camera}, "
              f"{s['configurations_used']} configurations ({len(s['configurations_skipped'])} skipped), {args.path} path")
        if min(s["leg_observations_used"]) < s["configurations_used"]:
            print(f"  legs seen in {s['leg_observations_used']} of the {s['configurations_used']} configurations "
                  "(eq. 39 per leg: a hidden leg leaves the others)")
        print(f"  median point error {s['median_point_error_mm']:.3f} mm, RMS {s['rms_point_error_mm']:.3f} mm "
              f"(CRLB {s['crlb_rms_point_error_mm']:.3f} mm)")
        if "design" in s:
            d = s["design"]
            print(f"  design {d['criterion']}: {d['configurations']} of {d['n_candidates']} {d['candidates']} candidates "
                  f"(CRLB RMS {d['crlb_rms_point_error_mm']:.3f} mm; all candidates {d['all_candidates_crlb_rms_point_error_mm']:.3f} mm)")
        print(f"  largest component error: median over repetitions {s['median_max_component_error_mm']:.3f} mm, "
              f"worst {s['worst_component_error_mm']:.3f} mm")
        if args.camera == "rendered":
            g = s["geometric_at_matched_noise"]
            print(f"  legs tracked in {s['configurations_tracked_per_leg']} of {s['configurations_used']} configurations "
                  f"(all six in {s['configurations_with_all_legs_tracked']})")
            print(f"  geometric camera at {g['noise_deg']:g} deg, {g['reps']} repetitions: median point error "
                  f"{g['median_point_error_mm']:.3f} mm, RMS {g['rms_point_error_mm']:.3f} mm, "
                  f"largest component median {g['median_max_component_error_mm']:.3f} mm")
        print(f"  wall time {s['wall_time_s']:.2f} s ({s['backend']}); results in {args.out}/ "
              f"(summary.json, calibration.json, reps/{', frames' if args.camera == 'rendered' else ''})")
    for lab, why in problem.skipped:
        sys.stderr.write(f"skipped configuration {lab}: {why}\n")


def run_rendered(args, cfg, seed: int) -> int:
    """--camera rendered: one calibration from tracked image edges, beside the geometric camera (Section VI-C)."""
    from pathlib import Path

    from legvision.analysis.calibration import extremal_configurations
    from legvision.analysis.campaign import campaign_manifest, check_campaign_inputs, prepare_campaign_dir, rep_path
    from legvision.models.progress import progress_callback
    from legvision.analysis.rendered_calibration import RENDERED_MATCHED_NOISE_DEG, calibrate_from_images
    from legvision.analysis.render_media import TrackedFramesRecorder
    from legvision.cli.common import claim_output_folder
    from legvision.diagrams.posed_legs_scene import PosedLegsScene
    from legvision.models.calibration_file import save_calibration
    from legvision.models.errors import ConfigError
    from legvision.models.io import write_json_atomic

    noise_deg = RENDERED_MATCHED_NOISE_DEG if args.noise_deg is None else args.noise_deg
    geometric_reps = 50 if args.reps is None else args.reps
    check_campaign_inputs(args.method, noise_deg, geometric_reps, args.workers)
    if args.path != "kinematic":
        raise ConfigError("--camera rendered renders the configurations posed kinematically; --path diagram is not supported with it")
    if args.dask_scheduler:
        raise ConfigError("--camera rendered runs one deterministic repetition in-process; --dask-scheduler does not apply")
    if args.reps is not None and args.reps > 1 and not args.quiet:
        sys.stderr.write(f"calibrate: rendered images are deterministic, one repetition; --reps {args.reps} "
                         "applies to the geometric comparison\n")
    problem = extremal_configurations(cfg.geometry, cfg.camera)
    out = claim_output_folder(args.out, args)
    manifest = campaign_manifest(problem, args.method, noise_deg, seed, cfg.as_dict(), "rendered")
    if (out / "campaign.json").exists():
        prepare_campaign_dir(out, manifest, 0)  # refuses a folder holding another campaign (writes nothing)
    scene = PosedLegsScene(cfg)
    recorder = TrackedFramesRecorder(cfg, out, problem.n, scene.observed_length, problem.labels)
    if args.record:
        from legvision.analysis.recordings import CalibrationRecorder
        from legvision.cli.recorded import check_record_path

        check_record_path(args.record)
        recorder = CalibrationRecorder(cfg, args.record, problem, then=recorder)
    progress = progress_callback("calibrate rendered", not args.quiet, unit="configuration")
    summary, rep = calibrate_from_images(cfg, problem, args.method, noise_deg, seed, geometric_reps,
                                         progress=progress, on_frame=recorder, scene=scene)
    prepare_campaign_dir(out, manifest, 0)  # only now: a failed run leaves no folder behind
    recorder.finish()
    if args.record:
        recorder.then.finish()
    write_json_atomic(rep_path(out, 0), rep)
    write_json_atomic(out / "summary.json", summary)
    save_calibration(out / "calibration.json", rep["p_CA"], args.method, noise_deg, seed, problem.n,
                     p_CA_std=rep["p_CA_std"],
                     extra={"repetition": 0, "camera": "rendered", "path": "kinematic",
                            "configurations": list(problem.labels),
                            "configurations_tracked_per_leg": summary["configurations_tracked_per_leg"]},
                     cfg=cfg)
    _report(args, summary, problem)
    return 0


def run_several_cameras(args, cfg, seed: int) -> int:
    """Several cameras: the calibration from the legs of analysis/inter_camera.py, --reps repetitions."""
    from pathlib import Path

    import numpy as np

    from legvision.analysis.inter_camera import calibration_campaign, multi_camera_configurations
    from legvision.cli.common import claim_output_folder
    from legvision.models.calibration_file import save_calibration
    from legvision.models.errors import ConfigError
    from legvision.models.io import to_json_text, write_json_atomic
    from legvision.models.progress import progress_callback

    if args.camera == "rendered" or args.path != "kinematic" or args.dask_scheduler or args.design \
            or args.design_curve or args.configurations is not None:
        raise ConfigError("several cameras are calibrated with the geometric camera on the kinematic path, in-process, "
                          "from all 64 configurations (--camera rendered, --path diagram, --dask-scheduler and --design "
                          "are for one camera)")
    noise_deg = cfg.noise_deg if args.noise_deg is None else args.noise_deg
    reps = 1 if args.reps is None else args.reps
    if not (noise_deg >= 0 and noise_deg != float("inf")) or reps < 1:
        raise ConfigError(f"--noise-deg must be a non-negative angle and --reps at least 1, got {noise_deg}, {reps}")
    out = claim_output_folder(args.out, args)
    problem = multi_camera_configurations(cfg.geometry, cfg.camera_models)

    progress = progress_callback(f"calibrate {problem.K} cameras", not args.quiet, unit="repetition")
    summary, first = calibration_campaign(problem, noise_deg, reps, seed, progress)
    summary = {"method": "joint bundle over the cameras (eq. 39 per camera, absolute orientation, bundle)",
               "camera_names": list(cfg.camera_names), **summary}
    write_json_atomic(out / "summary.json", summary)
    save_calibration(out / "calibration.json", first.p_C0A, "multi-camera", noise_deg, seed, problem.n,
                     p_CA_std=np.sqrt(np.diagonal(first.p_C0A_cov, axis1=1, axis2=2)),
                     extra={"repetition": 0, "variance_factor": first.variance_factor,
                            "camera_pose_std": [np.sqrt(np.diag(c)) for c in first.pose_cov]},
                     cfg=cfg, cameras=list(zip(cfg.camera_names, first.X_C0C)))
    if args.json:
        print(to_json_text(summary), end="")
        return 0
    print(f"{problem.K} cameras, noise {noise_deg:g} deg, {reps} repetition(s), {problem.n} configurations; "
          f"legs seen per camera {summary['legs_seen_per_camera']}")
    if "joint_rms_point_error_mm" in summary:
        print(f"  A_i in C0: joint RMS {summary['joint_rms_point_error_mm']:.3f} mm (CRLB "
              f"{summary['joint_crlb_rms_point_error_mm']:.3f} mm); camera 0 alone by eq. (39) "
              f"{summary['camera0_linear_rms_point_error_mm']:.3f} mm (CRLB {summary['camera0_linear_crlb_rms_point_error_mm']:.3f} mm)")
        for c in summary["camera_poses"]:
            print(f"  camera {c['camera']} in C0: RMS {c['rms_rotation_error_deg']:.4f} deg (CRLB "
                  f"{c['crlb_rms_rotation_error_deg']:.4f}), {c['rms_position_error_mm']:.3f} mm (CRLB {c['crlb_rms_position_error_mm']:.3f})")
    else:
        print(f"  noise-free: max point error {summary['joint_max_point_error_mm']:.2e} mm, "
              f"camera poses within {summary['max_camera_pose_error']:.1e}")
    print(f"  results in {out}/ (summary.json, calibration.json with the camera poses)")
    return 0
