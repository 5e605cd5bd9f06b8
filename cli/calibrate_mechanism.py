"""`legvision calibrate-mechanism`: the 2005 paper's leg-observation calibration, simulated (I4 or Hexaglide-like)."""
from __future__ import annotations

import sys

HELP = "calibrate a mechanism with linear actuators at the base from images of its legs (2005 paper, Table I)"
DEFAULT_LOCATIONS = {"i4": 1, "hexaglide": 2, "hexaglide-revolute": 1, "planar": 1, "delta": 1, "delta-universal": 1, "orthoglide": 1}
DESCRIPTION = (
    "Simulates the four-step calibration of Renaud et al. 2005 (Table I): the camera, at N unknown "
    "locations, sees only the legs; step 1 finds the joint centres and actuator axes in the camera "
    "frames (eq. 4-6), step 2 the base parameters (F1, eq. 8), step 3 the leg lengths (F2, eq. 14), "
    "step 4 the end-effector joint centres (F3, eq. 16). 'i4': truth = Table II identified values, "
    "model = Table II a-priori values, then the displacement evaluation of Section V-E. 'hexaglide': "
    "a six-leg Hexaglide-like mechanism, truth = design perturbed by a few mm, plus eq. (20) and (22). "
    "'planar': a four-leg planar mechanism (our own design) with revolute joints about the plane normal, calibrated in "
    "the planar frames of Section III-D (eq. 10 and 18); eq. (5) gives the normal at A_j (step 1) and at B_j (IV-D 2). "
    "'delta' (the Delta with linear actuators of Fig. 2) and 'orthoglide' (Orthoglide-like): three parallelogram legs, "
    "a translating platform, our own dimensions (docs/calibrate_mechanism.md). 'hexaglide-revolute': the Hexaglide-like "
    "mechanism with a revolute joint at A_1 (eq. 5) and one at B_4 (Section IV-D 2), axes identified end to end. "
    "'delta-universal': a 3-PUU Delta-like mechanism whose universal-joint axes turn the end-effector (Section IV-D 3). "
    "--record FILE.mcap|DIR also writes the simulated views as a recording; --input BAG|DIR calibrates a recorded "
    "one (per image: camera location, step, encoders, bar edge points; docs/recordings.md) from the mechanism's "
    "a-priori model."
)
DEFAULT_NOISE_DEG = 0.0007  # gives joint centres at about 1 mm (eq. 4 residuals), as in Section V-E


