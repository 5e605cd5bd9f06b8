"""The recording parts of the commands (docs/recordings.md): `--record` checks and `calibrate --input`."""
from __future__ import annotations

import sys
from pathlib import Path


def check_record_path(path: str) -> None:
    """ConfigError unless a new recording can be written at `path` (FILE.mcap, FILE.db3 or a new folder)."""
    from legvision.cli.common import check_output_folder
    from legvision.models.errors import ConfigError

    p = Path(path)
    if p.exists() and (p.is_file() or any(p.iterdir())):
        raise ConfigError(f"--record {p} exists; a recording is written to a new file or an empty folder")
    check_output_folder(p.parent, "--record")


def progress_line(label: str, every: int = 25):
    """progress(k): 'label k' on stderr every `every` frames (the length of a stream is not known ahead)."""
    def report(k):
        if k % every == 0:
            sys.stderr.write(f"{label} {k}\n")
            sys.stderr.flush()
    return report


def calibrate_input(args, cfg) -> int:
    """`legvision calibrate --input BAG|DIR`: ^cA_i from a recorded set of configurations, the same calibration.json
    as the simulated path; a defective recording: results from the frames before the defect, then exit 2."""
    from legvision.analysis.recordings import calibrate_recording
    from legvision.analysis.rendered_calibration import RENDERED_MATCHED_NOISE_DEG
    from legvision.cli.common import check_output_folder
    from legvision.models.calibration_file import save_calibration
    from legvision.models.io import to_json_text, write_json_atomic

    check_output_folder(args.out)
    noise_deg = RENDERED_MATCHED_NOISE_DEG if args.noise_deg is None else args.noise_deg
    progress = None if args.quiet else progress_line("calibrate --input: configuration", 8)
    summary, est, error = calibrate_recording(cfg, args.input, args.method, noise_deg, progress=progress)
    out = Path(args.out)
    write_json_atomic(out / "summary.json", summary)
    save_calibration(out / "calibration.json", est.p_CA, args.method, noise_deg, 0, summary["configurations_used"],
                     p_CA_std=est.p_CA_std, extra={"input": str(args.input), "camera": "recording",
                                                   "configurations_tracked_per_leg": summary["configurations_tracked_per_leg"]})
    if args.json:
        print(to_json_text(summary), end="")
    else:
        print(f"{args.method} calibration from {args.input}: {summary['configurations_used']} configurations, legs tracked in "
              f"{summary['configurations_tracked_per_leg']}")
        if "rms_point_error_mm" in summary:
            print(f"  against the recording's ground truth: RMS point error {summary['rms_point_error_mm']:.3f} mm, "
                  f"max {summary['max_point_error_mm']:.3f} mm")
        print(f"  wall time {summary['wall_time_s']:.2f} s; results in {out}/ (summary.json, calibration.json)")
    if error is not None:
        raise error
    return 0
