"""`legvision stability`: the sufficient conditions (eq. 34-36), robustness radius and loop eigenvalues."""
from __future__ import annotations

import sys

import numpy as np

HELP = "stability conditions of the servo (eq. 34-36) over the workspace, robustness radius, linearized loop"
DESCRIPTION = (
    "For poses sampled in the reachable workspace, compute the matrices of eq. (34), (35), (36) with the true "
    "robot and the controller's estimate (^cA_i moved by --calib-error-mm in random directions, or read from "
    "--calibration FILE; leg directions measured with --noise-deg) and their positivity margins (smallest "
    "eigenvalue of the symmetric part). Find the robustness radius: the largest calibration error for which "
    "(35) and (36) hold at every sampled pose for every random direction set. Linearize the kinematic closed "
    "loop at the goal (continuous time, and sampled at the camera rate) and the Drake closed loop (finite differences "
    "of its sampled map after the fast actuator modes died out) and report their eigenvalues in 1/s. "
    "Writes stability.json and PNG figures into --out."
)


def add_arguments(p):
    from legvision.cli.common import add_box_arguments

    p.add_argument("--calib-error-mm", type=float, default=None, help="norm of the error on each ^cA_i, mm (default 5; not with --calibration)")
    p.add_argument("--calibration", metavar="FILE", help="use the ^cA_i of this calibration file as the estimate instead")
    p.add_argument("--noise-deg", type=float, help="image-noise amplitude, deg (default: noise.amplitude_deg of the configuration)")
    p.add_argument("--samples", type=int, default=300, help="workspace poses sampled (default 300)")
    p.add_argument("--directions", type=int, default=16, help="random perturbation direction sets for the robustness radius (default 16)")
    p.add_argument("--desired", choices=("goal", "local"), default="goal",
                   help="desired leg directions in N^T: the configured goal's (default) or each pose's own (at convergence)")
    p.add_argument("--drake", action="store_true",
                   help="evaluate the trajectory margins on the Drake closed loop (simulate_closed_loop) instead of the kinematic loop")
    p.add_argument("--no-drake-linearization", action="store_true",
                   help="skip the finite-difference linearization of the Drake closed loop at the goal (~1 s)")
    p.add_argument("--drake-rate-curve", action="store_true",
                   help="also linearize the Drake loop at each calibration error of the robustness grid, direction set 0 (~10 s)")
    p.add_argument("--drake-settle-periods", type=int, default=None, metavar="M",
                   help="camera periods left for the fast actuator modes to die out before the measured window (default 2)")
    p.add_argument("--drake-window-periods", type=int, default=None, metavar="K",
                   help="camera periods of the measured window; rates = ln(eig(Phi^K))/(K T) (default 5)")
    add_box_arguments(p)
    p.add_argument("--seed", type=int, help="random seed (default: noise.seed of the configuration)")
    p.add_argument("--json", action="store_true", help="print the JSON summary on stdout")
    p.add_argument("--out", default="results/stability", help="output folder (default results/stability)")


def _check(args):
    from legvision.models.errors import ConfigError

    if args.calib_error_mm is not None and args.calibration:
        raise ConfigError("give either --calib-error-mm or --calibration, not both")
    if args.calib_error_mm is None:
        args.calib_error_mm = 5.0
    if not (np.isfinite(args.calib_error_mm) and args.calib_error_mm >= 0):
        raise ConfigError(f"--calib-error-mm must be a non-negative number, got {args.calib_error_mm}")
    if args.noise_deg is not None and not (np.isfinite(args.noise_deg) and args.noise_deg >= 0):
        raise ConfigError(f"--noise-deg must be a non-negative number, got {args.noise_deg}")
    if args.samples < 1 or args.directions < 1:
        raise ConfigError(f"--samples and --directions must be at least 1, got {args.samples} and {args.directions}")
    for name in ("drake_settle_periods", "drake_window_periods"):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise ConfigError(f"--{name.replace('_', '-')} must be at least 1, got {value}")


# Peak memory per workspace sample (the draws, the legs seen by the camera, the margins), with a margin.
STABILITY_SAMPLE_BYTES = 4096


