"""What friction does to the experiment (Section VI-E, docs/experiment.md): constant against adaptive gain.

The paper servoed its friction-laden robot with "an adaptive gain, function of the controlled error norm: low at
init, high near convergence". Each cell of this study runs the experiment preset (diagrams/closed_loop.py with
models/config.scenario_overrides(cfg, "experiment")) with one gain schedule, with the preset's joint friction or
none, over a few noise seeds:

- constant-low: lambda = gain_inf, the adaptive gain's value far from the goal (its "low at init");
- constant-high: lambda = gain_zero, its value at the goal ("high near convergence");
- adaptive: ViSP's lambda(||E||_inf) = (l0 - linf) exp(-l0' ||E||_inf / (l0 - linf)) + linf (models/gain.py).

Each reports the convergence time (first time the position error stays below scenario.settled_position_mm), the
final position error, the tail's maximum and the stick-slip of the legs (models/stick_slip.py), as medians over
the seeds. Cells are saved as they complete (analysis/study_runner.py) so an interrupted study resumes, and can run
on a Dask cluster.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from legvision.analysis.study_runner import StudyCell, run_cells
from legvision.diagrams.closed_loop import simulate_closed_loop
from legvision.models.config import scenario_overrides
from legvision.models.errors import ConfigError
from legvision.models.io import new_figure

SCHEDULES = ("constant-low", "constant-high", "adaptive")
FRICTIONS = ("none", "preset")
KEYS = ("convergence_time_s", "final_position_error_mm", "tail_max_position_error_mm", "stick_intervals",
        "stuck_time_s", "velocity_sign_changes")
QUICK = {"seeds": 1, "duration": 8.0}
FULL = {"seeds": 3, "duration": None}


def experiment_config(cfg):
    """`cfg` with the experiment preset applied (its robot and camera kept)."""
    return cfg.with_overrides(scenario_overrides(cfg, "experiment"))


def cell_config(experiment, schedule: str, friction: str, seed: int):
    """The experiment configuration of one cell: the gain schedule, the friction (the preset's or none), the seed."""
    if schedule not in SCHEDULES:
        raise ConfigError(f"unknown gain schedule {schedule!r} (known: {', '.join(SCHEDULES)})")
    if friction not in FRICTIONS:
        raise ConfigError(f"unknown friction {friction!r} (known: {', '.join(FRICTIONS)})")
    k = experiment.controller
    gain = {"constant-low": [("controller", "adaptive", False), ("controller", "gain", k.gain_inf)],
            "constant-high": [("controller", "adaptive", False), ("controller", "gain", k.gain_zero)],
            "adaptive": [("controller", "adaptive", True)]}[schedule]
    none = [("friction", "coulomb_n", 0.0), ("friction", "viscous_ns_per_m", 0.0)] if friction == "none" else []
    return experiment.with_overrides([*gain, *none, ("noise", "seed", seed)])


def run_cell(experiment, schedule: str, friction: str, seeds) -> dict:
    """One (schedule, friction) cell: a run per seed; the medians of KEYS (convergence time: None if any run never
    settles) and every run's values."""
    runs, history = [], None
    for seed in seeds:
        result = simulate_closed_loop(cell_config(experiment, schedule, friction, seed))
        s = result.summary
        runs.append({"seed": seed, "status": s["status"], **{key: s[key] for key in KEYS}})
        if history is None:  # the first seed's position error against time, for the figure
            error = [1e3 * float(np.linalg.norm(X.p - result.goal.p)) for X in result.platform_poses]
            history = {"times": result.times.tolist(), "position_error_mm": error}
    row = {"schedule": schedule, "friction": friction, "runs": runs, "history": history}
    for key in KEYS:
        values = [r[key] for r in runs]
        row[key] = None if any(v is None for v in values) else float(np.median(values))
    return row


def check_seeds(seeds: int) -> None:
    if seeds < 1:
        raise ConfigError(f"--seeds must be at least 1, got {seeds}")


def run_study(experiment, seeds: int, seed: int, cells_dir: Path, duration: float | None = None, progress: bool = False,
              dask_scheduler: str | None = None, dask_timeout_s: float = 5.0) -> dict:
    """Every (friction, schedule) cell of `experiment` (a configuration with the experiment preset applied,
    `experiment_config`), through analysis/study_runner.run_cells: each saved into cells_dir as it completes (a
    rerun with the same settings takes it), on a Dask cluster with dask_scheduler. Returns rows, the settings and
    `compare(rows)`."""
    check_seeds(seeds)
    if duration is not None:
        experiment = experiment.with_overrides([("scenario", "duration", duration)])
    seed_list = [seed + k for k in range(seeds)]
    k, f = experiment.controller, experiment.friction
    settings = {"seeds": seed_list, "duration_s": experiment.scenario.duration, "config": experiment.as_dict()}
    cells = [StudyCell(f"{fr}_{sc}", f"{sc} gain, friction {fr}, {seeds} seed(s)", run_cell,
                       (experiment, sc, fr, seed_list)) for fr in FRICTIONS for sc in SCHEDULES]
    rows = run_cells("friction", cells, Path(cells_dir), settings, progress, dask_scheduler, dask_timeout_s)
    return {"study": "friction", "duration_s": experiment.scenario.duration, "seeds": seed_list,
            "noise_deg": experiment.noise_deg, "settled_position_mm": experiment.scenario.settled_position_mm,
            "gain_inf": k.gain_inf, "gain_zero": k.gain_zero, "slope_zero": k.slope_zero,
            "coulomb_n": f.coulomb_n, "viscous_ns_per_m": f.viscous_ns_per_m,
            "position_loop_kp_n_per_m": experiment.drive.kp_n_per_m, "rows": rows, "comparison": compare(rows)}


def compare(rows: list[dict]) -> dict:
    """Under the preset's friction: the adaptive gain's convergence time and final error against each constant
    schedule (ratio constant / adaptive: above 1, the adaptive gain is better); and, per schedule, what friction
    changes (with / without)."""
    cell = {(r["friction"], r["schedule"]): r for r in rows}

    def ratio(a, b):
        return None if a is None or b is None or b == 0 else float(a / b)

    out = {}
    adaptive = cell.get(("preset", "adaptive"))
    for schedule in ("constant-low", "constant-high"):
        other = cell.get(("preset", schedule))
        if adaptive is None or other is None:
            continue
        out[f"adaptive_vs_{schedule}"] = {
            "convergence_time_ratio": ratio(other["convergence_time_s"], adaptive["convergence_time_s"]),
            "final_error_ratio": ratio(other["final_position_error_mm"], adaptive["final_position_error_mm"]),
            "adaptive_converges_first": (adaptive["convergence_time_s"] is not None
                                         and (other["convergence_time_s"] is None
                                              or adaptive["convergence_time_s"] < other["convergence_time_s"]))}
    for schedule in SCHEDULES:
        with_f, without = cell.get(("preset", schedule)), cell.get(("none", schedule))
        if with_f is None or without is None:
            continue
        out[f"friction_effect_{schedule}"] = {
            "convergence_time_s": [with_f["convergence_time_s"], without["convergence_time_s"]],
            "final_position_error_mm": [with_f["final_position_error_mm"], without["final_position_error_mm"]],
            "stick_intervals": [with_f["stick_intervals"], without["stick_intervals"]]}
    return out


def _fmt(value, digits: int = 3) -> str:
    return "never" if value is None else f"{value:.{digits}g}"


def markdown(result: dict) -> str:
    """The study's table and the comparison, as Markdown."""
    lines = [f"# Friction: constant against adaptive gain (experiment preset, {result['duration_s']:g} s runs, "
             f"noise {result['noise_deg']:g} deg, median over seeds {result['seeds']})", "",
             f"Friction 'preset': Coulomb {result['coulomb_n']:g} N + viscous {result['viscous_ns_per_m']:g} N.s/m per "
             f"leg (position loop {result['position_loop_kp_n_per_m']:g} N/m); gains: constant-low lambda = "
             f"{result['gain_inf']:g}, constant-high lambda = {result['gain_zero']:g}, adaptive lambda(||E||) from "
             f"{result['gain_inf']:g} to {result['gain_zero']:g}. Converged: position error below "
             f"{result['settled_position_mm']:g} mm from then on.", "",
             "| friction | gain | converged at (s) | final error (mm) | tail max (mm) | stick intervals | stuck time (s) | "
             "velocity sign changes |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in result["rows"]:
        lines.append(f"| {r['friction']} | {r['schedule']} | {_fmt(r['convergence_time_s'])} | "
                     f"{_fmt(r['final_position_error_mm'])} | {_fmt(r['tail_max_position_error_mm'])} | "
                     f"{_fmt(r['stick_intervals'])} | {_fmt(r['stuck_time_s'])} | {_fmt(r['velocity_sign_changes'])} |")
    lines.append("")
    for schedule in ("constant-low", "constant-high"):
        c = result["comparison"].get(f"adaptive_vs_{schedule}")
        if c is None:
            continue
        verdict = "converges first" if c["adaptive_converges_first"] else "does not converge first"
        lines.append(f"- Adaptive against {schedule}, with friction: the adaptive gain {verdict}; convergence time "
                     f"{schedule} / adaptive = {_fmt(c['convergence_time_ratio'])}, final error {schedule} / adaptive "
                     f"= {_fmt(c['final_error_ratio'])}.")
    return "\n".join(lines) + "\n"


def figure(rows: list[dict], settled_mm: float):
    """Left: the position error against time of each schedule (first seed), with friction (solid) and without
    (dashed). Right: the convergence times (median over seeds)."""
    fig = new_figure(figsize=(9.0, 3.8))
    colours = dict(zip(SCHEDULES, ("tab:blue", "tab:orange", "tab:green")))
    ax = fig.add_subplot(1, 2, 1)
    for r in rows:
        h = r["history"]
        ax.semilogy(h["times"], np.maximum(h["position_error_mm"], 1e-4), "-" if r["friction"] == "preset" else "--",
                    color=colours[r["schedule"]], lw=1.0, label=f"{r['schedule']}, friction {r['friction']}")
    ax.axhline(settled_mm, color="k", lw=0.8, alpha=0.5)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("platform position error (mm)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    ax = fig.add_subplot(1, 2, 2)
    width, x = 0.38, np.arange(len(SCHEDULES))
    for j, friction in enumerate(FRICTIONS):
        values = []
        for schedule in SCHEDULES:
            row = next((r for r in rows if r["schedule"] == schedule and r["friction"] == friction), None)
            values.append(np.nan if row is None or row["convergence_time_s"] is None else row["convergence_time_s"])
        ax.bar(x + (j - 0.5) * width, values, width, label=f"friction: {friction}")
    ax.set_xticks(x, SCHEDULES)
    ax.set_ylabel(f"convergence time (s), error < {settled_mm:g} mm")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    fig.suptitle("Experiment preset: constant against adaptive gain")
    fig.tight_layout()
    return fig
