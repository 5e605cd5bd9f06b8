"""Calibration through rendered images: eq. (39) (or the refined bundle) on the leg edges tracked in rendered frames
of the extremal configurations (2006 paper, Section VI-C), beside the geometric camera at the matched noise."""
from __future__ import annotations

import time

import numpy as np

from legvision.analysis.calibration import (
    CalibrationEstimate,
    estimate_linear_batch,
    estimate_refined,
    extremal_configurations,
    kinematic_edges,
    partial_mask,
)
from legvision.analysis.campaign import run_campaign, summarize
from legvision.diagrams.posed_legs_scene import PosedLegsScene
from legvision.models.errors import CalibrationError
from legvision.models.leg_edge_tracking import LegEdgeTracking, TrackerSettings

FULLY_VISIBLE = 0.99  # share of the tube's silhouette showing its own label


def rendered_extremal_edges(cfg, problem, scene=None, progress=None, on_frame=None):
    """Tracked edges (n, 6, 2, 3), zeros where lost, and tracked flags (n, 6) of a CalibrationProblem's poses.

    The tracker starts each configuration from its nominal pose (forward kinematics of the commanded
    lengths, as the real robot would): the drop-in for analysis.calibration.kinematic_edges.
    on_frame(k, rgba, TrackResult), if given, sees every rendered frame (annotated media).
    """

    scene = scene or PosedLegsScene(cfg)
    tracking = LegEdgeTracking(cfg.geometry, cfg.camera, TrackerSettings(observed_length=scene.observed_length))
    edges = np.zeros((problem.n, 6, 2, 3))
    tracked = np.zeros((problem.n, 6), bool)
    for k, X in enumerate(problem.X_WE):
        rgba = scene.render(X)
        _, res = tracking.track(tracking.start(X), rgba)
        edges[k], tracked[k] = res.edges, res.valid
        if on_frame:
            on_frame(k, rgba, res)
        if progress:
            progress(k + 1, problem.n)
    return edges, tracked


def estimate_from_tracked(edges, tracked, q, method: str, radius: float, amplitude_rad: float, p_WA_design=None):
    """^cA_i from tracked extremal edges (n, 6, 2, 3) with lost legs (tracked (n, 6) False).

    linear: eq. (39) per leg on the configurations where that leg was tracked (a lost leg is left out,
    never guessed); refined: the bundle adjustment (analysis.calibration.estimate_refined) on the
    configurations with all six legs tracked, started from the linear estimate.
    Returns (CalibrationEstimate, configurations used by the refined bundle or None).
    """

    p_CA, cov = np.zeros((6, 3)), np.zeros((6, 3, 3))
    for i in range(6):
        H = edges[tracked[:, i], i]  # (m, 2, 3)
        if np.linalg.matrix_rank(H.reshape(-1, 3)) < 3 or len(H) < 2:
            raise CalibrationError(f"eq. (39) is singular for leg {i}: tracked in {len(H)} configuration(s) only")
        A, C = estimate_linear_batch(H[:, None], radius)
        p_CA[i], cov[i] = A[0], C[0]
    linear = CalibrationEstimate("linear", p_CA, cov, {"configurations_per_leg": tracked.sum(0).tolist()})
    if method == "linear":
        return linear, None
    full = tracked.all(axis=1)
    if full.sum() < 3:
        raise CalibrationError(f"the refined bundle needs 3 configurations with all six legs tracked, got {int(full.sum())}")
    est = estimate_refined(edges[full], q[full], radius, amplitude_rad, initial=linear, p_WA_design=p_WA_design)
    return est, np.flatnonzero(full)