def run(args) -> int:
    from legvision.analysis import linearization as lin
    from legvision.analysis import stability as st
    from legvision.cli.common import emit, setup
    from legvision.models.calibration_file import load_calibration
    from legvision.models.limits import check_fits
    from legvision.models.progress import progress_callback

    cfg, box, seed = setup(args, _check)
    check_fits(args.samples * STABILITY_SAMPLE_BYTES, f"{args.samples} workspace samples", "--samples")
    g, cam = cfg.geometry, cfg.camera
    noise_deg = cfg.noise_deg if args.noise_deg is None else args.noise_deg
    ctrl = cfg.controller
    legs, gain = list(ctrl.legs), float(ctrl.gain)
    rng = np.random.default_rng(seed)
    goal = cfg.goal_pose()
    p_CA = cam.X_CW.apply(g.p_WA)
    directions = st.perturbation_directions(rng, args.directions)
    if args.calibration:
        p_CA_hat = load_calibration(args.calibration, cfg)["p_CA"]
        estimate = f"calibration file {args.calibration}"
    else:
        p_CA_hat = p_CA + 1e-3 * args.calib_error_mm * directions[0]
        estimate = f"true ^cA_i moved by {args.calib_error_mm} mm in random directions (set 0)"
    error_mm = 1e3 * np.linalg.norm(p_CA_hat - p_CA, axis=1)

    R, p = st.sample_reachable_poses(g, box, args.samples, rng)
    sys.stderr.write(f"stability: {args.samples} reachable poses sampled, measuring legs (noise {noise_deg} deg) ...\n")
    true = st.legs_in_camera(g, cam, R, p)
    u_hat, visible = st.measured_directions(g, cam, R, p, np.deg2rad(noise_deg), rng)
    q_hat = st.controller_leg_lengths(true, g, ctrl.use_joint_sensors)
    goal_true = st.legs_in_camera(g, cam, goal.R[None], goal.p[None])
    if args.desired == "goal":
        u_d = np.broadcast_to(goal_true.u_C, true.u_C.shape)
    else:
        u_d = true.u_C
    margins = st.condition_margins(true, u_hat, np.broadcast_to(p_CA_hat, true.p_CA.shape), q_hat, u_d, legs, visible)
    seen = np.isfinite(margins["35"])
    stable = seen & (margins["35"] > 0) & (margins["36"] > 0)

    sys.stderr.write(f"stability: robustness radius over {args.directions} direction sets (bisection) ...\n")
    radius, radii, curve = st.robustness_radius(true, u_hat, q_hat, u_d, directions, legs, visible=visible)
    radius_34, _, curve_34 = st.robustness_radius(true, u_hat, q_hat, u_d, directions, legs, conditions=("34",),
                                                  visible=visible)

    sys.stderr.write("stability: linearizing the loop at the goal ...\n")
    period = 1.0 / float(cfg.camera_settings.rate_hz)
    kw = dict(gain=gain, legs=tuple(legs), use_joint_sensors=bool(ctrl.use_joint_sensors))
    perfect = lin.ServoLoop(g, cam, goal, **kw)
    estimated = lin.ServoLoop(g, cam, goal, p_CA_hat=p_CA_hat, **kw)
    ev_perfect = lin.continuous_eigenvalues(perfect)
    ev_est = lin.continuous_eigenvalues(estimated)
    _, rates_perfect = lin.sampled_eigenvalues(perfect, period)
    _, rates_est = lin.sampled_eigenvalues(estimated, period)
    q_hat_goal = st.controller_leg_lengths(goal_true, g, ctrl.use_joint_sensors)
    goal_margins = st.condition_margins(goal_true, goal_true.u_C, p_CA_hat[None], q_hat_goal, goal_true.u_C, legs)
    slowest = lin.slowest_rate_curve(g, cam, goal, p_CA, directions, radii, **kw)
    drake = None
    if not args.no_drake_linearization:
        settle = args.drake_settle_periods or lin.DRAKE_SETTLE_PERIODS
        window = args.drake_window_periods or lin.DRAKE_WINDOW_PERIODS
        sys.stderr.write(f"stability: linearizing the Drake closed loop at the goal ({settle} + {window} periods, 12 runs each) ...\n")
        loop = lin.drake_linearization_loop(cfg)  # one diagram for every linearization below
        drake = lin.drake_linearization_report(cfg, p_CA_hat, {"perfect": rates_perfect, "estimate": rates_est},
                                               float(goal_margins["34"][0]), settle, window, loop)
        if args.drake_rate_curve:
            progress = progress_callback("stability: Drake rate curve", unit="run")
            rate_curve = lin.drake_rate_curve(cfg, directions[0], radii, settle, window, loop, progress)
            drake["linearized_drake"]["rate_vs_calib_error"] = dict(rate_curve, direction_set=0)

    duration = float(cfg.scenario.duration)
    drake_summary = None
    if args.drake:
        from legvision.diagrams.closed_loop import simulate_closed_loop

        sys.stderr.write("stability: Drake closed loop from home to the goal ...\n")
        sim = simulate_closed_loop(cfg.with_overrides([("noise", "amplitude_deg", noise_deg), ("noise", "seed", seed)]),
                                   p_CA_estimate=p_CA_hat)
        trajectory, drake_summary = sim.platform_poses, sim.summary
    else:
        sys.stderr.write("stability: kinematic loop from home to the goal ...\n")
        trajectory = lin.simulate(estimated, g.home_pose(), period, duration)
    Rt = np.stack([X.R for X in trajectory])
    pt = np.stack([X.p for X in trajectory])
    tt = st.legs_in_camera(g, cam, Rt, pt)
    ut, seen_t = st.measured_directions(g, cam, Rt, pt, np.deg2rad(noise_deg), rng)
    qt_hat = st.controller_leg_lengths(tt, g, ctrl.use_joint_sensors)
    ud_t = np.broadcast_to(goal_true.u_C, tt.u_C.shape)
    traj_margins = st.condition_margins(tt, ut, np.broadcast_to(p_CA_hat, tt.p_CA.shape), qt_hat, ud_t, legs, seen_t)
    final_error = float(np.linalg.norm(trajectory[-1].p - goal.p))

    result = {
        "estimate": estimate,
        "calib_error_mm_per_point": error_mm,
        "noise_deg": noise_deg,
        "samples": args.samples,
        "desired_directions": args.desired,
        "legs": legs,
        "poses_with_all_legs_visible": int(seen.sum()),
        "condition_34_min_margin": float(np.nanmin(margins["34"])),
        "condition_35_min_margin": float(np.nanmin(margins["35"])),
        "condition_36_min_margin": float(np.nanmin(margins["36"])),
        "fraction_of_workspace_stable": float(stable.sum() / len(stable)),  # unseen legs count as not stable
        "fraction_condition_34_holds": float(np.sum(seen & (margins["34"] > 0)) / len(seen)),
        "robustness_radius_mm": 1e3 * radius,
        "robustness_radius_condition_34_mm": 1e3 * radius_34,
        "robustness_radius_is_search_limit": bool(radius >= radii[-1]),
        "robustness_method": (
            f"worst margin over {args.samples} poses x {args.directions} direction sets (each A_i moved by r along its own "
            "uniform random unit vector), on 21 values of r in [0, 200] mm, then bisection to 0.01 mm; conditions (35) and (36)"
        ),
        "robustness_curve": {"radius_mm": 1e3 * radii, "worst_margin_35_36": curve, "worst_margin_34": curve_34},
        "gain": gain,
        "linearized_eigenvalues": lin.pairs(ev_est),
        "linearized_eigenvalues_perfect_calibration": lin.pairs(ev_perfect),
        "linearized_eigenvalues_units": "1/s, continuous-time kinematic loop (legs follow q_dot exactly), central differences",
        "sampled_rates": lin.pairs(rates_est),
        "sampled_rates_perfect_calibration": lin.pairs(rates_perfect),
        "sampled_period_s": period,
        "sampled_ideal_rate": float(np.log(1.0 - gain * period) / period) if gain * period < 1 else None,
        "goal_margins": {k: float(v[0]) for k, v in goal_margins.items()},
        "rate_bound_from_goal_margin_34": -gain * float(goal_margins["34"][0]),
        "slowest_rate_vs_calib_error": {"radius_mm": 1e3 * radii, "worst_slowest_rate": slowest},
        "goal_linearization_unstable_from_mm": st.first_crossing(1e3 * radii, slowest),
        **(drake or {}),
        "trajectory": {
            "source": "drake simulate_closed_loop" if args.drake else "kinematic loop (legs follow q_dot exactly)",
            "drake_summary": drake_summary,
            "duration_s": duration,
            "min_margin_34": float(np.nanmin(traj_margins["34"])),
            "min_margin_35": float(np.nanmin(traj_margins["35"])),
            "min_margin_36": float(np.nanmin(traj_margins["36"])),
            "final_position_error_m": final_error,
        },
        "seed": seed,
        "config": cfg.source,
    }
    result["figures"] = _figures(args.out, margins, result, traj_margins, period)
    return emit(args, "stability", result, _text)


