"""report.md of `legvision calibrate-mechanism`: Table II of the 2005 paper side by side with ours."""
from __future__ import annotations

from legvision.models.mechanism_i4 import PARAMETER_NAMES, TABLE_II_A_PRIORI, TABLE_II_IDENTIFIED

# Section V-E of the 2005 paper: displacement gaps over its 20-pose set.
PAPER_GAPS = {"mean_um_before": -63.0, "mean_um_after": -3.4, "std_mm_before": 0.53, "std_mm_after": 0.33}


def _images(result: dict) -> list[str]:
    """The rendered-camera lines of the header (empty for the geometric camera)."""
    if result.get("camera") != "rendered":
        return []
    intr, err = result["intrinsics"], result["intrinsics_error_px"]
    rms = result.get("intrinsics_rms_reprojection_px")
    return [
        f"- lines from rendered images (VTK, bars tracked by the leg-edge tracker's fit), lens plumb-bob {result['distortion']}",
        f"- intrinsics used by the tracker: fx {intr['fx']:.2f}, fy {intr['fy']:.2f}, cx {intr['cx']:.2f}, cy {intr['cy']:.2f} px "
        f"(errors {err['fx']:+.2f}, {err['fy']:+.2f}, {err['cx']:+.2f}, {err['cy']:+.2f} px), distortion {[round(d, 6) for d in intr['distortion']]}"
        + ("" if rms is None else f", from rendered checkerboards (RMS reprojection {rms:.3f} px)"),
        f"- tracked bar edges against the exact ones: mean {result['bar_edge_error_deg_mean']:.4f} deg, 95th percentile "
        f"{result['bar_edge_error_deg_p95']:.4f} deg, largest {result['bar_edge_error_deg_max']:.4f} deg",
        f"- bar axes from the tracked lines (eq. 2-3), distance from the camera against the true one: "
        f"{result['bar_axis_distance_error_percent_mean']:+.2f} % mean, {result['bar_axis_distance_error_percent_std']:.2f} % standard deviation",
    ]


def _locations(result: dict) -> list[str]:
    """The designed-locations line of the header (empty for the mechanism's own locations)."""
    d = result.get("location_design")
    if d is None:
        return []
    pred = d["predicted_joint_centre_rms_mm"]
    pred_default = d["predicted_joint_centre_rms_mm_default_locations"]
    bound = "" if pred is None else (f"; the CRLB's joint-centre RMS {pred:.3f} mm against {pred_default:.3f} mm at the "
                                     "mechanism's own locations")
    return [f"- camera locations chosen {d['criterion']} among {d['usable_candidates']} usable of {d['candidates']} candidates "
            f"(candidates {d['chosen_candidates']}, at {[[round(x, 3) for x in p] for p in d['positions_m']]} m){bound}"]


def _header(result: dict) -> list[str]:
    return [
        f"# Leg-observation calibration of the {result['mechanism']} (Renaud et al. 2005, Table I)",
        "",
        f"Simulation: edge noise {result['noise_deg']} deg (Section VI-A model of the 2006 paper), seed {result['seed']}, "
        f"{result['camera_locations']} camera location(s) with poses unknown to the method, "
        f"{result['images_per_locked_actuator']} orientations per locked actuator (step 1), a {result['pose_set_size']}-pose set (steps 2-4).",
        "",
        f"- joint centres, RMS of the eq. (4) residuals: {result['joint_centre_rms_mm']:.3f} mm (paper: about 1 mm)",
        f"- largest parameter error: {result['max_parameter_error_mm']:.4f} mm",
        f"- step 1's joint centres against the truth: {result['joint_centre_error_rms_mm']:.3f} mm RMS",
        *_locations(result),
        *_images(result),
    ]