def add_arguments(p):
    p.add_argument("--mechanism", default="i4", metavar="NAME", help="i4 (Section V), hexaglide, hexaglide-revolute, planar, delta, delta-universal or orthoglide (default: i4)")
    p.add_argument("--noise-deg", type=float, default=None, metavar="X",
                   help=f"edge-noise amplitude in degrees, Section VI-A model of the 2006 paper (default {DEFAULT_NOISE_DEG}: joint centres at ~1 mm; 0 with --camera rendered, added on top otherwise)")
    p.add_argument("--camera-locations", type=int, default=None, metavar="N", help="number of camera locations N_C (default: 2 for hexaglide, else 1)")
    p.add_argument("--legs", default=None, metavar="PLAN",
                   help="all but i4: legs seen from each location, 1-based, locations separated by ';' (e.g. '1,2,3,4,5;2,3,4,5,6')")
    p.add_argument("--images-per-actuator", type=int, default=5, metavar="N_I", help="leg orientations per locked actuator in step 1 (default 5)")
    p.add_argument("--pose-set", type=int, default=20, metavar="K", help="poses of the set used by steps 2-4 (default 20)")
    p.add_argument("--seed", type=int, default=None, help="random seed (default: [noise] seed of the configuration)")
    # -- rendered images of the I4 (issue 15, x15) --
    p.add_argument("--camera", default="geometric", choices=("geometric", "rendered"),
                   help="i4: 'rendered' takes the bar lines from VTK images through a distorted lens, tracked with intrinsics "
                        "calibrated from rendered checkerboards (default geometric: exact lines plus --noise-deg)")
    p.add_argument("--distortion", default=None, metavar="K1,K2,P1,P2,K3",
                   help="--camera rendered: the lens's plumb-bob coefficients (default -0.12,0.03,0.0005,-0.0005,0; 0 for a pinhole)")
    p.add_argument("--checkerboard-views", type=int, default=12, metavar="N",
                   help="--camera rendered: checkerboard views rendered to calibrate the intrinsics (default 12)")
    # -- end rendered images --
    # -- designed step-1 poses (issue 15, x15) --
    p.add_argument("--design", default=None, metavar="CRITERION",
                   help="choose step 1's poses per locked actuator by the CRLB: a-optimal (trace), d-optimal (determinant), "
                        "or random among the same candidates (analysis/mechanism_design.py); needs --poses")
    p.add_argument("--poses", type=int, default=None, metavar="N", help="--design: poses per locked actuator (replaces --images-per-actuator)")
    p.add_argument("--candidates", type=int, default=40, metavar="M", help="--design: candidate locked poses per actuator position (default 40)")
    p.add_argument("--design-curve", default=None, metavar="COUNTS",
                   help="--design: run the experiment for each number of poses in COUNTS (e.g. 2,3,5,8) with the criterion and with "
                        "random choices, over --curve-seeds seeds, and print (with --out: write design_curve.json) the accuracy")
    p.add_argument("--curve-seeds", type=int, default=5, metavar="S", help="--design-curve: seeds seed..seed+S-1 (default 5)")
    # -- end designed poses --
    p.add_argument("--joint-centre-fit", choices=("eq4", "weighted"), default="eq4",
                   help="step 1's joint centres: eq4, the paper's least squares (default), or weighted, each axis line "
                        "weighted by how well its two edges place it sideways and in depth (leg_calibration.weighted_joint_centre)")
    p.add_argument("--design-locations", default=None, metavar="CRITERION",
                   help="choose the --camera-locations camera locations by the CRLB of step 1's joint centres: a-optimal, "
                        "d-optimal, or random among 45 candidates around the mechanism's own first location (which are "
                        "candidates too); spatial mechanisms whose locations all see every leg "
                        "(analysis/mechanism_location_design.py)")
    p.add_argument("--json", action="store_true", help="print the result JSON on stdout")
    p.add_argument("--out", metavar="DIR", help="write DIR/result.json and DIR/report.md")
    # --- recordings (docs/recordings.md)
    p.add_argument("--input", metavar="BAG|DIR", help="calibrate from a recorded mechanism calibration (an .mcap/.db3 bag "
                   "or a folder) instead of a simulation; --mechanism names its a-priori model")
    p.add_argument("--record", metavar="FILE.mcap|FILE.db3|DIR", help="also write the simulated views as a recording "
                   "(bar edge points through recording.distortion, encoders, labels), the truth beside it")
    p.add_argument("--quiet", action="store_true", help="with --input: no progress bar")


def parse_plan(text: str | None):
    """'1,2,3;2,3,4' -> ((0, 1, 2), (1, 2, 3)); raises CalibrationError on bad syntax."""
    from legvision.models.errors import CalibrationError

    if text is None:
        return None
    try:
        plan = tuple(tuple(int(v) - 1 for v in part.split(",") if v.strip()) for part in text.split(";"))
    except ValueError:
        raise CalibrationError(f"--legs '{text}' is not a list of leg numbers like '1,2,3,4,5;2,3,4,5,6'") from None
    if any(len(p) == 0 for p in plan):
        raise CalibrationError(f"--legs '{text}' has a camera location with no leg")
    return plan


def parse_distortion(text: str | None):
    """'k1,k2,p1,p2,k3' (or '0') -> 5 floats; None -> the default lens; raises CalibrationError on bad input."""
    from legvision.analysis.mechanism_images import DEFAULT_DISTORTION
    from legvision.models.errors import CalibrationError

    if text is None:
        return DEFAULT_DISTORTION
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise CalibrationError(f"--distortion '{text}' is not a list of numbers like -0.12,0.03,0.0005,-0.0005,0") from None
    if values == [0.0]:
        values = [0.0] * 5
    if len(values) != 5 or not all(abs(v) < 10 for v in values):
        raise CalibrationError(f"--distortion '{text}': give the five plumb-bob coefficients k1,k2,p1,p2,k3 (finite, |v| < 10) or 0")
    return tuple(values)


