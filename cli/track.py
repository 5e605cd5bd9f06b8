"""`legvision track`: the leg-edge tracker over a recorded run (a ROS 2 bag or a recording folder)."""
from __future__ import annotations

HELP = "track the leg edges through a recording (ROS 2 bag or folder): per-frame edges, directions, validity"
DESCRIPTION = (
    "Run the leg-edge tracker (2006 paper, Sections III-B and VI-A) over every image of --input, paired with the "
    "encoder reading nearest in time (recording.match_tolerance_s). The tracker starts from the forward kinematics "
    "of the first frame's encoder lengths; edge points are undistorted with the recorded intrinsics (never whole "
    "images). Writes --out/tracks.csv (one row per frame and leg: valid, the direction u of eq. 17 in the camera "
    "frame, the edges h^e of eq. 15-16, their 1-sigma uncertainty in rad and support) as it goes, and "
    "--out/track_summary.json (frames, frames per second and, for a simulated recording with its ground truth, the "
    "direction errors: mean and 95th percentile). A defect of the recording stops with one line naming it, exit 2; "
    "the frames before it are kept."
)


def add_arguments(p):
    p.add_argument("--input", required=True, metavar="BAG|DIR", help="recording: an .mcap/.db3 bag, a rosbag2 folder or a recording folder")
    p.add_argument("--out", default="results/track", metavar="DIR", help="result folder (default: %(default)s)")
    p.add_argument("--json", action="store_true", help="print track_summary.json on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def run(args) -> int:
    from legvision.analysis.recordings import track_recording
    from legvision.cli.recorded import print_summary, start_recorded_input
    from legvision.models.config import load_config

    cfg = load_config(args.config, args.set)
    progress = start_recorded_input(args, "track", "frame")
    s = track_recording(cfg, args.input, args.out, progress=progress)
    lines = [f"{s['frames']} frames tracked, legs valid in {s['valid_frames_per_leg']} of them; "
             f"{s['frames_per_second']:.1f} frames/s overall ({s['tracker_frames_per_second']:.1f} in the tracker)"]
    if "direction_error_deg_mean" in s:
        lines.append(f"  direction error against the ground truth: mean {s['direction_error_deg_mean']:.4f} deg, "
                     f"p95 {s['direction_error_deg_p95']:.4f} deg, max {s['direction_error_deg_max']:.4f} deg")
    print_summary(args, s, lines, "tracks.csv, track_summary.json")
    return 0