def _text(r):
    ev = np.array(r["linearized_eigenvalues"])
    lines = [
        f"estimate: {r['estimate']}; noise {r['noise_deg']} deg; {r['samples']} workspace poses",
        f"  min margins: (34) {r['condition_34_min_margin']:.4f}, (35) {r['condition_35_min_margin']:.4f}, "
        f"(36) {r['condition_36_min_margin']:.4f}; (35)&(36) hold on {100 * r['fraction_of_workspace_stable']:.1f} % of the sample",
        f"  robustness radius: {r['robustness_radius_mm']:.2f} mm for (35)&(36), {r['robustness_radius_condition_34_mm']:.2f} mm for (34)",
        f"  linearized eigenvalues (1/s): perfect {np.round(np.array(r['linearized_eigenvalues_perfect_calibration'])[:, 0], 5).tolist()}, "
        f"estimate {np.round(ev[:, 0], 4).tolist()} (max |imag| {np.abs(ev[:, 1]).max():.3g})",
        f"  sampled at {r['sampled_period_s']} s: perfect ln(z)/T {np.round(np.array(r['sampled_rates_perfect_calibration'])[:, 0], 5).tolist()} "
        f"(ideal ln(1 - lambda T)/T = {r['sampled_ideal_rate']:.5f})",
        (f"  linearized loop at the goal unstable from a calibration error of {r['goal_linearization_unstable_from_mm']:.1f} mm (worst direction set)"
         if r["goal_linearization_unstable_from_mm"] is not None else
         "  linearized loop at the goal stable over the whole scanned range of calibration errors"),
        f"  goal margin (34) {r['goal_margins']['34']:.4f} -> rate bound {r['rate_bound_from_goal_margin_34']:.4f} 1/s; "
        f"trajectory min margins (35) {r['trajectory']['min_margin_35']:.4f}, (36) {r['trajectory']['min_margin_36']:.4f}",
    ]
    if "linearized_drake" in r:
        d = r["linearized_drake"]
        lines.append(
            f"  Drake closed loop, Phi^{d['window_periods']} after {d['settle_periods']} periods: ln(z)/T perfect "
            f"{np.round(np.array(r['linearized_eigenvalues_drake_perfect_calibration'])[:, 0], 5).tolist()}, estimate "
            f"{np.round(np.array(r['linearized_eigenvalues_drake'])[:, 0], 4).tolist()}; max |Drake - kinematic sampled| "
            f"{d['max_abs_difference_from_kinematic_sampled']:.2g} 1/s")
    lines.append("  written: " + ", ".join(r["figures"]) + " and stability.json")
    return "\n".join(lines)


