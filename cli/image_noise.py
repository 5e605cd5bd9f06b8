"""`legvision image-noise`: how noisy are edges measured in rendered images, and which --noise-deg mimics them."""
from __future__ import annotations

from pathlib import Path

HELP = "measure tracked-edge errors in rendered frames and the matching noise amplitude of the Section VI-A model"
DESCRIPTION = (
    "Render the plant at random reachable poses (VTK, the configured camera), track the leg edges with "
    "the OpenCV tracker and compare them with the exact projection (eq. 15-16 of the 2006 paper): angle "
    "error of h^e, image-line angle and offset, fully visible vs occluded legs, render and tracking time "
    "per frame. Reports the amplitude of the paper's noise model (Section VI-A) with the same mean and RMS "
    "error, i.e. the --noise-deg the geometric camera should use to mimic the images, and optionally "
    "calibrates eq. (39) from rendered images of the 64 extremal configurations beside the geometric camera "
    "at that amplitude. Writes image_noise.json, image_noise.png and annotated frames to --out."
)


def add_arguments(p):
    p.add_argument("--frames", type=int, default=40, help="number of random poses rendered and tracked (default 40)")
    p.add_argument("--seed", type=int, default=None, help="seed of the pose and motion draws (default: the configuration's noise seed)")
    p.add_argument("--out", default="results/image_noise", help="output folder (default results/image_noise)")
    p.add_argument("--no-calibration", action="store_true", help="skip the calibration from rendered extremal configurations")
    p.add_argument("--annotated", type=int, default=3, help="annotated frames written (default 3)")
    p.add_argument("--closed-loop", action="store_true",
                   help="also servo the default scenario through rendered images and through the geometric camera "
                        "(exact and at the matching amplitude): closed_loop.json, E_sq.png, camera frames and camera_servo.gif")


def run(args) -> int:
    from legvision.cli.common import checked_seed, claim_output_folder
    from legvision.models.config import load_config
    from legvision.models.errors import ConfigError
    from legvision.models.progress import progress_callback

    if args.frames < 1:
        raise ConfigError(f"--frames must be at least 1, got {args.frames}")
    if args.annotated < 0:
        raise ConfigError(f"--annotated must be non-negative, got {args.annotated}")
    cfg = load_config(args.config, args.set)
    seed = checked_seed(cfg, args.seed)
    out = Path(args.out)
    claim_output_folder(out, args)

    import numpy as np

    from legvision.analysis import image_noise as imn
    from legvision.analysis.rendered_calibration import rendered_calibration
    from legvision.analysis.render_media import annotate_frame, write_png
    from legvision.diagrams.posed_legs_scene import PosedLegsScene
    from legvision.models.io import write_json_atomic

    rng = np.random.default_rng(seed)
    poses = imn.random_reachable_poses(cfg, rng, args.frames)
    if not poses:
        raise ConfigError("no reachable pose shows all six legs to this camera")
    scene = PosedLegsScene(cfg)
    rec = imn.measure_frames(cfg, poses, rng, progress_callback("image-noise", unit="frame"), scene=scene)
    summary = imn.summarize(rec)
    full = np.array(rec.valid) & np.array(rec.fully_visible)
    errors = np.array(rec.angle)[full]
    if errors.size == 0:
        raise ConfigError("no fully visible leg was tracked: nothing to compare")
    summary["matching"] = imn.matching_amplitude(cfg, poses, errors, rng)
    a = summary["matching"]["matching_noise_deg_mean"]
    if not args.no_calibration:
        summary["calibration"] = rendered_calibration(cfg, rng, a, scene=scene,
                                                          progress=progress_callback("image-noise calibration", unit="repetition"))
    summary.update(frames=len(poses), seed=seed, config=cfg.source,
                   camera={"width": cfg.camera.width, "height": cfg.camera.height, "fx": cfg.camera.fx})
    if args.closed_loop:
        summary["closed_loop"], results = imn.closed_loop_comparison(cfg, round(a, 4))
        imn.plot_E_sq(results, out / "E_sq.png")
        from legvision.analysis.render_media import write_servo_media

        write_servo_media(cfg, results["rendered"], out / "servo_frames")
    write_json_atomic(out / "image_noise.json", summary)
    _figure(cfg, poses, errors, a, rng, out / "image_noise.png")
    for k in np.linspace(0, len(poses) - 1, min(args.annotated, len(poses))).round().astype(int):
        _annotated(cfg, scene, poses[k], out / f"annotated_{k:03d}.png", annotate_frame, write_png)
    _print(summary, out)
    return 0


