"""The `geometry` study: calibration error and VI-D tails against the camera distance and the leg radius (R/h).

The edges of a leg of radius R whose axis passes at h from the optical centre make the angle 2 theta,
sin theta = R/h (eq. 15-16); the noise of Section VI-A rotates them by a fixed angle, so both eq. (39)'s
calibration and eq. (17)'s directions degrade as R/h shrinks. The paper gives neither its simulated camera's
pose nor the leg radius: each cell moves our camera along its line of sight (distance to its target) and sets
the radius, then runs `calibrate_linear_batch` (eq. 39, the 64 extremal configurations) and the servo with those
estimates on the batched loop, as the `tails` study does, at each of the paper's noise levels.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from legvision.analysis.batched_loop import simulate_batched_loop
from legvision.analysis.campaign import repetition_seed
from legvision.analysis.studies import (calibrate_linear_batch, check_noise_levels_and_reps, tail_pose_errors,
                                        tail_summary)
from legvision.models.errors import ConfigError, LegvisionError

# The paper's VI-D calibration errors (largest component error of the ^cA_i), mm, per noise level (deg).
PAPER_CALIBRATION_MM = {0.01: 0.5, 0.05: 1.4, 0.1: 10.0}
NEAR = 1.5  # a cell "brackets" the paper's value when within this factor of it


@dataclass(frozen=True)
class GeometryCell:
    camera_distance_m: float  # optical centre to the camera's target point
    leg_radius_m: float
    noise_deg: float

    @property
    def key(self) -> str:
        return f"d{self.camera_distance_m:g}_r{self.leg_radius_m:g}_noise{self.noise_deg:g}"


def check_geometry_grid(distances, radii, noises_deg, reps: int) -> None:
    """ConfigError for an empty sweep, a non-positive distance or radius, a negative noise, reps < 1."""
    if not len(distances) or not len(radii) or not len(noises_deg):
        raise ConfigError("the sweep is empty: give at least one camera distance, one leg radius and one noise level")
    for what, values in (("camera distances", distances), ("leg radii", radii)):
        for v in values:
            if not (np.isfinite(v) and v > 0.0):
                raise ConfigError(f"{what} must be positive lengths in metres, got {v}")
    check_noise_levels_and_reps(noises_deg, reps)


def camera_at_distance(cfg, distance_m: float, leg_radius_m: float):
    """The configuration with the first camera moved along its line of sight to `distance_m` from its target,
    and legs of radius `leg_radius_m`."""
    cam = cfg.camera_settings
    target, position = np.asarray(cam.target, float), np.asarray(cam.position, float)
    sight = (position - target) / np.linalg.norm(position - target)
    return cfg.with_overrides([("camera", "position", tuple(float(v) for v in target + distance_m * sight)),
                               ("robot", "leg_radius", float(leg_radius_m))])


def mean_axis_distance(cfg) -> float:
    """The mean distance h (m) of the legs' axes from the optical centre at the home pose (eq. 15's ^ch)."""
    from legvision.models.camera import observe_legs

    obs = observe_legs(cfg.geometry, cfg.camera, cfg.geometry.home_pose())
    m = np.cross(obs.p_CA, obs.u_C)
    return float(np.mean(np.linalg.norm(m, axis=-1)))


def geometry_cell(cfg, cell: GeometryCell, gain_times_period: float, reps: int, seed: int) -> dict:
    """One cell: calibration error (median and 90th percentile over `reps` linear calibrations of the largest
    component error) and the servo tails with those calibrations at lambda T = `gain_times_period`. A setting the
    calibration cannot use (legs out of the image, overlapping cylinders) gives a row with its `error`."""
    row = {"camera_distance_m": cell.camera_distance_m, "leg_radius_m": cell.leg_radius_m, "noise_deg": cell.noise_deg,
           "gain_times_period": gain_times_period, "reps": reps}
    try:
        cell_cfg = camera_at_distance(cfg, cell.camera_distance_m, cell.leg_radius_m)
        h = mean_axis_distance(cell_cfg)
        p_CA, error = calibrate_linear_batch(cell_cfg, cell.noise_deg, reps, seed)
        run_cfg = cell_cfg.with_overrides([("controller", "gain", gain_times_period * cfg.camera_settings.rate_hz),
                                           ("noise", "amplitude_deg", cell.noise_deg)])
        result = simulate_batched_loop(run_cfg, [repetition_seed(seed + 1, r) for r in range(reps)], p_CA_estimates=p_CA)
        tails = tail_summary(tail_pose_errors(run_cfg, result))
    except LegvisionError as exc:
        return dict(row, error=str(exc))
    return dict(row, mean_axis_distance_m=h, radius_over_h=cell.leg_radius_m / h,
                calibration_max_component_error_mm_median=1e3 * float(np.median(error)),
                calibration_max_component_error_mm_p90=1e3 * float(np.percentile(error, 90)),
                **tails, safe_stop_samples_max=int(result.safe_stop_samples.max()))


def paper_bracketing(rows: list[dict]) -> dict:
    """Per paper noise level, the (distance, radius) cells whose median calibration error lies within NEAR of the
    paper's, and whether one setting matches all three noise levels."""
    out, per_setting = {}, {}
    for noise, paper in PAPER_CALIBRATION_MM.items():
        near = [(r["camera_distance_m"], r["leg_radius_m"]) for r in rows
                if "error" not in r and abs(r["noise_deg"] - noise) < 1e-12
                and paper / NEAR <= r["calibration_max_component_error_mm_median"] <= NEAR * paper]
        out[f"{noise:g}"] = {"paper_calibration_error_mm": paper, "matching_distance_radius": near}
        for s in near:
            per_setting.setdefault(s, set()).add(noise)
    out["matching_all_three"] = [s for s, n in per_setting.items() if len(n) == len(PAPER_CALIBRATION_MM)]
    return out


def geometry_figure(rows: list[dict]):
    """Median calibration error and tail median against the camera distance, one line per leg radius, per noise."""
    from matplotlib.figure import Figure

    ok = [r for r in rows if "error" not in r]
    noises = sorted({r["noise_deg"] for r in ok})
    radii = sorted({r["leg_radius_m"] for r in ok})
    fig = Figure(figsize=(4.2 * max(1, len(noises)), 6.4))
    axes = np.atleast_2d(fig.subplots(2, max(1, len(noises)), squeeze=False))
    for j, noise in enumerate(noises):
        for radius in radii:
            cells = sorted((r for r in ok if r["noise_deg"] == noise and r["leg_radius_m"] == radius),
                           key=lambda r: r["camera_distance_m"])
            x = [r["camera_distance_m"] for r in cells]
            axes[0, j].plot(x, [r["calibration_max_component_error_mm_median"] for r in cells], "o-",
                            label=f"R = {1e3 * radius:g} mm")
            axes[1, j].plot(x, [r["tail_median_position_mm"] for r in cells], "o-", label=f"R = {1e3 * radius:g} mm")
        if noise in PAPER_CALIBRATION_MM:
            axes[0, j].axhline(PAPER_CALIBRATION_MM[noise], color="k", ls="--", lw=0.8, label="paper")
        axes[0, j].set_title(f"{noise:g} deg: calibration (largest component)")
        axes[1, j].set_title(f"{noise:g} deg: servo tail median")
        for i in range(2):
            axes[i, j].set_yscale("log")
            axes[i, j].set_xlabel("camera distance to its target (m)")
            axes[i, j].set_ylabel("error (mm)")
            axes[i, j].grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    return fig
