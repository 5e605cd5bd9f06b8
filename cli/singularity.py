"""`legvision singularity`: scans of D_inv (eq. 13) and N^T (eq. 29) over a grid of platform poses."""
from __future__ import annotations

import sys

import numpy as np

from legvision.cli.common import add_box_arguments, emit, setup

HELP = "scan the robot's singularities (D_inv) and the control law's (N^T) over a grid of platform poses"
DESCRIPTION = (
    "Scan a regular grid of platform poses (x, y, z, roll, pitch, yaw; RESOLUTION values per axis, so "
    "RESOLUTION^6 poses), keep those with all legs within the stroke, and report for each measure the smallest "
    "inverse condition number and singular value, where it occurs and the fraction of the reachable workspace "
    "below --threshold. Measures: D_inv of eq. (13) in the camera frame about the optical centre (m, rad); "
    "the inverse Jacobian about the platform centre (m, rad; cond 7.29 at home); N^T of eq. (29) at convergence "
    "about the optical centre. Also searches pairs of distinct poses with the same six leg directions, and draws "
    "heat-map slices (PNG). Writes singularity.json and PNGs into --out."
)


# The scan holds every pose at once, about 600 bytes each (measured: 665 MB peak at resolution 10, 10^6
# poses); resolution 12 (3.0e6 poses) stays under 2 GB on the shared machine, 20 would need 38 GB.
MAX_RESOLUTION = 12


def add_arguments(p):
    p.add_argument("--resolution", type=int, default=7, help="grid values per axis, at most 12 (default 7: 117 649 poses)")
    add_box_arguments(p)
    p.add_argument("--threshold", type=float, default=0.02,
                   help="inverse-condition threshold for the 'near singular' fraction (default 0.02)")
    p.add_argument("--slice-resolution", type=int, default=121, help="pixels per side of the heat-map slices (default 121)")
    p.add_argument("--ambiguity-targets", type=int, default=4, help="target poses of the leg-direction ambiguity search (default 4)")
    p.add_argument("--ambiguity-starts", type=int, default=30, help="random starts per target (default 30)")
    p.add_argument("--seed", type=int, help="random seed (default: noise.seed of the configuration)")
    p.add_argument("--json", action="store_true", help="print the JSON summary on stdout")
    p.add_argument("--out", default="results/singularity", help="output folder (default results/singularity)")


def _check(args):
    from legvision.models.errors import ConfigError

    if args.resolution < 1:
        raise ConfigError(f"--resolution must be a positive integer, got {args.resolution}")
    if args.resolution > MAX_RESOLUTION:
        raise ConfigError(f"--resolution {args.resolution} gives {args.resolution ** 6:.2e} poses (about "
                          f"{600e-9 * args.resolution ** 6:.0f} GB of memory); use at most {MAX_RESOLUTION}")
    if not (np.isfinite(args.threshold) and 0 < args.threshold < 1):
        raise ConfigError(f"--threshold must lie in (0, 1), got {args.threshold}")
    if args.slice_resolution < 2:
        raise ConfigError(f"--slice-resolution must be at least 2, got {args.slice_resolution}")
    if args.ambiguity_targets < 0 or args.ambiguity_starts < 1:
        raise ConfigError("--ambiguity-targets must be >= 0 and --ambiguity-starts >= 1")


