"""`legvision info`: the robot, camera and noise model in use, and a short kinematics demo."""
from __future__ import annotations

import numpy as np

HELP = "print the robot, camera, noise model and controller in use (from the configuration)"


def add_arguments(p):
    p.add_argument("--print-config", action="store_true", help="print the configuration in use (after --config and --set) as a commented TOML file to copy and edit")
    p.add_argument("--demo", action="store_true", help="also run a short kinematics demo: IK, FK and leg edges at the goal pose")


def run(args) -> int:
    from legvision.models.config import config_template, load_config

    cfg = load_config(args.config, args.set)
    if args.print_config:
        print(config_template(cfg.settings), end="")
        return 0
    print(describe(cfg))
    if args.demo:
        print(demo(cfg))
    return 0


def describe(cfg) -> str:
    from legvision.models.camera import observe_legs
    from legvision.models.hexapod import inverse_jacobian_about, inverse_kinematics

    g, cam = cfg.geometry, cfg.camera
    home = g.home_pose()
    q, u = inverse_kinematics(g, home)
    D = inverse_jacobian_about(u, home.apply(g.p_EB), home.p)
    seen = observe_legs(g, cam, home).visible
    r, c, n, k = cfg.robot, cfg.camera_settings, cfg.noise, cfg.controller
    lines = [
        f"configuration: {cfg.source}",
        "robot: Gough-Stewart 'Table de Stewart' (2006 paper, Section VI; angle step 2k*pi/3)",
        f"  base radius {r.base_radius} m, alpha {r.base_half_angle_deg} deg; platform radius {r.platform_radius} m, beta {r.platform_half_angle_deg} deg",
        f"  stroke [{g.stroke_min}, {g.stroke_max}] m, leg cylinder radius {g.leg_radius} m, platform mass {r.platform_mass} kg",
        f"  home pose (all legs {g.stroke_min} m): platform {home.p[2]:.4f} m above the base; "
        f"cond(D_inv about the platform centre, m & rad) = {np.linalg.cond(D):.2f}",
        f"camera{' 0 (' + cfg.camera_names[0] + ', the reference C0)' if len(cfg.cameras) > 1 else ''}: {cam.width}x{cam.height} px, fx {cam.fx}, fy {cam.fy}, principal point ({cam.cx}, {cam.cy})",
        f"  optical centre {list(c.position)} m looking at {list(c.target)} m (base frame); rate {c.rate_hz} Hz "
        f"(rendered {c.rendered_rate_hz} Hz); legs visible at home: {int(seen.sum())}/6",
        f"  self-occlusion model: {'on' if cam.model_occlusions else 'off'} (legs need {cam.min_visible_fraction:g} of each edge visible)",
        *[f"camera {k} ({name}, {c_k.kind}): {m.width}x{m.height} px, fx {m.fx}; optical centre {list(c_k.position)} m; "
          f"{c_k.rate_hz} Hz (rendered {c_k.rendered_rate_hz} Hz), phase {c_k.phase_s} s; legs visible at home: "
          f"{int(observe_legs(g, m, home).visible.sum())}/6"
          for k, (name, c_k, m) in enumerate(zip(cfg.camera_names, cfg.cameras, cfg.camera_models)) if k > 0],
        f"noise: edge unit vectors rotated by a random angle uniform in [0, {n.amplitude_deg}] deg about a uniform axis; seed {n.seed}",
        f"controller: lambda {k.gain}" + (f" adaptive ({k.gain_zero} -> {k.gain_inf}, slope {k.slope_zero})" if k.adaptive else " constant")
        + f"; legs {list(k.legs)}; joint sensors {'used' if k.use_joint_sensors else 'not used (q_med)'}",
    ]
    return "\n".join(lines)


def demo(cfg) -> str:
    from legvision.models.camera import observe_legs
    from legvision.models.hexapod import forward_kinematics, inverse_kinematics
    from legvision.models.lines import direction_from_edges
    from legvision.models.so3 import rotation_angle_between

    g, cam = cfg.geometry, cfg.camera
    goal = cfg.goal_pose()
    q, _ = inverse_kinematics(g, goal)
    fk = forward_kinematics(g, q, seed=g.home_pose())
    obs = observe_legs(g, cam, goal)
    u = direction_from_edges(obs.edges[:, 0], obs.edges[:, 1], obs.u_C)
    lines = [
        "demo: goal pose of Section VI-B (10 cm up, 15 deg about the platform x axis)",
        "  IK leg lengths (m): " + " ".join(f"{v:.4f}" for v in q),
        f"  FK from the home pose: {fk.iterations} Newton iterations, residual {fk.residual:.1e} m, "
        f"position error {np.linalg.norm(fk.X_WE.p - goal.p):.1e} m, "
        f"orientation error {np.rad2deg(rotation_angle_between(fk.X_WE.R, goal.R)):.1e} deg",
        f"  leg directions from the two image edges (eq. 17): max error {np.max(np.abs(u - obs.u_C)[obs.visible]):.1e}",
    ]
    return "\n".join(lines)
