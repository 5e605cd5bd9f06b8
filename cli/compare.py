"""`legvision compare`: the leg-direction servo against joint-space control, PBVS and the platform camera (docs/compare.md)."""
from __future__ import annotations

from legvision.cli.common import floats

HELP = "compare the leg servo with joint-space control from vision, PBVS and a camera on the platform"
DESCRIPTION = (
    "Run leg_servo, joint_space (pose from the legs and encoders, inverse kinematics, joint servo), pbvs (PnP "
    "of a target on the platform, pose-based servo through the inverse Jacobian at the estimated pose) and "
    "eye_in_hand (the leg servo with a camera on the platform, eq. 6-9) from the same start to the same goal "
    "(and on request ibvs, the image-based variant on the target's points), "
    "with the same noise and seed, under sweeps of image noise and of model error. Writes compare.json, "
    "compare.md (the table) and two figures into --out. Exit 2 with one line for an unknown controller, a "
    "target the camera cannot see, fewer than four target points or bad input."
)


def add_arguments(p):
    p.add_argument("--out", metavar="DIR", default="results/compare", help="output folder (default: %(default)s)")
    p.add_argument("--controllers", metavar="A,B", help="comma-separated, from leg_servo, joint_space, pbvs, eye_in_hand, ibvs (default: the first four)")
    p.add_argument("--noise-deg", metavar="X,Y", help="image-noise levels of the sweep, deg (default 0.02,0.05,0.1; --quick 0.05)")
    p.add_argument("--model-error-mm", metavar="X,Y", help="model-error sizes of the sweep, mm (default 1,2,5; --quick 2)")
    p.add_argument("--duration", type=float, metavar="S", help="simulated time of each run (default: config scenario.duration; --quick 2)")
    p.add_argument("--seed", type=int, help="noise and model-error seed (default: config noise.seed)")
    p.add_argument("--quick", action="store_true", help="smoke run: 2 s runs, one noise level, one model error")
    p.add_argument("--json", action="store_true", help="print compare.json on stdout")


def _levels(text, flag):
    return None if text is None else floats(text, len(text.split(",")), flag)


def run(args) -> int:
    from legvision.analysis.compare import (
        FULL_SWEEP,
        QUICK_SWEEP,
        compare,
        error_settings,
        parse_controllers,
        save_figures,
        table_text,
    )
    from legvision.cli.common import checked_seed, claim_output_folder, emit
    from legvision.models.config import load_config
    from legvision.models.errors import ConfigError
    from legvision.models.io import write_text_atomic

    controllers = parse_controllers(args.controllers)
    sweep = QUICK_SWEEP if args.quick else FULL_SWEEP
    noise = _levels(args.noise_deg, "--noise-deg") or list(sweep["noise_deg"])
    model = _levels(args.model_error_mm, "--model-error-mm") or list(sweep["model_error_mm"])
    settings = error_settings(noise, model)
    duration = args.duration if args.duration is not None else (2.0 if args.quick else None)
    if duration is not None and not duration > 0:
        raise ConfigError(f"--duration must be positive, got {duration}")
    cfg = load_config(args.config, args.set)
    if duration is not None:
        cfg = cfg.with_overrides([("scenario", "duration", duration)])
    seed = checked_seed(cfg, args.seed)
    claim_output_folder(args.out, args)
    result, series = compare(cfg, controllers, settings, seed, progress=not args.json)
    result["figures"] = save_figures(result, series, args.out)
    write_text_atomic(f"{args.out}/compare.md", "```\n" + table_text(result) + "\n```\n")
    return emit(args, "compare", result, table_text)