def _annotated(cfg, scene, X, path, annotate_frame, write_png):
    from legvision.models.leg_edge_tracking import LegEdgeTracking, TrackerSettings

    tracking = LegEdgeTracking(cfg.geometry, cfg.camera, TrackerSettings(observed_length=scene.observed_length))
    rgba = scene.render(X)
    _, res = tracking.track(tracking.start(X), rgba)
    write_png(path, annotate_frame(rgba, cfg, res.edges, res.valid, scene.observed_length, "tracked edges (green)"))


def _figure(cfg, poses, errors, amplitude_deg, rng, path):
    import numpy as np

    from legvision.analysis.image_noise import model_angle_errors
    from legvision.models.io import new_figure, save_figure_atomic

    model = model_angle_errors(cfg, poses, np.deg2rad(amplitude_deg), rng)
    fig = new_figure(figsize=(6.4, 3.6))
    ax = fig.subplots()
    bins = np.linspace(0, max(np.degrees(errors).max(), np.degrees(model).max()) * 1.05, 40)
    ax.hist(np.degrees(errors), bins=bins, alpha=0.6, density=True, label="tracker, fully visible legs")
    ax.hist(np.degrees(model), bins=bins, alpha=0.6, density=True, label=f"Section VI-A model, {amplitude_deg:.3f} deg")
    ax.set_xlabel("angle between measured and exact h^e (deg)")
    ax.set_ylabel("density")
    ax.legend()
    ax.set_title("Edge error: rendered images vs the noise model at the matching amplitude")
    save_figure_atomic(fig, path)


def _print(s, out):
    fv = s["angle_error_deg_fully_visible"]
    off = s["offset_px_fully_visible"]
    m = s["matching"]
    print(f"frames {s['frames']}: {s['fully_visible_edges']} fully visible edges, tracked {100 * s['fully_visible_tracked_share']:.1f} %")
    print(f"  h^e angle error (deg): mean {fv['mean']:.4f}, RMS {fv['rms']:.4f}, p95 {fv['p95']:.4f}, max {fv['max']:.4f}")
    print(f"  image-line offset (px): mean {off['mean']:+.3f}, std {off['std']:.3f}; image angle mean "
          f"{s['image_angle_error_deg_fully_visible']['mean']:.4f} deg")
    print(f"  occluded edges: {s['occluded_edges']}, tracked {100 * s['occluded_tracked_share']:.1f} %, "
          f"their angle error mean {s['angle_error_deg_occluded_tracked'].get('mean', float('nan')):.4f} deg")
    print(f"  matching noise model amplitude: {m['matching_noise_deg_mean']:.4f} deg (same mean), "
          f"{m['matching_noise_deg_rms']:.4f} deg (same RMS) -> use --noise-deg {m['matching_noise_deg_mean']:.3f}")
    rt = s["render_plus_track_ms"]
    print(f"  time per frame (ms): render {s['render_ms']['median']:.1f}, track {s['track_ms']['median']:.1f}, "
          f"total median {rt['median']:.1f}, p90 {rt['p90']:.1f}")
    c = s.get("calibration")
    if c and "error" not in c:
        print(f"  calibration eq. (39) from {c['configurations']} rendered extremal configurations: point error RMS "
              f"{c['rendered_point_error_mm_rms']:.2f} mm, max {c['rendered_point_error_mm_max']:.2f} mm; geometric camera at "
              f"{c['geometric_noise_deg']:.3f} deg: RMS {c['geometric_point_error_mm_rms_median']:.2f} mm, max "
              f"{c['geometric_point_error_mm_max_median']:.2f} mm (median of {c['geometric_repetitions']})")
    elif c:
        print(f"  calibration: {c['error']}")
    for name, r in s.get("closed_loop", {}).items():
        print(f"  closed loop {name}: final error {r['final_position_error_mm']:.3f} mm, {r['final_orientation_error_deg']:.4f} deg; "
              f"E^T E at 1 s {r['E_sq_at_s'].get('1', float('nan')):.2e}, floor {r['E_sq_floor_last_2s_median']:.2e}; "
              f"real-time factor {r['real_time_factor']:.2f}")
    print(f"written: {out}/image_noise.json, image_noise.png, annotated_*.png" + (", E_sq.png, servo_frames/" if "closed_loop" in s else ""))