def _figures(out, margins, r, traj_margins, period) -> list[str]:
    from legvision.models.io import new_figure, save_figure_atomic

    fig = new_figure(figsize=(6, 4))
    ax = fig.subplots()
    for k in ("34", "35", "36"):
        v = margins[k][np.isfinite(margins[k])]
        ax.hist(v, bins=40, histtype="step", label=f"eq. ({k}), min {v.min():.3f}")
    ax.axvline(0, color="k", lw=0.8)
    ax.set_xlabel("positivity margin (smallest eigenvalue of the symmetric part)")
    ax.set_ylabel("poses")
    ax.set_title(f"workspace sample; {r['estimate'][:60]}", fontsize=8)
    ax.legend(fontsize=8)
    save_figure_atomic(fig, f"{out}/margins_histogram.png")

    c = r["robustness_curve"]
    s = r["slowest_rate_vs_calib_error"]
    fig = new_figure(figsize=(11, 4), layout="constrained")
    a1, a2 = fig.subplots(1, 2)
    a1.plot(c["radius_mm"], c["worst_margin_35_36"], "o-", label="worst of (35), (36)")
    a1.plot(c["radius_mm"], c["worst_margin_34"], "s-", label="worst (34)")
    a1.axhline(0, color="k", lw=0.8)
    a1.axvline(r["robustness_radius_mm"], color="r", ls="--", label=f"radius {r['robustness_radius_mm']:.1f} mm")
    a1.set_xlabel("calibration error on each ^cA_i (mm)")
    a1.set_ylabel("worst margin over poses and directions")
    a1.legend(fontsize=8)
    a2.plot(s["radius_mm"], np.clip(s["worst_slowest_rate"], -5, 5), "o-", label="kinematic, continuous, worst set")
    curve = r.get("linearized_drake", {}).get("rate_vs_calib_error")
    if curve:
        a2.plot(curve["radius_mm"], np.clip(curve["drake_slowest_rate"], -5, 5), "s-", label="Drake loop ln(z)/T, set 0")
        a2.plot(curve["radius_mm"], np.clip(np.array(curve["kinematic_sampled_slowest_rate"], dtype=float), -5, 5), "x--",
                label="kinematic sampled ln(z)/T, set 0")
        a2.plot(curve["radius_mm"], np.clip(curve["rate_bound_from_goal_margin_34"], -5, 5), ":",
                label="bound -lambda margin(34), set 0")
    a2.axhline(-r["gain"], color="g", ls=":", label="-lambda")
    a2.axhline(0, color="k", lw=0.8)
    a2.set_xlabel("calibration error on each ^cA_i (mm)")
    a2.set_ylabel("slowest linearized rate at the goal (1/s)")
    a2.legend(fontsize=8)
    save_figure_atomic(fig, f"{out}/robustness.png")

    fig = new_figure(figsize=(6, 4))
    ax = fig.subplots()
    t = period * np.arange(len(traj_margins["35"]))
    for k in ("34", "35", "36"):
        ax.plot(t, traj_margins[k], label=f"eq. ({k})")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("positivity margin")
    ax.set_title(f"along the {r['trajectory']['source']}, home to goal", fontsize=9)
    ax.legend(fontsize=8)
    save_figure_atomic(fig, f"{out}/trajectory_margins.png")
    return ["margins_histogram.png", "robustness.png", "trajectory_margins.png"]