def run(args) -> int:
    from legvision.analysis.singularity import (
        MEASURES,
        direction_ambiguity_search,
        pose_grid,
        scan_measures,
        summarize_scan,
    )
    from legvision.models.errors import ConfigError
    from legvision.models.hexapod import inverse_kinematics_batch, within_stroke

    cfg, box, seed = setup(args, _check)
    g, cam = cfg.geometry, cfg.camera
    R, p, _ = pose_grid(box, args.resolution)
    if not within_stroke(g, inverse_kinematics_batch(g, R, p)[0]).any():
        raise ConfigError(
            f"no pose of the workspace box is within the stroke [{g.stroke_min}, {g.stroke_max}] m "
            "(check --x/--y/--z and the angle ranges)"
        )
    sys.stderr.write(f"singularity: scanning {len(p)} poses ...\n")
    legs = list(cfg.controller.legs)
    values, reachable, seconds = scan_measures(g, cam, R, p, legs=legs)
    summary = summarize_scan(values, reachable, R, p, args.threshold)
    rates = {m: len(p) / seconds[m] for m in MEASURES}
    sys.stderr.write(f"singularity: {int(reachable.sum())} reachable; ambiguity search ...\n")
    rng = np.random.default_rng(seed)
    best, best_any, solves, returned = (None, None, 0, 0)
    if args.ambiguity_targets > 0:
        best, best_any, solves, returned = direction_ambiguity_search(
            g, box, rng, args.ambiguity_targets, args.ambiguity_starts)
    result = {
        "poses_scanned": len(p),
        "reachable_poses": int(reachable.sum()),
        "reachable_fraction": float(reachable.mean()),
        "resolution": args.resolution,
        "box_low": {"position_m": box.low[:3], "rpy_deg": np.rad2deg(box.low[3:])},
        "box_high": {"position_m": box.high[:3], "rpy_deg": np.rad2deg(box.high[3:])},
        "threshold_inverse_condition": args.threshold,
        "servoed_legs_in_N": legs,
        "min_inverse_condition_D_inv": summary["D_inv_camera"]["min_inverse_condition"],
        "min_inverse_condition_D_platform": summary["D_platform"]["min_inverse_condition"],
        "min_inverse_condition_N": summary["N_camera"]["min_inverse_condition"],
        "measures": summary,
        "reference_points": {
            "D_inv_camera": "eq. (13) in the camera frame, twist of the camera at the optical centre; columns m/s and rad/s",
            "D_platform": "rows [u_i, (B_i - E) x u_i] in the base frame about the platform centre E; metres and radians",
            "N_camera": "eq. (29) N^T (3 x servoed legs by 6) at convergence (u_di = u_i), twist at the optical centre; columns m/s and rad/s",
        },
        "poses_per_second": rates["D_inv_camera"],
        "poses_per_second_note": "poses_per_second = D_inv scan (inverse kinematics + eq. 13 + singular values); per measure below",
        "poses_per_second_all_measures": len(p) / sum(seconds.values()),
        "poses_per_second_D_inv": rates["D_inv_camera"],
        "poses_per_second_D_platform": rates["D_platform"],
        "poses_per_second_N": rates["N_camera"],
        "direction_ambiguity": _ambiguity_json(best, best_any, solves, returned),
        "seed": seed,
        "config": cfg.source,
    }
    result["figures"] = _figures(cfg, box, args, args.out)
    return emit(args, "singularity", result, _text)


def _ambiguity_json(best, best_any, solves, returned):
    def pair(a):
        if a is None:
            return None
        return {
            "direction_mismatch_deg": np.rad2deg(a.direction_mismatch_rad),
            "distance_m": a.distance_m,
            "distance_deg": np.rad2deg(a.distance_rad),
            "both_reachable": a.both_reachable,
            "first": {"position_m": a.X_first.p, "R_WE": a.X_first.R},
            "second": {"position_m": a.X_second.p, "R_WE": a.X_second.R},
        }

    return {
        "solves": solves,
        "returned_to_target": returned,
        "closest_distinct_reachable_pair": pair(best),
        "closest_distinct_pair_any_stroke": pair(best_any),
        "found_coinciding_directions": bool(best is not None and best.direction_mismatch_rad < 1e-6),
    }


def _text(r):
    lines = [f"scanned {r['poses_scanned']} poses, {r['reachable_poses']} within the stroke ({100 * r['reachable_fraction']:.1f} %)"]
    for m, s in r["measures"].items():
        lines.append(
            f"  {m}: min 1/cond {s['min_inverse_condition']:.4f} at p {np.round(s['argmin_position_m'], 3).tolist()} m, "
            f"rpy {np.round(s['argmin_rpy_deg'], 1).tolist()} deg; {100 * s['fraction_below_threshold']:.2f} % below {r['threshold_inverse_condition']}"
        )
    lines.append(f"  speed: D_inv {r['poses_per_second_D_inv']:.0f} poses/s, N^T {r['poses_per_second_N']:.0f} poses/s")
    a = r["direction_ambiguity"]
    c = a["closest_distinct_reachable_pair"]
    lines.append(
        f"  leg-direction ambiguity: {a['solves']} solves, {a['returned_to_target']} back to the target; "
        + ("no distinct reachable pose found" if c is None else
           f"closest distinct reachable pair: directions differ by {c['direction_mismatch_deg']:.3g} deg, poses by "
           f"{1000 * c['distance_m']:.1f} mm / {c['distance_deg']:.1f} deg")
    )
    lines.append("  written: " + ", ".join(r["figures"]) + " and singularity.json")
    return "\n".join(lines)


