"""The recording parts of the commands (docs/recordings.md): `--record` checks and `calibrate --input`."""
from __future__ import annotations

from pathlib import Path


def check_record_path(path: str) -> None:
    """ConfigError unless a new recording can be written at `path` (FILE.mcap, FILE.db3 or a new folder)."""
    from legvision.cli.common import check_output_folder
    from legvision.models.errors import ConfigError

    p = Path(path)
    if p.exists() and (p.is_file() or any(p.iterdir())):
        raise ConfigError(f"--record {p} exists; a recording is written to a new file or an empty folder")
    check_output_folder(p.parent, "--record")


def start_recorded_input(args, desc: str, unit: str):
    """The common start of the commands reading --input: --out claimed (checked, locked, this run's), and the
    progress callback over the recording's frames (a stream: its length is not known ahead)."""
    from legvision.cli.common import claim_output_folder
    from legvision.models.progress import progress_callback

    claim_output_folder(args.out, args)
    return progress_callback(desc, not args.quiet, unit=unit)


def print_summary(args, summary: dict, lines: list[str], files: str) -> None:
    """The summary as JSON on stdout (--json), or the text lines and where the `files` were written."""
    from legvision.models.io import to_json_text

    print(to_json_text(summary), end="") if args.json else print("\n".join([*lines, f"  results in {args.out}/ ({files})"]))


def calibrate_input(args, cfg) -> int:
    """`legvision calibrate --input BAG|DIR`: ^cA_i from a recorded set of configurations, the same calibration.json
    as the simulated path; a defective recording: results from the frames before the defect, then exit 2."""
    from legvision.analysis.recordings import calibrate_recording
    from legvision.analysis.rendered_calibration import RENDERED_MATCHED_NOISE_DEG
    from legvision.models.calibration_file import save_calibration
    from legvision.models.io import write_json_atomic

    progress = start_recorded_input(args, "calibrate --input", "configuration")
    noise_deg = RENDERED_MATCHED_NOISE_DEG if args.noise_deg is None else args.noise_deg
    summary, est, error = calibrate_recording(cfg, args.input, args.method, noise_deg, progress=progress)
    out = Path(args.out)
    write_json_atomic(out / "summary.json", summary)
    save_calibration(out / "calibration.json", est.p_CA, args.method, noise_deg, 0, summary["configurations_used"],
                     p_CA_std=est.p_CA_std, extra={"input": str(args.input), "camera": "recording",
                                                   "configurations_tracked_per_leg": summary["configurations_tracked_per_leg"]})
    lines = [f"{args.method} calibration from {args.input}: {summary['configurations_used']} configurations, legs tracked in "
             f"{summary['configurations_tracked_per_leg']}"]
    if "rms_point_error_mm" in summary:
        lines.append(f"  against the recording's ground truth: RMS point error {summary['rms_point_error_mm']:.3f} mm, "
                     f"max {summary['max_point_error_mm']:.3f} mm")
    lines.append(f"  wall time {summary['wall_time_s']:.2f} s")
    print_summary(args, summary, lines, "summary.json, calibration.json")
    if error is not None:
        raise error
    return 0