def parse_counts(text: str) -> list[int]:
    """'2,3,5' -> [2, 3, 5]; raises CalibrationError on bad syntax."""
    from legvision.models.errors import CalibrationError

    try:
        counts = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise CalibrationError(f"--design-curve '{text}' is not a list of pose counts like 2,3,5,8") from None
    if not counts:
        raise CalibrationError("--design-curve lists no pose count")
    return counts


def run(args) -> int:
    import numpy as np

    from legvision.analysis.mechanism_experiment import run as run_experiment
    from legvision.analysis.mechanism_report import report_markdown
    from legvision.cli.common import checked_seed, claim_output_folder
    from legvision.models.config import load_config
    from legvision.models.errors import CalibrationError
    from legvision.models.io import to_json_text, write_json_atomic, write_text_atomic

    cfg = load_config(args.config, args.set)
    # -- recordings (issue 18, x18): --input calibrates a recorded mechanism calibration --
    if args.input:
        return run_input(args, cfg)
    # -- end recordings --
    # -- rendered images of the I4 (issue 15, x15) --
    rendered = {}
    if args.camera == "rendered" or args.distortion is not None:
        if args.mechanism != "i4" or args.camera != "rendered":
            raise CalibrationError("--camera rendered and --distortion are for --mechanism i4 only (and --distortion needs --camera rendered)")
        if args.checkerboard_views < 3:
            raise CalibrationError(f"--checkerboard-views must be at least 3 (cv2.calibrateCamera), got {args.checkerboard_views}")
        rendered = {"camera": "rendered", "distortion": parse_distortion(args.distortion), "checkerboard_views": args.checkerboard_views}
    # -- end rendered images --
    # -- designed step-1 poses (issue 15, x15) --
    pose_design = None
    if args.design is not None or args.poses is not None or args.design_curve is not None:
        from legvision.analysis.mechanism_design import check_pose_design

        if args.design is None or args.poses is None and args.design_curve is None:
            raise CalibrationError("--design and --poses go together (e.g. --design a-optimal --poses 3); --design-curve needs --design")
        counts = parse_counts(args.design_curve) if args.design_curve is not None else [args.poses]
        for n in counts:
            pose_design = check_pose_design(args.design, n, args.candidates)
        if args.design_curve is not None and rendered:
            raise CalibrationError("--design-curve runs the geometric camera only (a rendered run takes about a minute)")
        if args.curve_seeds < 1:
            raise CalibrationError(f"--curve-seeds must be at least 1, got {args.curve_seeds}")
        if args.poses is not None:
            args.images_per_actuator = args.poses
    # -- end designed poses --
    location_design = None
    if args.design_locations is not None:
        from legvision.analysis.mechanism_location_design import check_location_design

        if args.design_curve is not None:
            raise CalibrationError("--design-locations runs one calibration: not with --design-curve")
        location_design = check_location_design(args.design_locations, args.camera_locations or DEFAULT_LOCATIONS.get(args.mechanism, 1))
    default_noise = 0.0 if rendered else DEFAULT_NOISE_DEG
    noise_deg = default_noise if args.noise_deg is None else args.noise_deg
    if not np.isfinite(noise_deg) or noise_deg < 0:
        raise CalibrationError(f"--noise-deg must be a non-negative number, got {noise_deg}")
    seed = checked_seed(cfg, args.seed)
    if args.out:
        claim_output_folder(args.out, args)
    record = None  # -- recordings (issue 18, x18): --record writes the simulated views --
    if args.record:
        from legvision.analysis.mechanism_recording import MechanismRecorder
        from legvision.cli.recorded import check_record_path

        if args.design_curve is not None:
            raise CalibrationError("--record writes one simulated calibration: not with --design-curve")
        check_record_path(args.record)
        record = MechanismRecorder(cfg, args.record, args.mechanism)
    observed = parse_plan(args.legs)
    if args.camera_locations is not None:
        locations = args.camera_locations
    else:
        locations = len(observed) if observed else DEFAULT_LOCATIONS.get(args.mechanism, 1)
    if observed is not None and args.camera_locations is not None and args.camera_locations != len(observed):
        raise CalibrationError(f"--legs lists {len(observed)} camera locations but --camera-locations is {args.camera_locations}")

    def progress(msg):
        print(f"calibrate-mechanism: {msg}", file=sys.stderr)

    if args.design_curve is not None:  # -- designed step-1 poses (issue 15, x15) --
        from legvision.analysis.mechanism_design_curve import design_curve, design_curve_table

        curve = design_curve(args.mechanism, counts, args.design, np.deg2rad(noise_deg), seed, args.curve_seeds, locations, args.pose_set,
                             args.candidates, observed, progress,
                             weighted_centres=args.joint_centre_fit == "weighted")
        if args.out:
            from pathlib import Path

            write_json_atomic(Path(args.out) / "design_curve.json", curve)
        print(to_json_text(curve) if args.json else design_curve_table(curve))
        return 0

    result = run_experiment(args.mechanism, np.deg2rad(noise_deg), seed, locations, args.images_per_actuator, args.pose_set, observed, progress,
                            pose_design=pose_design, record=record, location_design=location_design,
                            weighted_centres=args.joint_centre_fit == "weighted", **rendered)
    result = {"noise_deg": noise_deg, "seed": seed, "camera_locations": locations, "joint_centre_fit": args.joint_centre_fit,
              "images_per_locked_actuator": args.images_per_actuator,
              "pose_set_size": args.pose_set, **({"design": args.design, "candidates": args.candidates} if pose_design else {}), **result}
    if args.out:
        from pathlib import Path

        out = Path(args.out)
        write_json_atomic(out / "result.json", result)
        write_text_atomic(out / "report.md", report_markdown(result))
        progress(f"wrote {out / 'result.json'} and {out / 'report.md'}")
    if record is not None:
        progress(f"recorded {record.count} views in {args.record}, the truth in {record.finish(result)}")
    if args.json:
        print(to_json_text(result))
    else:
        keys = [k for k in result if k.endswith(("_mm", "_um_before", "_um_after", "_mm_before", "_mm_after", "_mrad")) and result[k] is not None]
        print("\n".join(f"{k}: {result[k]:.6g}" for k in keys))
    return 0


