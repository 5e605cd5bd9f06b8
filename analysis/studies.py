"""Studies that bracket the 2006 paper's numbers (Section VI-A, VI-D) by the unknowns that drive them.

- `tails_cell`: VI-D's servo-after-calibration tails for one (lambda T, noise) cell: R linear calibrations
  (eq. 39, 64 extremal configurations), each followed by a servo run at the same noise with its ^cA_i
  estimate, on the batched kinematic loop (analysis.batched_loop: the Drake loop without the plant's dynamics,
  which do not matter for these millimetre tails, docs/performance.md). Tail = the last 30 % of the run, as in
  `legvision reproduce`; the cell reports the median over repetitions of each run's tail median and maximum.
- `pixel_claim`: Section VI-A says 0.05 deg is "+-1 pixel at the ends of a 300 pixel segment"; the image-line
  displacement that the noise model gives at the ends of a 300 px segment, for our camera and legs.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from legvision.analysis.batched_loop import simulate_batched_loop
from legvision.analysis.calibration import estimate_linear_batch, extremal_configurations, kinematic_edges
from legvision.analysis.campaign import repetition_rng, repetition_seed
from legvision.models.camera import observe_legs
from legvision.models.errors import ConfigError
from legvision.models.hexapod import forward_kinematics_batch
from legvision.models.noise import perturb_unit_vectors

TAIL_FRACTION = 0.3  # the last 30 % of the run, as analysis.reproduce

# The paper's VI-D figures (servo with the linear calibration at each noise level), mm.
PAPER_TAILS_MM = {0.01: (0.1, 0.6), 0.05: (0.6, 1.9), 0.1: (1.1, 3.0)}  # noise deg -> (tail median, tail max)


@dataclass(frozen=True)
class TailsCell:
    gain_times_period: float  # lambda T (dimensionless): gain x camera period
    noise_deg: float

    @property
    def key(self) -> str:
        return f"lt{self.gain_times_period:g}_noise{self.noise_deg:g}"


def check_noise_levels_and_reps(noises_deg, reps: int) -> None:
    """ConfigError for a negative or non-finite noise level or reps < 1 (every study's sweep)."""
    for noise in noises_deg:
        if not (np.isfinite(noise) and noise >= 0.0):
            raise ConfigError(f"noise levels must be non-negative angles in degrees, got {noise}")
    if reps < 1:
        raise ConfigError(f"--reps must be at least 1, got {reps}")


def check_tails_grid(gains_times_period, noises_deg, reps: int) -> None:
    """ConfigError for an empty sweep, lambda T outside (0, 2) (the sampled loop's stability bound), a negative noise."""
    if not len(gains_times_period) or not len(noises_deg):
        raise ConfigError("the sweep is empty: give at least one lambda T and one noise level")
    for lt in gains_times_period:
        if not (np.isfinite(lt) and 0.0 < lt < 2.0):
            raise ConfigError(f"lambda T must lie in (0, 2), where the sampled loop e_(k+1) = (1 - lambda T) e_k is stable; got {lt}")
    check_noise_levels_and_reps(noises_deg, reps)


def tail_pose_errors(cfg, result, fraction: float = TAIL_FRACTION) -> dict[str, np.ndarray]:
    """Per run, the median and maximum platform position error (m) and orientation error (deg, the angle of
    R_goal^T R) over the last `fraction` of the run, the poses being the forward kinematics of the leg lengths
    (the kinematic loop's platform)."""
    times = result.times
    keep = np.nonzero(times >= times[-1] * (1.0 - fraction))[0]
    runs = result.runs
    R, p = np.repeat(result.goal_R_WE[:, None], len(keep), 1), np.repeat(result.goal_p_WE[:, None], len(keep), 1)
    q = result.leg_lengths[:, keep].reshape(-1, 6)
    R_WE, p_WE = forward_kinematics_batch(cfg.geometry, q, R.reshape(-1, 3, 3), p.reshape(-1, 3))
    err = np.linalg.norm(p_WE.reshape(runs, len(keep), 3) - result.goal_p_WE[:, None], axis=2)
    R_err = np.swapaxes(R.reshape(-1, 3, 3), 1, 2) @ R_WE
    cos = np.clip((np.trace(R_err, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    ang = np.rad2deg(np.arccos(cos)).reshape(runs, len(keep))
    return {"position_median_m": np.median(err, axis=1), "position_max_m": err.max(axis=1),
            "orientation_median_deg": np.median(ang, axis=1), "orientation_max_deg": ang.max(axis=1)}


def tail_errors_from_lengths(cfg, result, fraction: float = TAIL_FRACTION) -> tuple[np.ndarray, np.ndarray]:
    """Per run, the median and the maximum platform position error (m) over the tail (tail_pose_errors)."""
    e = tail_pose_errors(cfg, result, fraction)
    return e["position_median_m"], e["position_max_m"]


def tail_summary(tails: dict[str, np.ndarray]) -> dict:
    """A cell's tails: the median over repetitions of each run's tail median and maximum (mm, deg), and the worst run."""
    return {
        "tail_median_position_mm": 1e3 * float(np.median(tails["position_median_m"])),
        "tail_max_position_mm": 1e3 * float(np.median(tails["position_max_m"])),
        "tail_max_position_mm_worst_rep": 1e3 * float(np.max(tails["position_max_m"])),
        "tail_median_orientation_deg": float(np.median(tails["orientation_median_deg"])),
        "tail_max_orientation_deg": float(np.median(tails["orientation_max_deg"])),
        "tail_max_orientation_deg_worst_rep": float(np.max(tails["orientation_max_deg"])),
    }


def calibrate_linear_batch(cfg, amplitude_deg: float, reps: int, seed: int, problem=None) -> tuple[np.ndarray, np.ndarray]:
    """`reps` linear calibrations (eq. 39, the extremal configurations, the campaign's noise streams): p_CA (reps, 6, 3)
    and each repetition's largest component error (m)."""
    problem = extremal_configurations(cfg.geometry, cfg.camera) if problem is None else problem
    amplitude = float(np.deg2rad(amplitude_deg))
    edges = np.stack([kinematic_edges(problem, amplitude, repetition_rng(seed, r)) for r in range(reps)])
    p_CA, _ = estimate_linear_batch(edges, cfg.geometry.leg_radius, np.broadcast_to(problem.visible, edges.shape[:3]))
    return p_CA, np.max(np.abs(p_CA - problem.p_CA_true), axis=(1, 2))


def tails_cell(cfg, cell: TailsCell, reps: int, seed: int) -> dict:
    """One cell of the `tails` study (module docstring); the controller's gain is lambda T x camera rate."""
    rate = cfg.camera_settings.rate_hz
    run_cfg = cfg.with_overrides([("controller", "gain", cell.gain_times_period * rate),
                                  ("noise", "amplitude_deg", cell.noise_deg)])
    p_CA, calibration_error = calibrate_linear_batch(cfg, cell.noise_deg, reps, seed)
    servo_seeds = [repetition_seed(seed + 1, r) for r in range(reps)]  # the servo's noise, apart from the calibration's
    result = simulate_batched_loop(run_cfg, servo_seeds, p_CA_estimates=p_CA)
    return {
        "gain_times_period": cell.gain_times_period,
        "gain": cell.gain_times_period * rate,
        "camera_rate_hz": rate,
        "noise_deg": cell.noise_deg,
        "reps": reps,
        **tail_summary(tail_pose_errors(run_cfg, result)),
        "calibration_max_component_error_mm_median": 1e3 * float(np.median(calibration_error)),
        "final_position_error_mm_median": 1e3 * float(np.median(result.final_position_error_m())),
        "safe_stop_samples_max": int(result.safe_stop_samples.max()),
        "loop_wall_time_s": result.wall_time_s,
    }


def paper_bracketing(rows: list[dict]) -> dict:
    """For each paper noise level, the lambda T values whose cells lie within a factor 1.5 of the paper's tail median
    and max (None when no cell of that noise is near)."""
    out = {}
    for noise, (median, maximum) in PAPER_TAILS_MM.items():
        near = [r["gain_times_period"] for r in rows if abs(r["noise_deg"] - noise) < 1e-12
                and median / 1.5 <= r["tail_median_position_mm"] <= 1.5 * median
                and maximum / 1.5 <= r["tail_max_position_mm"] <= 1.5 * maximum]
        out[f"{noise:g}"] = {"paper_tail_median_mm": median, "paper_tail_max_mm": maximum, "matching_gain_times_period": near}
    return out


def pixel_claim(cfg, amplitude_deg: float = 0.05, segment_px: float = 300.0, draws: int = 2000, seed: int = 0) -> dict:
    """Displacement (px) of a leg's image edge at the two ends of a `segment_px` segment, centred on the leg's image,
    when the noise model of Section VI-A rotates its interpretation-plane normal h^e by up to `amplitude_deg`."""
    rng = np.random.default_rng(seed)
    cam = cfg.camera
    obs = observe_legs(cfg.geometry, cam, cfg.geometry.home_pose())
    shifts = []
    for i in np.nonzero(obs.visible)[0]:
        mid = 0.5 * (cam.project(obs.p_CA[i]) + cam.project(obs.p_CA[i] + cfg.geometry.stroke_min * obs.u_C[i]))
        for side in range(2):
            l = cam.line_to_pixels(obs.edges[i, side])
            foot = mid - (l[:2] @ mid + l[2]) * l[:2]
            along = np.array([-l[1], l[0]])
            ends = np.stack([foot - 0.5 * segment_px * along, foot + 0.5 * segment_px * along])
            noisy = cam.line_to_pixels(perturb_unit_vectors(np.repeat(obs.edges[i, side][None], draws, 0),
                                                            np.deg2rad(amplitude_deg), rng))
            d = np.abs(noisy[:, None, :2] @ ends.T[None] + noisy[:, None, 2:]).reshape(draws, 2)  # distance of each end
            shifts.append(d.max(axis=1))
    shifts = np.concatenate(shifts)
    return {
        "amplitude_deg": amplitude_deg,
        "segment_px": segment_px,
        "focal_length_px": cam.fx,
        "edges": int(len(shifts) // draws),
        "draws_per_edge": draws,
        "end_shift_px_mean": float(shifts.mean()),
        "end_shift_px_p95": float(np.percentile(shifts, 95)),
        "end_shift_px_max": float(shifts.max()),
        "paper": "0.05 deg is +-1 pixel at the ends of a 300 pixel segment (Section VI-A)",
    }


def tails_figure(rows: list[dict]):
    """Tail median and max (mm) against lambda T, one line per noise level, with the paper's values as markers."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 3.8))
    axes = fig.subplots(1, 2, sharex=True)
    noises = sorted({r["noise_deg"] for r in rows})
    for k, (key, title, paper_index) in enumerate((("tail_median_position_mm", "tail median", 0),
                                                  ("tail_max_position_mm", "tail max", 1))):
        ax = axes[k]
        for noise in noises:
            cells = sorted((r for r in rows if r["noise_deg"] == noise), key=lambda r: r["gain_times_period"])
            line, = ax.plot([r["gain_times_period"] for r in cells], [r[key] for r in cells], "o-", label=f"{noise:g} deg")
            if noise in PAPER_TAILS_MM:
                ax.axhline(PAPER_TAILS_MM[noise][paper_index], color=line.get_color(), ls="--", lw=0.8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("lambda T (gain x camera period)")
        ax.set_ylabel("position error (mm)")
        ax.set_title(f"VI-D {title} (dashed: the paper)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7, title="edge noise")
    fig.tight_layout()
    return fig
