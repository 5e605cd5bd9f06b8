"""`legvision study NAME`: the studies that bracket the 2006 paper's numbers (analysis/studies.py, docs/studies.md).

Each study is one entry of STUDIES: a function (args, cfg, seed) -> (result dict, Markdown text, figure or None)
that writes nothing itself; `run` writes DIR/NAME.json, NAME.md and NAME.png. Add a study = add a function and
its entry (and its flags in add_arguments).
"""
from __future__ import annotations

HELP = ("studies that bracket the paper's numbers: VI-D tails, geometry (R/h), error sources, the VI-A pixel claim; "
        "friction in the VI-E experiment")
DESCRIPTION = (
    "tails: the servo-after-calibration tails of Section VI-D (median and max of the position and orientation error "
    "over the last 30 %% of the run, median over --reps linear calibrations per cell) against lambda T (gain x camera "
    "period) and the edge noise, on the batched kinematic loop. geometry: the calibration error and the tails against "
    "the camera distance and the leg radius (R/h). error-sources: the final pose error and the stability margins "
    "(eq. 34-36) against encoder offsets, focal length and principal point errors, an uncompensated radial distortion "
    "and the camera moved after calibration. pixel-claim: the image-edge displacement at the ends of a 300 px "
    "segment that the Section VI-A noise model gives for our camera (the paper: 0.05 deg is +-1 pixel). friction: the "
    "experiment preset (Section VI-E) with constant and adaptive gain, with and without joint friction "
    "(docs/experiment.md). The swept studies save each cell as it completes (DIR/cells/), a rerun resumes, and --dask-scheduler runs the "
    "cells on a dask.distributed cluster. Writes DIR/NAME.json, NAME.md and a figure."
)
QUICK = {
    "tails": {"gains_times_period": [0.05, 0.1, 0.2], "noises_deg": [0.01, 0.05, 0.1], "reps": 20, "duration": 6.0},
    "geometry": {"distances": [1.0, 1.5, 2.0], "radii": [0.01, 0.02, 0.03], "noises_deg": [0.01, 0.05, 0.1], "reps": 20,
                 "duration": 6.0},
    "error-sources": {"reps": 10, "duration": 6.0, "points": 4},
}
FULL = {
    "tails": {"gains_times_period": [0.01, 0.02, 0.05, 0.1, 0.2, 0.5], "noises_deg": [0.01, 0.02, 0.05, 0.1], "reps": 50,
              "duration": None},
    "geometry": {"distances": [0.9, 1.0, 1.25, 1.5, 2.0, 3.0], "radii": [0.01, 0.015, 0.02, 0.03],
                 "noises_deg": [0.01, 0.05, 0.1], "reps": 50, "duration": None},
    "error-sources": {"reps": 30, "duration": None, "points": None},
}
GEOMETRY_GAIN_TIMES_PERIOD = 0.1  # the tails study's lambda T nearest the paper's tails (docs/studies.md)
ERROR_SOURCES_NOISE_DEG = 0.05  # the paper's middle noise level (Section VI-C, VI-D)