def _figures(cfg, box, args, out) -> list[str]:
    """Heat maps of log10(1/cond) on three slices; grey = outside the stroke, red = below the threshold."""
    from legvision.analysis.singularity import MEASURES, platform_jacobian_determinant, scan_measures
    from legvision.models.io import new_figure, save_figure_atomic
    from legvision.models.so3 import rotation_from_rpy

    g, n = cfg.geometry, args.slice_resolution
    zc = 0.5 * (box.low[2] + box.high[2])
    slices = [
        ("slice_xy.png", "x (m)", "y (m)", (0, 1), (box.low[0], box.high[0]), (box.low[1], box.high[1]),
         np.array([0, 0, zc, 0, 0, 0.0])),
        ("slice_roll_pitch.png", "roll (deg)", "pitch (deg)", (3, 4), (box.low[3], box.high[3]), (box.low[4], box.high[4]),
         np.array([0, 0, zc, 0, 0, 0.0])),
        # Yaw widened to +-100 deg and the stroke lifted: the yaw singularity (six leg lines dependent) shows.
        ("slice_z_yaw.png", "z (m)", "yaw (deg)", (2, 5), (box.low[2], box.high[2]), (-np.deg2rad(100), np.deg2rad(100)),
         np.array([0, 0, zc, 0, 0, 0.0])),
    ]
    names = []
    for fname, xl, yl, (i, j), (a0, a1), (b0, b1), base in slices:
        A, B = np.meshgrid(np.linspace(a0, a1, n), np.linspace(b0, b1, n), indexing="xy")
        x = np.tile(base, (A.size, 1))
        x[:, i], x[:, j] = A.ravel(), B.ravel()
        R_WE = rotation_from_rpy(x[:, 3:])
        values, reachable, _ = scan_measures(g, cfg.camera, R_WE, x[:, :3], legs=cfg.controller.legs)
        det = platform_jacobian_determinant(g, R_WE, x[:, :3]).reshape(A.shape)
        ax_a = np.rad2deg(A) if i >= 3 else A
        ax_b = np.rad2deg(B) if j >= 3 else B
        fig = new_figure(figsize=(16, 4.6), layout="constrained")
        axes = fig.subplots(1, 3)
        for ax, m in zip(axes, MEASURES):
            ic = values[f"{m}_inverse_condition"].reshape(A.shape)
            im = ax.pcolormesh(ax_a, ax_b, np.log10(np.maximum(ic, 1e-3)), shading="auto", cmap="viridis")
            fig.colorbar(im, ax=ax, label="log10(1/cond)")
            ax.contourf(ax_a, ax_b, (~reachable).reshape(A.shape).astype(float), levels=[0.5, 1.5], colors="white", alpha=0.55)
            ax.contour(ax_a, ax_b, reachable.reshape(A.shape).astype(float), levels=[0.5], colors="k", linewidths=1)
            if ic.min() < args.threshold < ic.max():
                ax.contour(ax_a, ax_b, ic, levels=[args.threshold], colors="r", linewidths=1.5)
            if m != "N_camera" and det.min() < 0 < det.max():
                ax.contour(ax_a, ax_b, det, levels=[0.0], colors="magenta", linewidths=2, linestyles="--")
            ax.set_xlabel(xl)
            ax.set_ylabel(yl)
            ax.set_title(m.replace("_", " "), fontsize=10)
        fig.suptitle(
            f"log10(1/cond); black = stroke boundary (faded = outside), red = 1/cond {args.threshold}, "
            "dashed magenta = singular surface det(D) = 0; "
            f"other coordinates at {np.round(base[:3], 3).tolist()} m, rpy 0", fontsize=10)
        save_figure_atomic(fig, f"{out}/{fname}")
        names.append(fname)
    return names
