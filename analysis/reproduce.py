"""Section VI of the 2006 paper end to end, with the paper's numbers beside ours.

B: noise-free control validation (Fig. 7, 8, 9). C: calibration validation (64 extremal
configurations, 100 repetitions, 0.05 deg; eq. 39 and the refined bundle adjustment, with their
CRLBs). D: realistic simulation: calibrate (eq. 39), then servo with the calibrated ^cA_i at 0.01,
0.05 and 0.1 deg; the largest component error of the calibration and the median and maximum
platform position and orientation error over the convergence tail, for repetition 0 of the calibration
(the Drake loop) and as the median over all the repetitions (the batched kinematic loop, as `legvision study`). Fig. 10: E^T E against time at 0, 0.01, 0.05,
0.1 deg. Writes report.md, reproduce.json and the PNG figures into the output folder.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from legvision.analysis.batched_loop import simulate_batched_loop
from legvision.analysis.calibration import extremal_configurations
from legvision.analysis.campaign import repetition_seed, run_campaign
from legvision.analysis.studies import tail_pose_errors, tail_summary
from legvision.diagrams.closed_loop import build_closed_loop, simulate_closed_loop
from legvision.diagrams.figures import error_history_figure, joint_velocity_figure, leg_error_figure, trajectory_figure
from legvision.models.io import new_figure, save_figure_atomic, write_json_atomic, write_text_atomic

NOISE_LEVELS_DEG = (0.01, 0.05, 0.1)
TAIL_FRACTION = 0.3  # the convergence tail: the last 30 % of the run (t >= 7 s of the 10 s default)

# The paper's numbers (2006, Section VI-C and VI-D).
PAPER = {
    "C_median_point_error_mm": 1.0,  # "less than 1 mm" at 0.05 deg, 100 repetitions
    "D_calibration_max_component_error_mm": {0.01: 0.5, 0.05: 1.4, 0.1: 10.0},
    "D_tail_median_mm": {0.01: 0.1, 0.05: 0.6, 0.1: 1.1},
    "D_tail_max_mm": {0.01: 0.6, 0.05: 1.9, 0.1: 3.0},
}


@dataclass(frozen=True)
class ReproduceSettings:
    linear_reps: int = 100
    refined_reps: int = 100
    duration_s: float | None = None  # None: scenario.duration of the configuration
    seed: int = 0
    workers: int | None = None

    @staticmethod
    def quick(seed: int = 0, workers: int | None = None) -> "ReproduceSettings":
        return ReproduceSettings(linear_reps=10, refined_reps=2, duration_s=4.0, seed=seed, workers=workers)


def _log(msg: str, progress: bool):
    if progress:
        sys.stderr.write(f"reproduce: {msg}\n")
        sys.stderr.flush()


def tail_position_errors(result, fraction: float = TAIL_FRACTION) -> dict:
    """Median and maximum ||p_WE(t) - p_goal|| (mm) and angle of R_goal^T R_WE(t) (deg) over the last `fraction`
    of the run."""
    keep = result.times >= result.times[-1] * (1.0 - fraction)
    poses = [X for X, k in zip(result.platform_poses, keep) if k]
    err = np.array([np.linalg.norm(X.p - result.goal.p) for X in poses])
    cos = np.array([(np.trace(result.goal.R.T @ X.R) - 1.0) / 2.0 for X in poses])
    ang = np.rad2deg(np.arccos(np.clip(cos, -1.0, 1.0)))
    return {"tail_start_s": float(result.times[keep][0]), "tail_median_mm": 1e3 * float(np.median(err)),
            "tail_max_mm": 1e3 * float(np.max(err)), "tail_median_deg": float(np.median(ang)),
            "tail_max_deg": float(np.max(ang))}


def tails_over_repetitions(run_cfg, p_CA_reps, seed: int) -> dict:
    """VI-D as the median over the calibration repetitions: one servo run per repetition's ^cA_i on the batched
    kinematic loop (analysis.studies' statistics), the servo noise drawn apart from the calibrations'."""
    seeds = [repetition_seed(seed + 1, r) for r in range(len(p_CA_reps))]
    result = simulate_batched_loop(run_cfg, seeds, p_CA_estimates=np.asarray(p_CA_reps))
    return dict(tail_summary(tail_pose_errors(run_cfg, result, TAIL_FRACTION)), reps=len(p_CA_reps))


def _figure():
    fig = new_figure(figsize=(6.4, 4.2))
    return fig, fig.add_subplot(1, 1, 1)


def fig10(runs: dict, path: Path):
    """Fig. 10: E^T E against time for each noise amplitude (calibrated ^cA_i)."""

    error_history_figure({f"{noise:g} deg": r for noise, r in runs.items()}, path,
                         "Fig. 10: robustness to noise (servo with the calibrated cA_i)")


def calibration_error_figure(campaigns: dict, path: Path):
    """Median point error against noise, each estimator beside its CRLB (RMS)."""
    fig, ax = _figure()
    for method, marker in (("linear", "o"), ("refined", "s")):
        rows = [campaigns[(method, n)] for n in NOISE_LEVELS_DEG]
        ax.loglog(NOISE_LEVELS_DEG, [r["median_point_error_mm"] for r in rows], marker + "-", label=f"{method}: median")
        ax.loglog(NOISE_LEVELS_DEG, [r["rms_point_error_mm"] for r in rows], marker + ":", label=f"{method}: RMS")
        ax.loglog(NOISE_LEVELS_DEG, [r["crlb_rms_point_error_mm"] for r in rows], "k" + marker, mfc="none",
                  label=f"{method}: CRLB (RMS)")
    ax.axhline(PAPER["C_median_point_error_mm"], color="grey", ls="--", lw=0.8, label="paper: median < 1 mm at 0.05 deg")
    ax.set_xlabel("noise amplitude (deg)")
    ax.set_ylabel("error on cA_i (mm)")
    ax.set_title("Calibration of the cA_i: 64 extremal configurations")
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    save_figure_atomic(fig, path)


def reproduce(cfg, out_dir, settings: ReproduceSettings = ReproduceSettings(), progress: bool = True) -> dict:
    """Run Sections VI-B, C, D and Fig. 10; write report.md, reproduce.json and the figures."""

    out = Path(out_dir)
    t0 = time.perf_counter()
    duration = cfg.scenario.duration if settings.duration_s is None else float(settings.duration_s)
    seed = settings.seed

    _log(f"B: noise-free servo, {duration:g} s", progress)
    run_cfg = cfg.with_overrides([("scenario", "duration", duration), ("noise", "seed", seed)])
    loop = build_closed_loop(run_cfg)  # one diagram for every servo run of B and D: each sets its own context
    b_run = simulate_closed_loop(run_cfg.with_overrides(["noise.amplitude_deg=0"]), loop=loop)
    save_figure_atomic(leg_error_figure(b_run), out / "fig7_leg_errors.png")
    save_figure_atomic(joint_velocity_figure(b_run), out / "fig8_joint_velocities.png")
    save_figure_atomic(trajectory_figure(b_run, cfg), out / "fig9_trajectories.png")
    b = {k: b_run.summary[k] for k in ("final_position_error_mm", "final_orientation_error_deg", "fitted_decay_rate",
                                        "expected_decay_rate", "decay_rate_ratio", "max_leg_speed_m_s",
                                        "constraint_violation_max_m", "stroke_ok", "wall_time_s")}
    b["leg_decay_rates"] = b_run.summary["leg_decay_rates"]

    problem = extremal_configurations(cfg.geometry, cfg.camera)
    campaigns = {}
    for method, reps in (("linear", settings.linear_reps), ("refined", settings.refined_reps)):
        for noise in NOISE_LEVELS_DEG:
            _log(f"C: {method} calibration, {reps} repetitions at {noise:g} deg", progress)
            res = run_campaign(problem, method, noise, reps, seed, out_dir=out / "campaigns" / f"{method}_{noise:g}deg",
                               workers=settings.workers, progress=progress, config_raw=cfg.as_dict())
            campaigns[(method, noise)] = dict(res.summary, first_p_CA=res.repetitions[0]["p_CA"],
                                              all_p_CA=[r["p_CA"] for r in res.repetitions],
                                              first_max_component_error_mm=1e3 * res.repetitions[0]["max_component_error_m"],
                                              per_point_median_mm=(1e3 * np.median([r["point_error_m"] for r in res.repetitions],
                                                                                    axis=0)).tolist())
    calibration_error_figure(campaigns, out / "calibration_errors.png")

    d, fig10_runs = {}, {0.0: b_run}
    for noise in NOISE_LEVELS_DEG:
        row = {"noise_deg": noise}
        for label, p_CA in (("linear", campaigns[("linear", noise)]["first_p_CA"]),
                            ("refined", campaigns[("refined", noise)]["first_p_CA"]), ("true", None)):
            _log(f"D: servo at {noise:g} deg with the {label} cA_i", progress)
            run = simulate_closed_loop(run_cfg.with_overrides([("noise", "amplitude_deg", noise)]), p_CA_estimate=p_CA,
                                       loop=loop)
            row[label] = dict(tail_position_errors(run), final_position_error_mm=run.summary["final_position_error_mm"])
            if label == "linear":
                fig10_runs[noise] = run
        row["linear"]["calibration_max_component_error_mm"] = campaigns[("linear", noise)]["first_max_component_error_mm"]
        _log(f"D: servo at {noise:g} deg with each of the {settings.linear_reps} linear calibrations (batched loop)", progress)
        row["linear_over_repetitions"] = dict(
            tails_over_repetitions(run_cfg.with_overrides([("noise", "amplitude_deg", noise)]),
                                   campaigns[("linear", noise)]["all_p_CA"], seed),
            calibration_max_component_error_mm_median=campaigns[("linear", noise)]["median_max_component_error_mm"])
        row["refined"]["calibration_max_component_error_mm"] = campaigns[("refined", noise)]["first_max_component_error_mm"]
        d[noise] = row
    fig10(fig10_runs, out / "fig10_robustness_to_noise.png")

    data = {
        "settings": {"linear_reps": settings.linear_reps, "refined_reps": settings.refined_reps, "duration_s": duration,
                     "seed": seed, "tail_fraction": TAIL_FRACTION, "config": cfg.source},
        "paper": {k: ({str(n): v for n, v in val.items()} if isinstance(val, dict) else val) for k, val in PAPER.items()},
        "B": b,
        "C": {f"{m}_{n:g}deg": {k: v for k, v in s.items() if k not in ("first_p_CA", "all_p_CA")}
              for (m, n), s in campaigns.items()},
        "configurations_used": problem.n,
        "leg_observations_used": [int(k) for k in problem.leg_observations],
        "configurations_skipped": [list(s) for s in problem.skipped],
        "D": {f"{n:g}deg": row for n, row in d.items()},
        "wall_time_s": time.perf_counter() - t0,
    }
    write_json_atomic(out / "reproduce.json", data)
    write_text_atomic(out / "report.md", report_markdown(cfg, data, campaigns, d))
    _log(f"done in {data['wall_time_s']:.0f} s: {out / 'report.md'}", progress)
    return data


# What the studies found (docs/studies.md, `legvision study tails|geometry`, seed 0), quoted by the report.
STUDY_FINDINGS = (
    "Which study cells match the paper (docs/studies.md, seed 0, 50 calibrations per cell): the VI-D tails at 0.05 and "
    "0.1 deg are bracketed by lambda T = 0.1-0.2 (0.56 / 1.42 and 0.79 / 2.08 mm against 0.6 / 1.9 mm; 1.10 / 2.71 and "
    "1.37 / 3.46 mm against 1.1 / 3 mm), and no lambda T gives both figures at 0.01 deg (0.11 / 0.28 mm at lambda T = "
    "0.1 against 0.1 / 0.6 mm). The calibration errors 0.5, 1.4 and 10 mm are each matched by some camera distance and "
    "leg radius (1 m and 20 mm legs: 0.52 mm at 0.01 deg; 0.9 m and 30 mm: 1.38 mm at 0.05 deg; 1.5 m and 20 mm: "
    "11.2 mm at 0.1 deg) but not all three by one setting: ours grow about linearly with the noise there, the paper's "
    "7x from 0.05 to 0.1 deg."
)


def study_sentence(cfg) -> str:
    """The sentence naming the study cells that match the paper, with this run's lambda T for comparison."""
    lt = cfg.controller.gain / cfg.camera_settings.rate_hz
    return f"This run's lambda T = gain x camera period = {lt:g}. " + STUDY_FINDINGS


def _f(x, digits=2):
    return "-" if x is None else f"{x:.{digits}f}"


def report_markdown(cfg, data, campaigns, d) -> str:
    s, b = data["settings"], data["B"]
    cam = cfg.camera_settings
    c05 = campaigns[("linear", 0.05)]
    lines = [
        "# Reproduction of Section VI (Andreff & Martinet, IEEE T-RO 2006)",
        "",
        f"Generated by `legvision reproduce`; configuration: {s['config']}; seed {s['seed']}; servo runs of "
        f"{s['duration_s']:g} s; campaigns of {s['linear_reps']} (linear) and {s['refined_reps']} (refined) repetitions; "
        f"wall time {data['wall_time_s']:.0f} s.",
        "",
        "**Not the paper's setup.** The paper gives neither its simulated camera pose nor the leg radius. Ours: camera at "
        f"{list(cam.position)} m looking at {list(cam.target)} m (base frame), {cam.width}x{cam.height} px, f = {cam.fx:g} px, "
        f"legs observed as cylinders of radius {cfg.geometry.leg_radius * 1e3:g} mm with their axis through A_i; "
        "the geometric camera samples at "
        f"{cam.rate_hz:g} Hz with fresh noise at every sample. The robot is the DeltaLab Table de Stewart with the "
        "misprint of the attachment angles corrected (2k pi/3). The calibration errors scale with the camera distance "
        "and inversely with the leg radius (the edges' angle is R/h), so equal numbers are not expected, only the order.",
        "",
        "## B. Control validation (no noise)",
        "",
        "| quantity | paper | ours |",
        "| --- | --- | --- |",
        f"| e_i^T e_i converge exponentially (Fig. 7) | yes, decoupled | fitted decay of E^T E {_f(b['fitted_decay_rate'])} 1/s "
        f"(expected -2 lambda = {_f(b['expected_decay_rate'])}; ratio {_f(b['decay_rate_ratio'], 3)}) |",
        f"| per-leg decay rates (1/s) | equal (decoupling) | {', '.join(_f(r) for r in b['leg_decay_rates'])} |",
        f"| desired pose reached (Fig. 9) | yes | final position error {_f(b['final_position_error_mm'], 4)} mm, "
        f"orientation {_f(b['final_orientation_error_deg'], 5)} deg |",
        f"| smooth joint velocities (Fig. 8) | yes | max {_f(b['max_leg_speed_m_s'], 3)} m/s, see fig8_joint_velocities.png |",
        "",
        "![Fig. 7](fig7_leg_errors.png) ![Fig. 8](fig8_joint_velocities.png) ![Fig. 9](fig9_trajectories.png)",
        "",
        "## C. Calibration validation (64 extremal configurations, 0.05 deg)",
        "",
        f"{data['configurations_used']} of the 64 extremal configurations were assembled and seen "
        f"({len(data['configurations_skipped'])} skipped); each leg was seen in "
        f"{', '.join(str(k) for k in data['leg_observations_used'])} of them.",
        "",
        "| quantity | paper | ours (linear, eq. 39) |",
        "| --- | --- | --- |",
        f"| median error per attachment point, {c05['reps']} repetitions | < {PAPER['C_median_point_error_mm']:g} mm | "
        f"{_f(c05['median_point_error_mm'], 3)} mm (per point: {', '.join(_f(v, 2) for v in c05['per_point_median_mm'])}) |",
        f"| RMS point error / its CRLB | - | {_f(c05['rms_point_error_mm'], 3)} / {_f(c05['crlb_rms_point_error_mm'], 3)} mm "
        f"(ratio {_f(c05['rms_over_crlb'], 3)}) |",
        "",
        "Estimators against their Cramer-Rao bounds (Gaussian noise of the same covariance, sigma = amplitude/3 per "
        "tangent component of each edge):",
        "",
        "| noise (deg) | method | reps | median point error (mm) | RMS (mm) | CRLB RMS (mm) | RMS/CRLB | median largest component (mm) | s/rep |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for noise in NOISE_LEVELS_DEG:
        for method in ("linear", "refined"):
            r = campaigns[(method, noise)]
            lines.append(f"| {noise:g} | {method} | {r['reps']} | {_f(r['median_point_error_mm'], 3)} | {_f(r['rms_point_error_mm'], 3)} | "
                         f"{_f(r['crlb_rms_point_error_mm'], 3)} | {_f(r['rms_over_crlb'], 2)} | "
                         f"{_f(r['median_max_component_error_mm'], 3)} | {_f(r['seconds_per_repetition'], 4)} |")
    ratio = campaigns[("linear", 0.1)]["median_point_error_mm"] / campaigns[("refined", 0.1)]["median_point_error_mm"]
    lines += [
        "",
        f"The refined estimator (bundle adjustment with the encoder lengths and the rigid platform) is {ratio:.1f}x more "
        "accurate than eq. (39) at 0.1 deg: eq. (39) leaves each leg's direction free in every configuration (12 "
        "unknowns per configuration), the bundle only the platform pose (6), and it uses the leg lengths.",
        "",
        "![calibration errors](calibration_errors.png)",
        "",
        "## D. Realistic simulation: calibrate, then servo with the calibrated cA_i",
        "",
        f"Calibration = repetition 0 of the campaign at that noise; servo noise of the same amplitude; tail = last "
        f"{int(100 * TAIL_FRACTION)} % of the run; error = distance of the platform centre to the goal.",
        "",
        "| noise (deg) | calib. largest component error (mm): paper / ours linear / ours refined | tail median (mm): paper / linear / refined / true cA_i | tail max (mm): paper / linear / refined / true cA_i | tail median / max (deg): linear / refined / true cA_i |",
        "| --- | --- | --- | --- | --- |",
    ]
    for noise in NOISE_LEVELS_DEG:
        row = d[noise]
        lin, ref, true = row["linear"], row["refined"], row["true"]
        lines.append(
            f"| {noise:g} | {PAPER['D_calibration_max_component_error_mm'][noise]:g} / {_f(lin['calibration_max_component_error_mm'])} / "
            f"{_f(ref['calibration_max_component_error_mm'])} | {PAPER['D_tail_median_mm'][noise]:g} / {_f(lin['tail_median_mm'])} / "
            f"{_f(ref['tail_median_mm'])} / {_f(true['tail_median_mm'])} | {PAPER['D_tail_max_mm'][noise]:g} / "
            f"{_f(lin['tail_max_mm'])} / {_f(ref['tail_max_mm'])} / {_f(true['tail_max_mm'])} | "
            f"{_f(lin['tail_median_deg'], 4)} / {_f(lin['tail_max_deg'], 4)}, {_f(ref['tail_median_deg'], 4)} / "
            f"{_f(ref['tail_max_deg'], 4)}, {_f(true['tail_median_deg'], 4)} / {_f(true['tail_max_deg'], 4)} |")
    reps = d[NOISE_LEVELS_DEG[0]]["linear_over_repetitions"]["reps"]
    lines += [
        "",
        f"The same with the linear calibration, as the median over its {reps} repetitions (one servo run per repetition's "
        "cA_i on the batched kinematic loop, docs/studies.md; each figure the median over the runs of each run's tail "
        "median, resp. maximum) beside repetition 0 (the Drake loop, above):",
        "",
        "| noise (deg) | calib. largest component error (mm): paper / repetition 0 / median over repetitions | "
        "tail median (mm): paper / repetition 0 / median over repetitions | tail max (mm): paper / repetition 0 / "
        "median over repetitions | tail median / max (deg): repetition 0 / median over repetitions |",
        "| --- | --- | --- | --- | --- |",
    ]
    for noise in NOISE_LEVELS_DEG:
        lin, over = d[noise]["linear"], d[noise]["linear_over_repetitions"]
        lines.append(
            f"| {noise:g} | {PAPER['D_calibration_max_component_error_mm'][noise]:g} / "
            f"{_f(lin['calibration_max_component_error_mm'])} / {_f(over['calibration_max_component_error_mm_median'])} | "
            f"{PAPER['D_tail_median_mm'][noise]:g} / {_f(lin['tail_median_mm'])} / {_f(over['tail_median_position_mm'])} | "
            f"{PAPER['D_tail_max_mm'][noise]:g} / {_f(lin['tail_max_mm'])} / {_f(over['tail_max_position_mm'])} | "
            f"{_f(lin['tail_median_deg'], 4)} / {_f(lin['tail_max_deg'], 4)}, {_f(over['tail_median_orientation_deg'], 4)} / "
            f"{_f(over['tail_max_orientation_deg'], 4)} |")
    lines += ["", study_sentence(cfg)]
    lines += [
        "",
        "Reading the table: the servo regulates the leg directions measured in the image, so an error on the cA_i only "
        "changes the interaction matrix (the convergence path), not the regulated error: with the true cA_i the tail "
        "error is the effect of image noise alone, and the calibrated runs stay close to it. The paper's calibration "
        "errors grow faster than linearly with the noise (0.5, 1.4, 10 mm); ours grow linearly, as the CRLB does for "
        "this small-noise regime. A single calibration's largest component error is a noisy statistic (see the "
        "median over repetitions in section C).",
        "",
        "![Fig. 10](fig10_robustness_to_noise.png)",
        "",
    ]
    return "\n".join(lines)