def add_arguments(p):
    p.add_argument("name", metavar="NAME", help=f"the study: {', '.join(STUDIES)}")
    p.add_argument("--quick", action="store_true", help="a small grid (under 30 s of CPU each: 7 s tails, 15 s geometry, 24 s error-sources)")
    p.add_argument("--gains-times-period", metavar="LIST", help="tails: lambda T values, comma-separated; geometry, "
                   f"error-sources: one value (default {GEOMETRY_GAIN_TIMES_PERIOD:g})")
    p.add_argument("--noise-deg", metavar="LIST", help="edge noise levels in degrees, comma-separated "
                   "(error-sources: one value, default 0.05)")
    p.add_argument("--distances", metavar="LIST", help="geometry: camera distances to its target, m, comma-separated")
    p.add_argument("--radii", metavar="LIST", help="geometry: leg radii, m, comma-separated")
    p.add_argument("--sources", metavar="LIST", help="error-sources: which curves, comma-separated (default: all)")
    p.add_argument("--reps", type=int, help="calibration repetitions per cell (default: tails and geometry 50, "
                   "error-sources 30; --quick 20, 20, 10)")
    p.add_argument("--seed", type=int, help="random seed (default: noise.seed of the configuration)")
    p.add_argument("--seeds", type=int, help="friction: noise seeds per cell (default 3; --quick 1, with 8 s runs)")
    p.add_argument("--dask-scheduler", "--scheduler", dest="dask_scheduler", default=None, metavar="ADDRESS",
                   help="run the cells on this dask.distributed scheduler (e.g. tcp://host:8786), as calibrate does")
    p.add_argument("--dask-timeout", type=float, default=5.0, metavar="S",
                   help="seconds to wait for the Dask scheduler before giving up (default: 5)")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--out", metavar="DIR", default="results/study", help="output folder (default: %(default)s/NAME)")


def _list(text: str | None, flag: str, default: list[float] | None = None) -> list[float] | None:
    """The comma-separated numbers of `flag`, or `default` when it is not given."""
    from legvision.models.errors import ConfigError

    if text is None:
        return default
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ConfigError(f"{flag}: expected comma-separated numbers, got {text!r}") from None


def _one(text: str | None, flag: str, default: float) -> float:
    from legvision.models.errors import ConfigError

    values = _list(text, flag)
    if values is None:
        return default
    if len(values) != 1:
        raise ConfigError(f"{flag}: this study takes one value, got {text!r}")
    return values[0]


def _grid(args, name: str) -> dict:
    return (QUICK if args.quick else FULL)[name]


def _with_duration(cfg, grid):
    return cfg if grid["duration"] is None else cfg.with_overrides([("scenario", "duration", grid["duration"])])


def _settings(cfg, **extra) -> dict:
    return {**extra, "duration_s": cfg.scenario.duration, "config": cfg.as_dict()}


def _pixel_claim(args, cfg, seed, out):
    from legvision.analysis import studies

    result = studies.pixel_claim(cfg, seed=seed)
    text = (f"Section VI-A: {result['paper']}.\n\nFor our camera (f = {result['focal_length_px']:g} px), the noise model at "
            f"{result['amplitude_deg']:g} deg moves a leg edge at the ends of a {result['segment_px']:g} px segment by "
            f"{result['end_shift_px_mean']:.2f} px on average, {result['end_shift_px_p95']:.2f} px at the 95th "
            f"percentile and {result['end_shift_px_max']:.2f} px at most ({result['edges']} edges, "
            f"{result['draws_per_edge']} draws each).\n")
    return result, text, None


def _tails(args, cfg, seed, out):
    from legvision.analysis import studies
    from legvision.analysis.study_runner import StudyCell, run_cells

    grid = _grid(args, "tails")
    gains = _list(args.gains_times_period, "--gains-times-period", grid["gains_times_period"])
    noises = _list(args.noise_deg, "--noise-deg", grid["noises_deg"])
    reps = grid["reps"] if args.reps is None else args.reps
    studies.check_tails_grid(gains, noises, reps)
    cfg = _with_duration(cfg, grid)
    cells = [studies.TailsCell(lt, n) for n in noises for lt in gains]
    rows = run_cells("tails", [StudyCell(c.key, f"lambda T {c.gain_times_period:g}, noise {c.noise_deg:g} deg, {reps} "
                                        "repetitions", studies.tails_cell, (cfg, c, reps, seed)) for c in cells],
                     out / "cells", _settings(cfg, reps=reps, seed=seed), not args.quiet, args.dask_scheduler,
                     args.dask_timeout)
    result = {"study": "tails", "tail_fraction": studies.TAIL_FRACTION, "reps": reps, "seed": seed,
              "duration_s": cfg.scenario.duration, "rows": rows, "paper": studies.paper_bracketing(rows)}
    return result, tails_markdown(result), studies.tails_figure(rows)


