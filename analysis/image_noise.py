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

from legvision.models.camera import observe_legs
from legvision.models.hexapod import leg_lengths, within_stroke
from legvision.models.noise import perturb_unit_vectors
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec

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


def small_motion(X: Pose, rng: np.random.Generator, shift=0.003, angle_deg=0.3) -> Pose:
    """X moved by a random twist of at most `shift` m and `angle_deg` deg (one camera period)."""
    w = rng.normal(size=3)
    w *= np.deg2rad(angle_deg) * rng.uniform() / np.linalg.norm(w)
    d = rng.normal(size=3)
    d *= shift * rng.uniform() / np.linalg.norm(d)
    return Pose(rotation_from_rotvec(w) @ X.R, X.p + d)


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


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (rad) between unit vectors (..., 3)."""
    return np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0))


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
    from legvision.diagrams.posed_legs_scene import PosedLegsScene
    from legvision.systems.leg_edge_tracker import LegEdgeTrackerCore, TrackerSettings

    scene = scene or PosedLegsScene(cfg)
    g, cam = cfg.geometry, cfg.camera
    core = LegEdgeTrackerCore(g, cam, TrackerSettings(observed_length=scene.observed_length))
    rec = FrameRecords([], [], [], [], [], [], [], [])
    for k, X in enumerate(poses):
        core.reset(small_motion(X, rng))
        t0 = time.perf_counter()
        rgba = scene.render(X)
        t1 = time.perf_counter()
        res = core.track(rgba)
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
        "render_ms": _timing(rec.render_s),
        "track_ms": _timing(rec.track_s),
        "render_plus_track_ms": _timing(np.array(rec.render_s) + np.array(rec.track_s)),
    }


def _timing(seconds) -> dict:
    ms = 1e3 * np.asarray(seconds, float)
    return {"median": float(np.median(ms)), "p90": float(np.percentile(ms, 90)), "max": float(ms.max())}


def rendered_extremal_edges(cfg, problem, scene=None, progress=None, on_frame=None):
    """Tracked edges (n, 6, 2, 3), zeros where lost, and tracked flags (n, 6) of a CalibrationProblem's poses.

    The tracker starts each configuration from its nominal pose (forward kinematics of the commanded
    lengths, as the real robot would): the drop-in for analysis.calibration.kinematic_edges.
    on_frame(k, rgba, TrackResult), if given, sees every rendered frame (annotated media).
    """
    from legvision.diagrams.posed_legs_scene import PosedLegsScene
    from legvision.systems.leg_edge_tracker import LegEdgeTrackerCore, TrackerSettings

    scene = scene or PosedLegsScene(cfg)
    core = LegEdgeTrackerCore(cfg.geometry, cfg.camera, TrackerSettings(observed_length=scene.observed_length))
    edges = np.zeros((problem.n, 6, 2, 3))
    tracked = np.zeros((problem.n, 6), bool)
    for k, X in enumerate(problem.X_WE):
        core.reset(X)
        rgba = scene.render(X)
        res = core.track(rgba)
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
    from legvision.analysis.calibration import CalibrationEstimate, estimate_linear_batch, estimate_refined
    from legvision.models.errors import CalibrationError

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
    from legvision.analysis.calibration import estimate_linear_batch, extremal_configurations, kinematic_edges, partial_mask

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


def stderr_progress(label: str, every: int = 10):
    """A progress callback writing 'label k/n' to stderr every `every` items and at the end."""
    def report(k, n):
        if k % every == 0 or k == n:
            sys.stderr.write(f"{label} {k}/{n}\n")
            sys.stderr.flush()
    return report


def closed_loop_comparison(cfg, noise_deg: float, duration: float | None = None) -> tuple[dict, dict]:
    """The default scenario servoed through rendered images, and through the geometric camera without
    noise and at `noise_deg` (the matching amplitude). Returns (summaries by name, results by name)."""
    from legvision.diagrams.closed_loop import simulate_closed_loop

    runs = {
        "rendered": dict(camera="rendered"),
        "geometric_exact": dict(camera="geometric", noise_deg=0.0),
        "geometric_matched_noise": dict(camera="geometric", noise_deg=noise_deg),
    }
    results, summaries = {}, {}
    for name, kw in runs.items():
        sys.stderr.write(f"image-noise: closed loop, {name}\n")
        r = simulate_closed_loop(cfg, duration=duration, **kw)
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
    from legvision.diagrams.figures import error_history_figure

    labelled = {f"{name} ({r.summary.get('camera_rate_hz', 0):g} Hz)": r for name, r in results.items()}
    error_history_figure(labelled, path, "Servo error: rendered images vs geometric camera")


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
    from legvision.analysis.campaign import run_campaign, summarize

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


def benchmark_rendered_frames(cfg, frames: int = 30, region_of_interest: bool = True, progress=None) -> dict:
    """Render + tracking time per frame in the closed loop's own systems (diagrams.rendered_camera).

    The plant is posed along the straight path from the start to the goal of the default scenario
    (`frames` camera frames); each frame is one periodic update of the tracker, timed as the render of
    its input image and the tracking. Also the mean angle error of the tracked h^e (eq. 15-16) and the
    share of the image rendered.
    """
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from legvision.diagrams.closed_loop import scenario_poses
    from legvision.diagrams.plant import add_actuated_hexapod
    from legvision.diagrams.rendered_camera import add_rendered_leg_camera
    from legvision.models.so3 import rotvec_from_rotation

    start, goal = scenario_poses(cfg)
    builder = DiagramBuilder()
    hexapod = add_actuated_hexapod(builder, cfg)
    source = builder.AddSystem(ConstantVectorSource(np.zeros(6)))
    builder.Connect(source.get_output_port(), hexapod.command_input)
    cam = add_rendered_leg_camera(builder, hexapod, cfg, start_pose=start, region_of_interest=region_of_interest)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    tracker, tracker_context = cam.tracker, cam.tracker.GetMyContextFromRoot(context)
    image_port = tracker.get_input_port(0)
    w = rotvec_from_rotation(goal.R @ start.R.T)
    render_s, track_s, errors, share = [], [], [], []
    for k in range(frames):
        s = k / max(frames - 1, 1)
        X = Pose(rotation_from_rotvec(s * w) @ start.R, start.p + s * (goal.p - start.p))
        hexapod.set_initial_pose(context, X)
        t0 = time.perf_counter()
        image = image_port.Eval(tracker_context)
        t1 = time.perf_counter()
        update = tracker.EvalUniquePeriodicDiscreteUpdate(tracker_context)  # tracks the (cached) image
        t2 = time.perf_counter()
        tracker_context.SetDiscreteState(update.value())
        render_s.append(t1 - t0)
        track_s.append(t2 - t1)
        share.append(image.width() * image.height() / (cfg.camera.width * cfg.camera.height))
        edges = cam.leg_edges_output.Eval(tracker_context).reshape(6, 2, 3)
        valid = cam.leg_visibility_output.Eval(tracker_context) > 0.5
        exact = observe_legs(cfg.geometry, cfg.camera, X).edges
        errors += angle_between(edges[valid], exact[valid]).ravel().tolist()
        if progress:
            progress(k + 1, frames)
    return {"frames": frames, "region_of_interest": region_of_interest,
            "render_ms": _timing(render_s), "track_ms": _timing(track_s),
            "render_plus_track_ms": _timing(np.array(render_s) + np.array(track_s)),
            "rendered_image_share_mean": float(np.mean(share)),
            "tracked_edges": len(errors), "angle_error_deg_mean": float(np.degrees(np.mean(errors))) if errors else None}


def bench_main(argv=None) -> int:
    """`python -m analysis.image_noise [--frames N] [--full-image] [--out FILE]`: render + tracking per frame."""
    import argparse
    import json

    from legvision.models.config import load_config
    from legvision.models.io import write_json_atomic

    p = argparse.ArgumentParser(prog="python -m analysis.image_noise",
                                description="Render + tracking time per frame of the rendered camera (closed-loop systems).")
    p.add_argument("--frames", type=int, default=30, help="frames along the default scenario's path (default: 30)")
    p.add_argument("--full-image", action="store_true", help="also time the whole-image render (no region of interest)")
    p.add_argument("--config", default=None, help="configuration file (default: models/default_config.toml)")
    p.add_argument("--out", default=None, metavar="FILE", help="also write the JSON result to FILE")
    args = p.parse_args(argv)
    if args.frames < 1:
        p.error("--frames must be at least 1")
    cfg = load_config(args.config)
    with open("/proc/loadavg") as f:
        load = f.read().split()[:3]
    result = {"load_average_before": [float(v) for v in load],
              "region_of_interest": benchmark_rendered_frames(cfg, args.frames, True)}
    if args.full_image:
        result["full_image"] = benchmark_rendered_frames(cfg, args.frames, False)
    print(json.dumps(result, indent=1))
    if args.out:
        write_json_atomic(args.out, result)
    return 0


if __name__ == "__main__":
    sys.exit(bench_main())
