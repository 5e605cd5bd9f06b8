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
    "for 'legvision simulate --calibration FILE') and prints a summary (--json: the JSON)."
)


def add_arguments(p):
    p.add_argument("--method", default="linear", choices=["linear", "refined"],
                   help="estimator: linear eq. (39), or the refined bundle adjustment (default: linear)")
    p.add_argument("--noise-deg", type=float, default=None, metavar="DEG",
                   help="maximal edge rotation of the noise model, degrees (default: noise.amplitude_deg of the configuration)")
    p.add_argument("--reps", type=int, default=1, metavar="N", help="Monte Carlo repetitions (default: 1)")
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


def run(args) -> int:
    from analysis.calibration import extremal_configurations
    from analysis.campaign import check_campaign_inputs, run_campaign
    from models.calibration_file import save_calibration
    from models.config import load_config

    cfg = load_config(args.config)
    noise_deg = cfg.noise_deg if args.noise_deg is None else args.noise_deg
    seed = cfg.seed if args.seed is None else args.seed
    check_campaign_inputs(args.method, noise_deg, args.reps, args.workers)
    problem = extremal_configurations(cfg.geometry, cfg.camera)
    result = run_campaign(problem, args.method, noise_deg, args.reps, seed, out_dir=args.out,
                          workers=args.workers, dask_scheduler=args.dask_scheduler,
                          progress=not args.quiet, config_raw=cfg.raw,
                          dask_timeout_s=args.dask_timeout, path=args.path, cfg=cfg)
    first = result.repetitions[0]
    save_calibration(f"{args.out}/calibration.json", first["p_CA"], args.method, noise_deg, seed, problem.n,
                     p_CA_std=first["p_CA_std"],
                     extra={"repetition": 0, "path": args.path, "configurations": list(problem.labels),
                            "seed_rule": "numpy.random.default_rng(SeedSequence([seed, repetition]).generate_state(1, uint64)[0])"})
    s = result.summary
    if args.json:
        from models.io import to_json_text

        print(to_json_text(s), end="")
    else:
        print(f"{s['method']} calibration, noise {s['noise_deg']:g} deg, {s['reps']} repetition(s), "
              f"{s['configurations_used']} configurations ({len(s['configurations_skipped'])} skipped), {args.path} path")
        print(f"  median point error {s['median_point_error_mm']:.3f} mm, RMS {s['rms_point_error_mm']:.3f} mm "
              f"(CRLB {s['crlb_rms_point_error_mm']:.3f} mm)")
        print(f"  largest component error: median over repetitions {s['median_max_component_error_mm']:.3f} mm, "
              f"worst {s['worst_component_error_mm']:.3f} mm")
        print(f"  wall time {s['wall_time_s']:.2f} s ({s['backend']}); results in {args.out}/ "
              f"(summary.json, calibration.json, reps/)")
    for lab, why in problem.skipped:
        sys.stderr.write(f"skipped configuration {lab}: {why}\n")
    return 0
