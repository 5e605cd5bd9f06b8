"""`legvision intrinsics`: the camera's own calibration (K, plumb-bob distortion) from checkerboard photographs."""
from __future__ import annotations

HELP = "calibrate the camera's intrinsics and lens distortion from checkerboard images (OpenCV)"
DESCRIPTION = (
    "Detect the COLSxROWS inner corners of a checkerboard of SQUARE-metre squares in every image of --images "
    "(cv2.findChessboardCorners + cornerSubPix) and solve cv2.calibrateCamera for the camera matrix and the "
    "plumb-bob distortion (k1, k2, p1, p2; k3 with --k3). Writes --out (default DIR/intrinsics.json): the "
    "intrinsics file of a recording folder (docs/recordings.md), with the RMS reprojection error and the views "
    "used and rejected. --render N first writes N rendered views of a board seen through the configured camera "
    "and recording.distortion into --images (to try the command, and for its tests)."
)


def add_arguments(p):
    p.add_argument("--images", required=True, metavar="DIR", help="folder of checkerboard images (PNG, JPEG, BMP, TIFF)")
    p.add_argument("--checkerboard", required=True, metavar="COLSxROWS", help="inner corners, e.g. 9x6")
    p.add_argument("--square", required=True, type=float, metavar="M", help="side of one square, m")
    p.add_argument("--k3", action="store_true", help="also estimate k3 (default: k3 = 0; a narrow lens rarely needs it)")
    p.add_argument("--out", metavar="FILE", help="intrinsics file to write (default: DIR/intrinsics.json)")
    p.add_argument("--render", type=int, metavar="N", help="first render N views of the board into --images (a new folder)")
    p.add_argument("--seed", type=int, default=0, help="with --render: seed of the board poses (default: 0)")
    p.add_argument("--json", action="store_true", help="print the written file on stdout")


def run(args) -> int:
    import sys
    from pathlib import Path

    import cv2
    import numpy as np

    from legvision.analysis.intrinsics import (
        calibrate_intrinsics,
        image_files,
        parse_checkerboard,
        render_checkerboard_views,
    )
    from legvision.cli.common import check_output_file
    from legvision.models.config import load_config
    from legvision.models.errors import ConfigError
    from legvision.models.io import to_json_text, write_json_atomic

    cols, rows = parse_checkerboard(args.checkerboard)
    if not (args.square > 0 and np.isfinite(args.square)):
        raise ConfigError(f"--square must be a positive length in metres, got {args.square}")
    out = Path(args.out) if args.out else Path(args.images) / "intrinsics.json"
    check_output_file(out)
    if args.render is not None:
        if args.render < 3:
            raise ConfigError(f"--render needs at least 3 views, got {args.render}")
        folder = Path(args.images)
        if folder.exists() and any(folder.iterdir()):
            raise ConfigError(f"--render writes into a new folder; {folder} is not empty")
        cfg = load_config(args.config, args.set)
        cam = cfg.camera
        views = render_checkerboard_views(cam.K, cfg.recording.distortion, (cam.width, cam.height), cols, rows,
                                          args.square, args.render, seed=args.seed)
        folder.mkdir(parents=True, exist_ok=True)
        for k, view in enumerate(views):
            cv2.imwrite(str(folder / f"view_{k:03d}.png"), view)
    result = calibrate_intrinsics(image_files(args.images), cols, rows, args.square, fix_k3=not args.k3)
    data = result.as_dict()
    write_json_atomic(out, data)
    for line in result.rejected:
        sys.stderr.write(f"intrinsics: skipped {line}\n")
    if args.json:
        print(to_json_text(data), end="")
    else:
        K, D = result.intrinsics.K, result.intrinsics.D
        print(f"{len(result.used)} views ({len(result.rejected)} rejected), RMS reprojection {result.rms_reprojection_px:.3f} px")
        print(f"  fx {K[0, 0]:.3f} fy {K[1, 1]:.3f} cx {K[0, 2]:.3f} cy {K[1, 2]:.3f} px; k1 {D[0]:.5f} k2 {D[1]:.5f} "
              f"p1 {D[2]:.6f} p2 {D[3]:.6f} k3 {D[4]:.5f}")
        print(f"  written to {out}")
    return 0
