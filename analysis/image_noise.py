"""Measured image noise: tracked edges in rendered frames vs the exact projection (eq. 15-16, 2006 paper).

Over random reachable poses, each frame is rendered (diagrams.posed_legs_scene: the real plant's
visuals), tracked from a prediction a small random motion away (as between two camera frames),
and every valid edge h^e is compared with the exact one:

- angle error: the rotation angle between measured and exact h^e, the quantity the noise model of
  Section VI-A perturbs; also the image-line angle (deg) and the line offset (px, at mid-segment);
- matching amplitude: the `--noise-deg` whose Section VI-A model gives the same mean (and the same
  RMS) angle error, found by applying models.noise.perturb_unit_vectors to the exact edges;
- calibration through images: eq. (39) on the tracked edges of the 64 extremal configurations,
  beside the geometric camera at the matched amplitude (analysis.calibration).

Legs are split by the label image (never seen by the tracker) into fully visible and occluded.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np

from legvision.diagrams.closed_loop import simulate_closed_loop
from legvision.diagrams.figures import error_history_figure
from legvision.diagrams.posed_legs_scene import PosedLegsScene
from legvision.models.camera import observe_legs
from legvision.models.hexapod import leg_lengths, within_stroke
from legvision.models.noise import perturb_unit_vectors
from legvision.models.pose import Pose, small_motion
from legvision.models.so3 import angle_between, rotation_from_rotvec
from legvision.models.leg_edge_tracking import LegEdgeTracking, TrackerSettings

FULLY_VISIBLE = 0.99  # share of the tube's silhouette showing its own label


def random_reachable_poses(cfg, rng: np.random.Generator, n: int, max_shift=0.04, max_angle_deg=10.0) -> list[Pose]:
    """n platform poses around mid-stroke, legs inside the stroke, every leg in the camera's view."""
    g = cfg.geometry
    mid = g.home_pose() @ Pose(np.eye(3), [0, 0, 0.5 * (g.stroke_max - g.stroke_min)])
    poses = []
    for _ in range(100 * n):
        if len(poses) == n:
            break
        w = rng.normal(size=3)
        w *= np.deg2rad(max_angle_deg) * rng.uniform() / np.linalg.norm(w)
        X = Pose(rotation_from_rotvec(w) @ mid.R, mid.p + rng.uniform(-max_shift, max_shift, 3))
        if within_stroke(g, leg_lengths(g, X)) and observe_legs(g, cfg.camera, X).visible.all():
            poses.append(X)
    return poses


def visible_fraction(cfg, labels: np.ndarray, leg_label: int, p_CA, u_C, edges, length: float) -> float:
    """Share of sample points inside the leg's exact silhouette (2 px in from each edge) that show its label."""
    cam = cfg.camera
    ends = cam.project(np.stack([p_CA, p_CA + length * u_C]))
    axis_pts = ends[0] + np.linspace(0.05, 0.95, 60)[:, None] * (ends[1] - ends[0])
    samples = []
    for e in edges:
        l = cam.line_to_pixels(e)
        d = -(axis_pts @ l[:2] + l[2])
        for s in np.linspace(0.1, 0.9, 5):
            samples.append(axis_pts + s * (d[:, None] - 2.0) * l[:2])
    pts = np.round(np.concatenate(samples)).astype(int)
    ok = (pts[:, 0] >= 0) & (pts[:, 0] < cam.width) & (pts[:, 1] >= 0) & (pts[:, 1] < cam.height)
    return float(np.sum(labels[pts[ok, 1], pts[ok, 0]] == leg_label) / len(pts))


def line_errors(camera, measured: np.ndarray, exact: np.ndarray, mid_px: np.ndarray):
    """Image-line angle error (rad) and offset (px, signed outwards) at the mid-segment point of the exact line."""
    lm, le = camera.line_to_pixels(measured), camera.line_to_pixels(exact)
    angle = np.arccos(np.clip(np.abs(lm[:2] @ le[:2]), -1.0, 1.0))
    foot = mid_px - (le[:2] @ mid_px + le[2]) * le[:2]
    return float(angle), float(-(lm @ [*foot, 1.0]))