def _geometry(args, cfg, seed, out):
    from legvision.analysis import study_geometry as sg
    from legvision.analysis.study_runner import StudyCell, run_cells

    grid = _grid(args, "geometry")
    distances = _list(args.distances, "--distances", grid["distances"])
    radii = _list(args.radii, "--radii", grid["radii"])
    noises = _list(args.noise_deg, "--noise-deg", grid["noises_deg"])
    reps = grid["reps"] if args.reps is None else args.reps
    lt = _one(args.gains_times_period, "--gains-times-period", GEOMETRY_GAIN_TIMES_PERIOD)
    sg.check_geometry_grid(distances, radii, noises, reps)
    from legvision.analysis.studies import check_tails_grid

    check_tails_grid([lt], noises, reps)
    cfg = _with_duration(cfg, grid)
    cells = [sg.GeometryCell(d, r, n) for n in noises for r in radii for d in distances]
    rows = run_cells("geometry", [StudyCell(c.key, f"distance {c.camera_distance_m:g} m, radius {c.leg_radius_m:g} m, "
                                           f"noise {c.noise_deg:g} deg", sg.geometry_cell, (cfg, c, lt, reps, seed))
                                  for c in cells],
                     out / "cells", _settings(cfg, reps=reps, seed=seed, gain_times_period=lt), not args.quiet,
                     args.dask_scheduler, args.dask_timeout)
    result = {"study": "geometry", "gain_times_period": lt, "reps": reps, "seed": seed,
              "duration_s": cfg.scenario.duration, "rows": rows, "paper": sg.paper_bracketing(rows)}
    return result, geometry_markdown(result), sg.geometry_figure(rows)


def _friction(args, cfg, seed, out):
    from legvision.analysis import friction_study as fs
    from legvision.cli.common import preset_config

    experiment = preset_config(args.config, args.set, "experiment")  # --set changes the preset's values too
    grid = fs.QUICK if args.quick else fs.FULL
    seeds = grid["seeds"] if args.seeds is None else args.seeds
    result = fs.run_study(experiment, seeds, seed, out / "cells", grid["duration"], not args.quiet, args.dask_scheduler,
                          args.dask_timeout)
    return result, fs.markdown(result), fs.figure(result["rows"], result["settled_position_mm"])


def _error_sources(args, cfg, seed, out):
    from legvision.analysis import study_error_sources as es
    from legvision.analysis.studies import check_tails_grid
    from legvision.analysis.study_runner import StudyCell, run_cells

    grid = _grid(args, "error-sources")
    sources = list(es.SOURCES) if args.sources is None else [s.strip() for s in args.sources.split(",") if s.strip()]
    noise = _one(args.noise_deg, "--noise-deg", ERROR_SOURCES_NOISE_DEG)
    lt = _one(args.gains_times_period, "--gains-times-period", GEOMETRY_GAIN_TIMES_PERIOD)
    reps = grid["reps"] if args.reps is None else args.reps
    es.check_sources(sources, noise, reps)
    check_tails_grid([lt], [noise], reps)
    cfg = _with_duration(cfg, grid)
    sweep = 1 if grid["points"] is None else 2
    cells = [es.ErrorSourceCell(s, m) for s in sources for m in es.SOURCES[s][sweep]]
    rows = run_cells("error-sources", [StudyCell(c.key, f"{c.source} {c.magnitude:g} {es.SOURCES[c.source][0]}",
                                                es.error_source_cell, (cfg, c, noise, lt, reps, seed)) for c in cells],
                     out / "cells", _settings(cfg, reps=reps, seed=seed, gain_times_period=lt, noise_deg=noise),
                     not args.quiet, args.dask_scheduler, args.dask_timeout)
    result = {"study": "error-sources", "noise_deg": noise, "gain_times_period": lt, "reps": reps, "seed": seed,
              "duration_s": cfg.scenario.duration, "encoder_offset_signs": es.encoder_signs(seed).tolist(), "rows": rows}
    return result, error_sources_markdown(result), es.error_sources_figure(rows)


