"""`legvision study NAME`: the studies that bracket the 2006 paper's numbers (analysis/studies.py, docs/studies.md)."""
from __future__ import annotations

HELP = "studies that bracket the paper's numbers: VI-D tails against lambda T and noise; the VI-A pixel claim"
DESCRIPTION = (
    "tails: the servo-after-calibration tails of Section VI-D (median and max of the position error over the last "
    "30 %% of the run, median over --reps linear calibrations per cell) against lambda T (gain x camera period) "
    "and the edge noise, on the batched kinematic loop; each cell is saved as it completes (DIR/cells/) and a "
    "rerun resumes. pixel-claim: the image-edge displacement at the ends of a 300 px segment that the Section VI-A "
    "noise model gives for our camera (the paper: 0.05 deg is +-1 pixel). Writes DIR/NAME.json, NAME.md and a figure."
)
STUDIES = ("tails", "pixel-claim")
QUICK = {"gains_times_period": [0.05, 0.1, 0.2], "noises_deg": [0.01, 0.05, 0.1], "reps": 20, "duration": 6.0}
FULL = {"gains_times_period": [0.01, 0.02, 0.05, 0.1, 0.2, 0.5], "noises_deg": [0.01, 0.02, 0.05, 0.1], "reps": 50,
        "duration": None}


def add_arguments(p):
    p.add_argument("name", metavar="NAME", help=f"the study: {', '.join(STUDIES)}")
    p.add_argument("--quick", action="store_true", help="a small grid (3 lambda T x 3 noise levels, 20 repetitions, 6 s runs)")
    p.add_argument("--gains-times-period", metavar="LIST", help="lambda T values, comma-separated (default: the full grid)")
    p.add_argument("--noise-deg", metavar="LIST", help="edge noise levels in degrees, comma-separated")
    p.add_argument("--reps", type=int, help="calibration repetitions per cell (default 50; --quick 20)")
    p.add_argument("--seed", type=int, help="random seed (default: noise.seed of the configuration)")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--out", metavar="DIR", default="results/study", help="output folder (default: %(default)s/NAME)")


def _list(text: str | None, flag: str) -> list[float] | None:
    from legvision.models.errors import ConfigError

    if text is None:
        return None
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ConfigError(f"{flag}: expected comma-separated numbers, got {text!r}") from None


def run(args) -> int:
    import json
    import sys
    from pathlib import Path

    from legvision.cli.common import check_output_folder, checked_seed
    from legvision.models.config import load_config
    from legvision.models.errors import ConfigError
    from legvision.models.io import to_json_text, write_json_atomic, write_text_atomic

    if args.name not in STUDIES:
        raise ConfigError(f"unknown study {args.name!r} (known: {', '.join(STUDIES)})")
    out = Path(args.out) if args.out != "results/study" else Path(args.out) / args.name
    check_output_folder(out)
    cfg = load_config(args.config, args.set)
    seed = checked_seed(cfg, args.seed)

    from legvision.analysis import studies

    if args.name == "pixel-claim":
        result = studies.pixel_claim(cfg, seed=seed)
        write_json_atomic(out / "pixel-claim.json", result)
        text = (f"Section VI-A: {result['paper']}.\n\nFor our camera (f = {result['focal_length_px']:g} px), the noise model at "
                f"{result['amplitude_deg']:g} deg moves a leg edge at the ends of a {result['segment_px']:g} px segment by "
                f"{result['end_shift_px_mean']:.2f} px on average, {result['end_shift_px_p95']:.2f} px at the 95th "
                f"percentile and {result['end_shift_px_max']:.2f} px at most ({result['edges']} edges, "
                f"{result['draws_per_edge']} draws each).\n")
        write_text_atomic(out / "pixel-claim.md", text)
        print(to_json_text(result), end="") if args.json else print(text, end="")
        return 0

    grid = QUICK if args.quick else FULL
    gains = _list(args.gains_times_period, "--gains-times-period")
    gains = grid["gains_times_period"] if gains is None else gains
    noises = _list(args.noise_deg, "--noise-deg")
    noises = grid["noises_deg"] if noises is None else noises
    reps = grid["reps"] if args.reps is None else args.reps
    studies.check_tails_grid(gains, noises, reps)
    if grid["duration"] is not None:
        cfg = cfg.with_overrides([("scenario", "duration", grid["duration"])])
    settings = {"reps": reps, "seed": seed, "duration_s": cfg.scenario.duration, "config": cfg.as_dict()}
    cells_dir = out / "cells"
    rows = []
    cells = [studies.TailsCell(lt, n) for n in noises for lt in gains]
    for k, cell in enumerate(cells):
        path = cells_dir / f"{cell.key}.json"
        if path.exists():
            try:
                saved = json.loads(path.read_text())
            except (OSError, ValueError):
                saved = None
            if saved and saved.get("settings") == json.loads(to_json_text(settings)):
                rows.append(saved["row"])
                continue
        if not args.quiet:
            sys.stderr.write(f"study tails: cell {k + 1}/{len(cells)} (lambda T {cell.gain_times_period:g}, "
                             f"noise {cell.noise_deg:g} deg, {reps} repetitions)\n")
            sys.stderr.flush()
        row = studies.tails_cell(cfg, cell, reps, seed)
        write_json_atomic(path, {"settings": settings, "row": row})  # saved as it completes: a rerun resumes
        rows.append(row)
    result = {"study": "tails", "tail_fraction": studies.TAIL_FRACTION, "reps": reps, "seed": seed,
              "duration_s": cfg.scenario.duration, "rows": rows, "paper": studies.paper_bracketing(rows)}
    write_json_atomic(out / "tails.json", result)
    write_text_atomic(out / "tails.md", tails_markdown(result))
    from legvision.models.io import save_figure_atomic

    save_figure_atomic(studies.tails_figure(rows), out / "tails.png")
    print(to_json_text(result), end="") if args.json else print(tails_markdown(result), end="")
    return 0


def tails_markdown(result: dict) -> str:
    from legvision.analysis.studies import PAPER_TAILS_MM

    lines = [f"# VI-D tails against lambda T and noise ({result['reps']} calibrations per cell, "
             f"{result['duration_s']:g} s runs, tail = last {100 * result['tail_fraction']:.0f} %)", "",
             "| noise (deg) | lambda T | tail median (mm) | tail max (mm) | paper median / max (mm) |",
             "| --- | --- | --- | --- | --- |"]
    for r in result["rows"]:
        paper = PAPER_TAILS_MM.get(r["noise_deg"])
        lines.append(f"| {r['noise_deg']:g} | {r['gain_times_period']:g} | {r['tail_median_position_mm']:.3f} | "
                     f"{r['tail_max_position_mm']:.3f} | {'-' if paper is None else f'{paper[0]:g} / {paper[1]:g}'} |")
    lines += ["", "Cells within a factor 1.5 of the paper's median and max at its noise level:"]
    for noise, b in result["paper"].items():
        lts = b["matching_gain_times_period"]
        lines.append(f"- {noise} deg: " + (", ".join(f"lambda T = {v:g}" for v in lts) if lts else "none"))
    return "\n".join(lines) + "\n"