def report_markdown(result: dict) -> str:
    """The Markdown report for an I4 or Hexaglide result dict (analysis.mechanism_experiment)."""
    lines = _header(result)
    params = result["parameters"]
    if result["mechanism"] == "i4":
        lines += [
            "",
            "## Table II (2005 paper) and this run",
            "",
            "The simulated truth is the paper's identified column; the calibration starts from its a-priori column.",
            "",
            "| parameter | paper a priori (m) | paper identified (m) | ours: truth (m) | ours: identified (m) | ours: error (mm) |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        for name in PARAMETER_NAMES:
            p = params[name]
            lines.append(
                f"| {name} | {getattr(TABLE_II_A_PRIORI, name):.4f} | {getattr(TABLE_II_IDENTIFIED, name):.4f} | "
                f"{p['truth']:.4f} | {p['identified']:.4f} | {1e3 * (p['identified'] - p['truth']):+.3f} |"
            )
        lines += [
            "",
            "## End-effector displacements: board measurement minus direct kinematic model (Section V-E)",
            "",
            f"Over the {result['displacement_pairs']} pairs of the pose set; board noise 0.2 mm standard deviation.",
            "",
            "| | paper a priori | paper identified | ours a priori | ours identified |",
            "| --- | --- | --- | --- | --- |",
            f"| mean gap (um) | {PAPER_GAPS['mean_um_before']} | {PAPER_GAPS['mean_um_after']} | "
            f"{result['displacement_gap_mean_um_before']:.1f} | {result['displacement_gap_mean_um_after']:.1f} |",
            f"| std of the gaps (mm) | {PAPER_GAPS['std_mm_before']} | {PAPER_GAPS['std_mm_after']} | "
            f"{result['displacement_gap_std_mm_before']:.3f} | {result['displacement_gap_std_mm_after']:.3f} |",
        ]
    elif result["mechanism"] == "planar":
        B_axis = result["max_B_axis_error_mrad"]
        lines += [
            f"- largest actuator-axis angle error (in the plane): {result['max_axis_angle_error_mrad']:.4f} mrad",
            f"- plane normal from eq. (5): at A_j (step 1) largest error {result['max_normal_error_mrad']:.4f} mrad, "
            f"at B_j (Section IV-D 2, through eq. 20) {'not computed (no location sees three legs)' if B_axis is None else f'{B_axis:.4f} mrad'}",
            f"- end-effector poses from eq. (20) and (22): largest error {result['pose_error_max_mm']:.4f} mm, {result['pose_error_max_mrad']:.4f} mrad",
            f"- legs seen from each location: {result['observed_legs']}",
            "",
            "## Parameters in the planar frames {B} (z_B the normal, from A_1^0, A_2^0) and {E} (from B_1, B_2), Section III-D",
            "",
            "| parameter | a priori | truth | identified | error (mm or mrad) |",
            "| --- | --- | --- | --- | --- |",
        ]
        for name, p in params.items():
            lines.append(f"| {name} | {p['a_priori']:.5f} | {p['truth']:.5f} | {p['identified']:.5f} | {1e3 * (p['identified'] - p['truth']):+.4f} |")
    else:
        lines += [
            f"- largest actuator-axis component error: {result['max_axis_component_error_mrad']:.4f} mrad",
            f"- end-effector poses from eq. (20) and (22): largest error {result['pose_error_max_mm']:.4f} mm, {result['pose_error_max_mrad']:.4f} mrad",
            f"- legs seen from each location: {result['observed_legs']}",
            *([f"- revolute joints at A_j (legs {result['revolute_legs_A']}, eq. 5 then F1): largest axis error {result['max_A_axis_error_mrad']:.4g} mrad; "
               f"at B_j (legs {result['revolute_legs_B']}, Section IV-D 2): {result['max_B_axis_error_mrad']:.4g} mrad"]
              if result.get("revolute_legs_A") is not None and result.get("max_B_axis_error_mrad") is not None else []),
            *([f"- universal joints at A_j and B_j (legs {result['universal_legs']}, Section IV-D 3): largest axis error "
               f"{result['max_universal_A_axis_error_mrad']:.4g} mrad at A_j, {result['max_universal_B_axis_error_mrad']:.4g} mrad at B_j"]
              if "universal_legs" in result else []),
            "",
            "## Parameters in the intrinsic frames {B} (from A_1^0, A_2^0, A_3^0) and {E} (from B_1, B_2, B_3)",
            "",
            "| parameter | a priori | truth | identified | error (mm or 1e-3) |",
            "| --- | --- | --- | --- | --- |",
        ]
        for name, p in params.items():
            lines.append(f"| {name} | {p['a_priori']:.5f} | {p['truth']:.5f} | {p['identified']:.5f} | {1e3 * (p['identified'] - p['truth']):+.4f} |")
    return "\n".join(lines) + "\n"