STUDIES = {"tails": _tails, "geometry": _geometry, "error-sources": _error_sources, "pixel-claim": _pixel_claim,
           "friction": _friction}


def run(args) -> int:
    from pathlib import Path

    from legvision.cli.common import checked_seed, claim_output_folder
    from legvision.models.config import load_config
    from legvision.models.errors import ConfigError
    from legvision.models.io import save_figure_atomic, to_json_text, write_json_atomic, write_text_atomic

    if args.name not in STUDIES:
        raise ConfigError(f"unknown study {args.name!r} (known: {', '.join(STUDIES)})")
    if args.dask_timeout is not None and not args.dask_timeout > 0:
        raise ConfigError(f"--dask-timeout must be a positive number of seconds, got {args.dask_timeout}")
    out = Path(args.out) if args.out != "results/study" else Path(args.out) / args.name
    cfg = load_config(args.config, args.set)
    seed = checked_seed(cfg, args.seed)
    # Locked while it runs; a rerun of the same study resumes (its saved cells carry their settings).
    claim_output_folder(out, args, command=f"study {args.name}", resumable=True)
    result, text, figure = STUDIES[args.name](args, cfg, seed, out)
    write_json_atomic(out / f"{args.name}.json", result)
    write_text_atomic(out / f"{args.name}.md", text)
    if figure is not None:
        save_figure_atomic(figure, out / f"{args.name}.png")
    print(to_json_text(result), end="") if args.json else print(text, end="")
    return 0


def _f(x, digits=3):
    return "-" if x is None else f"{x:.{digits}f}"