def run_input(args, cfg) -> int:
    """--input: steps 1-4 of Table I on a recorded mechanism calibration (analysis.mechanism_recording); writes
    DIR/result.json with --out. A defective recording: one line naming it, exit 2."""
    from legvision.analysis.mechanism_experiment import MECHANISMS
    from legvision.analysis.mechanism_recording import calibrate_mechanism_recording
    from legvision.cli.common import claim_output_folder
    from legvision.models.errors import ConfigError
    from legvision.models.io import to_json_text, write_json_atomic
    from legvision.models.progress import progress_callback

    if args.record or args.legs or args.camera_locations is not None or args.design_locations is not None:
        raise ConfigError("--input reads the plan from the recording: not with --record, --legs, --camera-locations or "
                          "--design-locations")
    if args.mechanism not in MECHANISMS:
        raise ConfigError(f"unknown mechanism '{args.mechanism}' (choose from {', '.join(MECHANISMS)})")
    if args.out:
        claim_output_folder(args.out, args)
    result = calibrate_mechanism_recording(cfg, args.mechanism, args.input, progress_callback("calibrate-mechanism --input", not args.quiet, unit="view"),
                                           weighted_centres=args.joint_centre_fit == "weighted")
    result = {"joint_centre_fit": args.joint_centre_fit, **result}
    if args.out:
        write_json_atomic(f"{args.out}/result.json", result)
    if args.json:
        print(to_json_text(result), end="")
        return 0
    print(f"{args.mechanism} calibrated from {args.input}: {result['views']} views, {result['camera_locations']} camera location(s) "
          f"seeing legs {result['observed_legs']}; joint centres RMS {result['joint_centre_rms_mm']:.3f} mm (eq. 4 residuals)")
    for name, p in result["parameters"].items():
        print(f"  {name}: {p['identified']:.6f} (a priori {p['a_priori']:.6f}" + (f", truth {p['truth']:.6f})" if "truth" in p else ")"))
    if "max_parameter_error_mm" in result:
        print(f"  against the recording's truth: largest parameter error {result['max_parameter_error_mm']:.4f} mm"
              + (f", axes {result['max_axis_error_mrad']:.4f} mrad" if "max_axis_error_mrad" in result else ""))
    if args.out:
        print(f"  results in {args.out}/result.json")
    return 0