@dataclass
class FrameRecords:
    """Per-edge records over all frames: angle (rad, h^e), image angle (rad), offset (px), fully visible, valid, leg shown."""

    angle: list
    image_angle: list
    offset: list
    fully_visible: list
    valid: list
    shown: list
    render_s: list
    track_s: list


def measure_frames(cfg, poses, rng, progress=None, scene=None) -> FrameRecords:
    """Render and track each pose (prediction from a small random motion away); compare with eq. (15)-(16)."""

    scene = scene or PosedLegsScene(cfg)
    g, cam = cfg.geometry, cfg.camera
    tracking = LegEdgeTracking(g, cam, TrackerSettings(observed_length=scene.observed_length))
    rec = FrameRecords([], [], [], [], [], [], [], [])
    for k, X in enumerate(poses):
        memory = tracking.start(small_motion(X, rng))
        t0 = time.perf_counter()
        rgba = scene.render(X)
        t1 = time.perf_counter()
        _, res = tracking.track(memory, rgba)
        t2 = time.perf_counter()
        rec.render_s.append(t1 - t0)  # posing the plant + the colour render, as in the closed loop
        rec.track_s.append(t2 - t1)
        labels = scene.label_image()
        obs = observe_legs(g, cam, X)
        for i in range(6):
            shown = visible_fraction(cfg, labels, scene.leg_labels[i], obs.p_CA[i], obs.u_C[i], obs.edges[i], scene.observed_length)
            mid = cam.project(obs.p_CA[i] + 0.5 * scene.observed_length * obs.u_C[i])
            for side in range(2):
                rec.valid.append(bool(res.valid[i]))
                rec.fully_visible.append(shown >= FULLY_VISIBLE)
                rec.shown.append(shown)
                if res.valid[i]:
                    rec.angle.append(float(angle_between(res.edges[i, side], obs.edges[i, side])))
                    a, o = line_errors(cam, res.edges[i, side], obs.edges[i, side], mid)
                    rec.image_angle.append(a)
                    rec.offset.append(o)
                else:
                    rec.angle.append(np.nan)
                    rec.image_angle.append(np.nan)
                    rec.offset.append(np.nan)
        if progress:
            progress(k + 1, len(poses))
    return rec


def model_angle_errors(cfg, poses, amplitude_rad: float, rng) -> np.ndarray:
    """Angle errors (rad) of the Section VI-A model at `amplitude_rad` on the exact edges of `poses`."""
    exact = np.stack([observe_legs(cfg.geometry, cfg.camera, X).edges for X in poses])
    noisy = perturb_unit_vectors(exact, amplitude_rad, rng)
    return angle_between(noisy, exact).ravel()


def matching_amplitude(cfg, poses, errors_rad: np.ndarray, rng, reference_deg: float = 1.0) -> dict:
    """Amplitudes (deg) of the Section VI-A model with the same mean and RMS angle error as `errors_rad`.

    The model's angle error is proportional to its amplitude (small angles), so one reference run
    at `reference_deg` gives the scale: mean = (pi/8) a, RMS = (sqrt(2)/3) a in theory.
    """
    repeats = int(np.ceil(20000 / (12 * len(poses))))  # ~20000 model edges: scale known to ~0.5 %
    ref = model_angle_errors(cfg, poses * repeats, np.deg2rad(reference_deg), rng)
    mean_ratio = float(np.mean(errors_rad) / np.mean(ref))
    rms_ratio = float(np.sqrt(np.mean(errors_rad**2)) / np.sqrt(np.mean(ref**2)))
    return {
        "matching_noise_deg_mean": reference_deg * mean_ratio,
        "matching_noise_deg_rms": reference_deg * rms_ratio,
        "model_mean_over_amplitude": float(np.mean(ref) / np.deg2rad(reference_deg)),
        "model_rms_over_amplitude": float(np.sqrt(np.mean(ref**2)) / np.deg2rad(reference_deg)),
    }