def tails_markdown(result: dict) -> str:
    from legvision.analysis.studies import PAPER_TAILS_MM

    lines = [f"# VI-D tails against lambda T and noise ({result['reps']} calibrations per cell, "
             f"{result['duration_s']:g} s runs, tail = last {100 * result['tail_fraction']:.0f} %)", "",
             "Each figure: the median over the repetitions of each run's tail median (resp. maximum).", "",
             "| noise (deg) | lambda T | tail median (mm) | tail max (mm) | paper median / max (mm) | "
             "tail median (deg) | tail max (deg) |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in result["rows"]:
        paper = PAPER_TAILS_MM.get(r["noise_deg"])
        lines.append(f"| {r['noise_deg']:g} | {r['gain_times_period']:g} | {r['tail_median_position_mm']:.3f} | "
                     f"{r['tail_max_position_mm']:.3f} | {'-' if paper is None else f'{paper[0]:g} / {paper[1]:g}'} | "
                     f"{r['tail_median_orientation_deg']:.4f} | {r['tail_max_orientation_deg']:.4f} |")
    lines += ["", "Cells within a factor 1.5 of the paper's median and max at its noise level:"]
    for noise, b in result["paper"].items():
        lts = b["matching_gain_times_period"]
        lines.append(f"- {noise} deg: " + (", ".join(f"lambda T = {v:g}" for v in lts) if lts else "none"))
    return "\n".join(lines) + "\n"


def geometry_markdown(result: dict) -> str:
    from legvision.analysis.study_geometry import NEAR, PAPER_CALIBRATION_MM

    lines = [f"# Calibration error and VI-D tails against the camera distance and the leg radius ({result['reps']} "
             f"calibrations per cell, lambda T = {result['gain_times_period']:g}, {result['duration_s']:g} s runs)", "",
             "| noise (deg) | camera distance (m) | leg radius (mm) | R/h | calibration error (mm): median / p90 | "
             "paper (mm) | tail median / max (mm) | tail median / max (deg) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in result["rows"]:
        paper = PAPER_CALIBRATION_MM.get(r["noise_deg"])
        head = f"| {r['noise_deg']:g} | {r['camera_distance_m']:g} | {1e3 * r['leg_radius_m']:g} |"
        if "error" in r:
            lines.append(f"{head} - | not usable: {r['error']} | {'-' if paper is None else f'{paper:g}'} | - | - |")
            continue
        lines.append(f"{head} {r['radius_over_h']:.4f} | {_f(r['calibration_max_component_error_mm_median'], 2)} / "
                     f"{_f(r['calibration_max_component_error_mm_p90'], 2)} | {'-' if paper is None else f'{paper:g}'} | "
                     f"{_f(r['tail_median_position_mm'])} / {_f(r['tail_max_position_mm'])} | "
                     f"{_f(r['tail_median_orientation_deg'], 4)} / {_f(r['tail_max_orientation_deg'], 4)} |")
    lines += ["", f"Settings (camera distance m, leg radius m) whose median calibration error is within a factor {NEAR:g} "
              "of the paper's:"]
    for noise in (f"{n:g}" for n in PAPER_CALIBRATION_MM):
        b = result["paper"][noise]
        near = b["matching_distance_radius"]
        lines.append(f"- {noise} deg (paper {b['paper_calibration_error_mm']:g} mm): "
                     + (", ".join(f"({d:g}, {r:g})" for d, r in near) if near else "none"))
    both = result["paper"]["matching_all_three"]
    lines.append("- all three noise levels: " + (", ".join(f"({d:g}, {r:g})" for d, r in both) if both else "none"))
    return "\n".join(lines) + "\n"


def error_sources_markdown(result: dict) -> str:
    lines = [f"# Final pose error and stability margins against the error sources ({result['reps']} calibrations per "
             f"point at {result['noise_deg']:g} deg, lambda T = {result['gain_times_period']:g}, "
             f"{result['duration_s']:g} s runs)", "",
             "Simulated: the batched loop (noise-free, then noisy: tail median / max over the last 30 %, median over "
             "repetitions); taught goal: the desired directions measured through the real camera. Predicted: the "
             "servo's equilibrium N_hat E = 0 (eq. 31) and the smallest positivity margins of eq. (34), (35), (36) from "
             "the start to the goal (> 0: the sufficient condition holds).", "",
             "| source | magnitude | calibration error (mm): median / noise-free | final error noise-free: loop / "
             "predicted (mm) | orientation (deg): loop / predicted | settled | taught goal: loop / predicted (mm) | "
             "noisy tail median / max (mm) | margin (34) / (35) / (36) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in result["rows"]:
        head = f"| {r['source']} | {r['magnitude']:g} {r['unit']} |"
        if "error" in r:
            lines.append(f"{head} not run: {r['error']} | - | - | - | - | - | - |")
            continue
        nf, taught, pr = r["noise_free"], r["noise_free_taught_goal"], r["predicted"]
        margins = " / ".join(_f(pr[f"margin_{k}"], 3) for k in ("34", "35", "36"))
        lines.append(f"{head} {_f(r['calibration_max_component_error_mm_median'], 2)} / {_f(r['calibration_bias_mm'], 2)} | "
                     f"{_f(nf['final_position_error_mm'], 4)} / {_f(pr['predicted_final_position_error_mm'], 4)} | "
                     f"{_f(nf['final_orientation_error_deg'], 4)} / {_f(pr['predicted_final_orientation_error_deg'], 4)} | "
                     f"{'yes' if nf['settled'] else 'no'} | {_f(taught['final_position_error_mm'], 4)} / "
                     f"{_f(r['predicted_taught_goal_final_position_error_mm'], 4)} | {_f(r['tail_median_position_mm'])} / "
                     f"{_f(r['tail_max_position_mm'])} | {margins} |")
    return "\n".join(lines) + "\n"