def rendered_calibration(cfg, rng, amplitude_deg: float, repetitions: int = 50, scene=None, progress=None) -> dict:
    """Eq. (39) from tracked edges of the extremal configurations vs the geometric camera at `amplitude_deg`.

    A leg lost in a configuration has zero edges there, which drop out of its least squares
    (they add nothing to H^T H nor to the right-hand side of eq. 39).
    """

    problem = extremal_configurations(cfg.geometry, cfg.camera)
    edges, tracked = rendered_extremal_edges(cfg, problem, scene, progress)
    if np.any(tracked.sum(0) < 3):
        return {"configurations": problem.n, "error": f"legs tracked in fewer than 3 configurations: {np.flatnonzero(tracked.sum(0) < 3).tolist()}"}
    p_CA = estimate_from_tracked(edges, tracked, problem.q, "linear", cfg.geometry.leg_radius, 0.0)[0].p_CA
    err_rendered = 1e3 * np.linalg.norm(p_CA - problem.p_CA_true, axis=1)
    geo = []
    for _ in range(repetitions):
        e = kinematic_edges(problem, np.deg2rad(amplitude_deg), rng)
        seen = partial_mask(problem.visible)  # geometric camera with self-occlusion: its hidden legs left out
        geo.append(1e3 * np.linalg.norm(estimate_linear_batch(e, cfg.geometry.leg_radius, seen)[0] - problem.p_CA_true, axis=1))
    geo = np.array(geo)
    return {
        "configurations": problem.n,
        "legs_tracked_per_configuration_min": int(tracked.sum(1).min()),
        "configurations_tracked_per_leg": tracked.sum(0).tolist(),
        "rendered_point_error_mm": err_rendered.tolist(),
        "rendered_point_error_mm_max": float(err_rendered.max()),
        "rendered_point_error_mm_rms": float(np.sqrt(np.mean(err_rendered**2))),
        "geometric_noise_deg": amplitude_deg,
        "geometric_repetitions": repetitions,
        "geometric_point_error_mm_rms_median": float(np.median(np.sqrt(np.mean(geo**2, axis=1)))),
        "geometric_point_error_mm_max_median": float(np.median(geo.max(axis=1))),
    }


# Mean-matching amplitude of the Section VI-A model measured on the rendered images (docs/image_loop.md:
# `legvision image-noise --frames 40`, default configuration): the edge noise assumed by
# `legvision calibrate --camera rendered` for weighting (refined), the CRLB and the geometric comparison.
RENDERED_MATCHED_NOISE_DEG = 0.03


def calibrate_from_images(cfg, problem, method: str, assumed_noise_deg: float, seed: int, geometric_reps: int,
                          progress=None, on_frame=None, scene=None) -> tuple[dict, dict]:
    """Calibration (eq. 39, or the refined bundle) from rendered images of the extremal configurations.

    The images and the tracker are deterministic, so this is ONE repetition; beside it, a campaign of
    `geometric_reps` repetitions of the geometric camera at `assumed_noise_deg` (the matched
    amplitude). Returns (summary in the format of analysis.campaign.summarize plus the rendered
    and geometric figures, repetition 0 as written by analysis.campaign).
    """

    t0 = time.perf_counter()
    edges, tracked = rendered_extremal_edges(cfg, problem, scene=scene, progress=progress, on_frame=on_frame)
    amplitude = float(np.deg2rad(assumed_noise_deg))
    est, bundle_configs = estimate_from_tracked(edges, tracked, problem.q, method, cfg.geometry.leg_radius,
                                                amplitude, p_WA_design=cfg.geometry.p_WA)
    err = est.p_CA - problem.p_CA_true
    rep = {"rep": 0, "method": method, "p_CA": est.p_CA, "p_CA_std": est.p_CA_std,
           "point_error_m": np.linalg.norm(err, axis=1), "max_component_error_m": float(np.max(np.abs(err))),
           "tracked": tracked}
    if method == "refined":
        rep["joint_offsets_m"] = est.extra["joint_offsets"]
        rep["iterations"] = est.extra["iterations"]
    wall = time.perf_counter() - t0
    summary = summarize(problem, method, assumed_noise_deg, seed, [rep])
    geo = run_campaign(problem, method, assumed_noise_deg, geometric_reps, seed, progress=False).summary
    summary.update({
        "camera": "rendered",
        "path": "kinematic",
        "backend": "in-process",
        "noise_deg_meaning": "assumed edge noise (matched amplitude of the rendered images): CRLB, refined weights, geometric comparison",
        "repetitions_note": "rendered images and the tracker are deterministic: one repetition; --reps sets the geometric comparison's",
        "point_error_mm": (1e3 * rep["point_error_m"]).tolist(),
        "configurations_tracked_per_leg": tracked.sum(0).tolist(),
        "configurations_with_all_legs_tracked": int(tracked.all(axis=1).sum()),
        "refined_bundle_configurations": None if bundle_configs is None else len(bundle_configs),
        "geometric_at_matched_noise": {k: geo[k] for k in ("noise_deg", "reps", "median_point_error_mm", "rms_point_error_mm",
                                                           "median_max_component_error_mm", "worst_component_error_mm",
                                                           "crlb_rms_point_error_mm")},
        "wall_time_s": wall,
        "seconds_per_configuration": wall / problem.n,
    })
    return summary, rep
