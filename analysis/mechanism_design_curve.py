"""Accuracy of the 2005 method against the number of step-1 poses, designed by the CRLB and random (issue 15).

For each number N of poses per locked actuator, the whole simulated experiment (analysis/mechanism_experiment.py)
runs over a few seeds with the poses chosen by the criterion, and again with N random choices among the same
candidates; the medians over the seeds of the true joint-centre error of step 1 (eq. 4), the largest parameter
error and, for the I4, the spread of the displacement gaps (Section V-E) are reported.
"""
from __future__ import annotations

import numpy as np

from legvision.analysis.mechanism_design import PoseDesign
from legvision.analysis.mechanism_experiment import run

CURVE_KEYS = ("joint_centre_error_rms_mm", "max_parameter_error_mm", "displacement_gap_std_mm_after")


def design_curve(mechanism: str, counts, criterion: str, noise_rad: float, seed: int, seeds: int, camera_locations: int,
                 pose_set_size: int = 20, candidates: int = 40, observed=None, progress=None, weighted_centres: bool = False) -> dict:
    """Rows {criterion, poses, medians of CURVE_KEYS over seeds seed..seed+seeds-1} for `criterion` and random;
    weighted_centres: step 1 by the weighted eq. (4) (leg_calibration.weighted_joint_centre)."""
    rows = []
    for crit in dict.fromkeys((criterion, "random")):
        for n in counts:
            if progress:
                progress(f"{crit}, {n} poses per locked actuator, {seeds} seeds")
            results = [run(mechanism, noise_rad, seed + s, camera_locations, n, pose_set_size, observed,
                           pose_design=PoseDesign(crit, candidates), weighted_centres=weighted_centres) for s in range(seeds)]
            row = {"criterion": crit, "poses": int(n)}
            for key in CURVE_KEYS:
                if key in results[0]:
                    row[key] = float(np.median([r[key] for r in results]))
            rows.append(row)
    return {"mechanism": mechanism, "noise_deg": float(np.rad2deg(noise_rad)), "seed": seed, "seeds": seeds,
            "candidates": candidates, "camera_locations": camera_locations, "rows": rows}


def design_curve_table(curve: dict) -> str:
    """The curve as a Markdown table (medians over the seeds)."""
    keys = [k for k in CURVE_KEYS if k in curve["rows"][0]]
    lines = [f"{curve['mechanism']}, {curve['noise_deg']:g} deg, medians over {curve['seeds']} seeds, {curve['candidates']} candidates",
             "| criterion | poses | " + " | ".join(keys) + " |", "| --- | --- |" + " --- |" * len(keys)]
    for r in curve["rows"]:
        lines.append(f"| {r['criterion']} | {r['poses']} | " + " | ".join(f"{r[k]:.3f}" for k in keys) + " |")
    return "\n".join(lines)