def _stats_deg(x_rad) -> dict:
    x = np.degrees(np.asarray(x_rad, float))
    if x.size == 0:
        return {"n": 0}
    return {"n": int(x.size), "mean": float(x.mean()), "rms": float(np.sqrt(np.mean(x**2))), "median": float(np.median(x)),
            "p95": float(np.percentile(x, 95)), "max": float(x.max())}


def _stats(x) -> dict:
    x = np.asarray(x, float)
    if x.size == 0:
        return {"n": 0}
    return {"n": int(x.size), "mean": float(x.mean()), "std": float(x.std()), "rms": float(np.sqrt(np.mean(x**2))),
            "max_abs": float(np.max(np.abs(x)))}


def summarize(rec: FrameRecords) -> dict:
    angle = np.array(rec.angle)
    valid = np.array(rec.valid)
    full = np.array(rec.fully_visible)
    occluded = ~full
    shown = np.array(rec.shown)
    fv = valid & full
    ov = valid & occluded
    return {
        "edges": int(valid.size),
        "fully_visible_edges": int(full.sum()),
        "fully_visible_tracked_share": float(fv.sum() / max(full.sum(), 1)),
        "angle_error_deg_fully_visible": _stats_deg(angle[fv]),
        "image_angle_error_deg_fully_visible": _stats_deg(np.array(rec.image_angle)[fv]),
        "offset_px_fully_visible": _stats(np.array(rec.offset)[fv]),
        "occluded_edges": int(occluded.sum()),
        "occluded_tracked_share": float(ov.sum() / max(occluded.sum(), 1)),
        "angle_error_deg_occluded_tracked": _stats_deg(angle[ov]),
        "occluded_tracked_min_shown_share": float(shown[ov].min()) if ov.any() else None,
        "render_ms": timing_ms(rec.render_s),
        "track_ms": timing_ms(rec.track_s),
        "render_plus_track_ms": timing_ms(np.array(rec.render_s) + np.array(rec.track_s)),
    }


def timing_ms(seconds) -> dict:
    ms = 1e3 * np.asarray(seconds, float)
    return {"median": float(np.median(ms)), "p90": float(np.percentile(ms, 90)), "max": float(ms.max())}


def closed_loop_comparison(cfg, noise_deg: float, duration: float | None = None) -> tuple[dict, dict]:
    """The default scenario servoed through rendered images, and through the geometric camera without
    noise and at `noise_deg` (the matching amplitude). Returns (summaries by name, results by name)."""

    runs = {
        "rendered": dict(camera="rendered"),
        "geometric_exact": dict(camera="geometric", noise_deg=0.0),
        "geometric_matched_noise": dict(camera="geometric", noise_deg=noise_deg),
    }
    if duration is not None:
        cfg = cfg.with_overrides([("scenario", "duration", duration)])
    results, summaries = {}, {}
    for name, kw in runs.items():
        sys.stderr.write(f"image-noise: closed loop, {name}\n")
        noise = kw.pop("noise_deg", None)
        run_cfg = cfg if noise is None else cfg.with_overrides([("noise", "amplitude_deg", noise)])
        r = simulate_closed_loop(run_cfg, **kw)
        results[name] = r
        s = {k: r.summary[k] for k in ("final_position_error_mm", "final_orientation_error_deg", "final_error_norm_sq",
                                       "fitted_decay_rate", "expected_decay_rate", "real_time_factor", "wall_time_s",
                                       "camera_rate_hz", "noise_deg", "safe_stop_samples", "min_valid_legs") if k in r.summary}
        s["E_sq_at_s"] = {f"{t:g}": float(r.E_sq[np.argmin(np.abs(r.times - t))]) for t in (0, 1, 2, 3, 5, 7, 10) if t <= r.times[-1] + 1e-9}
        s["E_sq_floor_last_2s_median"] = float(np.median(r.E_sq[r.times >= r.times[-1] - 2.0]))
        summaries[name] = s
    return summaries, results


def plot_E_sq(results: dict, path) -> None:
    """E^T E (eq. 20) vs time, log scale, for each run (rendered images vs geometric camera)."""

    labelled = {f"{name} ({r.summary.get('camera_rate_hz', 0):g} Hz)": r for name, r in results.items()}
    error_history_figure(labelled, path, "Servo error: rendered images vs geometric camera")
