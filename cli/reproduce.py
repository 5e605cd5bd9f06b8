"""`legvision reproduce`: Section VI of the 2006 paper end to end, beside the paper's numbers."""
from __future__ import annotations

HELP = "reproduce Section VI (B, C, D, Fig. 10) of the 2006 paper: report.md, reproduce.json, PNG figures"
DESCRIPTION = (
    "Runs the paper's Section VI: B (noise-free servo, Fig. 7-8), C (calibration of the cA_i from the 64 extremal "
    "configurations, 100 repetitions, with eq. (39) and the refined bundle adjustment, against their Cramer-Rao "
    "bounds, at 0.01/0.05/0.1 deg), D (calibrate, then servo with the calibrated cA_i at 0.01/0.05/0.1 deg: "
    "calibration error and platform error over the convergence tail) and Fig. 10 (E^T E against time). Writes "
    "DIR/report.md with the paper's numbers beside ours, DIR/reproduce.json and the figures. Campaigns are kept in "
    "DIR/campaigns/ and resumed by a rerun. A few minutes on 2 cores; --quick is a smoke run (well under a minute)."
)


def add_arguments(p):
    p.add_argument("--out", default="results", metavar="DIR", help="output folder (default: results)")
    p.add_argument("--quick", action="store_true",
                   help="smoke run: 10 linear and 2 refined repetitions, 4 s servo runs")
    p.add_argument("--reps", type=int, default=None, metavar="N", help="repetitions of each linear campaign (default 100)")
    p.add_argument("--refined-reps", type=int, default=None, metavar="N",
                   help="repetitions of each refined campaign (default 100)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="servo run length (default: scenario.duration of the configuration)")
    p.add_argument("--seed", type=int, default=None, help="seed of every noise draw (default: noise.seed)")
    p.add_argument("--workers", type=int, default=None, metavar="N", help="local worker processes (default: all cores)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def run(args) -> int:
    import math
    from dataclasses import replace

    from legvision.analysis.reproduce import ReproduceSettings, reproduce
    from legvision.cli.common import checked_seed, claim_output_folder
    from legvision.models.config import load_config
    from legvision.models.errors import ConfigError

    cfg = load_config(args.config, args.set)
    seed = checked_seed(cfg, args.seed)
    settings = ReproduceSettings.quick(seed, args.workers) if args.quick else ReproduceSettings(seed=seed, workers=args.workers)
    for name, value in (("--reps", args.reps), ("--refined-reps", args.refined_reps)):
        if value is not None and value < 1:
            raise ConfigError(f"{name} must be at least 1, got {value}")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise ConfigError(f"--duration must be a positive number of seconds, got {args.duration}")
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {args.workers}")
    claim_output_folder(args.out, args)
    check_resume_files(args.out)
    settings = replace(settings,
                       linear_reps=args.reps or settings.linear_reps,
                       refined_reps=args.refined_reps or settings.refined_reps,
                       duration_s=args.duration if args.duration is not None else settings.duration_s)
    data = reproduce(cfg, args.out, settings, progress=not args.quiet)
    c = data["C"]["linear_0.05deg"]
    print(f"Section VI reproduced in {data['wall_time_s']:.0f} s: {args.out}/report.md")
    print(f"  C: linear median point error at 0.05 deg {c['median_point_error_mm']:.3f} mm (paper < 1 mm), "
          f"refined {data['C']['refined_0.05deg']['median_point_error_mm']:.3f} mm")
    for noise, row in data["D"].items():
        print(f"  D {noise}: calibration largest component {row['linear']['calibration_max_component_error_mm']:.2f} mm, "
              f"tail median {row['linear']['tail_median_mm']:.3f} mm, max {row['linear']['tail_max_mm']:.3f} mm")
    return 0


def check_resume_files(out) -> None:
    """Read every campaign manifest and repetition under DIR/campaigns/ before any work: a corrupt resume
    file fails in a second with one line, not after the servo runs (analysis.campaign's own checks)."""
    from pathlib import Path

    from legvision.analysis.campaign import load_repetition, read_json_file

    for manifest in sorted(Path(out).glob("campaigns/*/campaign.json")):
        method = read_json_file(manifest, "resume file")
        method = method.get("method") if isinstance(method, dict) else None
        for rep_file in sorted(manifest.parent.glob("reps/rep_*.json")):
            if rep_file.stem[4:].isdigit():
                load_repetition(rep_file, int(rep_file.stem[4:]), method)
