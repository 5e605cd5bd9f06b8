"""The three figures of Section VI-B (2006 paper) from a closed-loop run (diagrams/closed_loop.py).

Fig. 7: e_i^T e_i of each leg against time (log scale). Fig. 8: joint velocities. Fig. 9: the
platform trajectory in 3-D (start, goal) and the legs' image trajectories. Fig. 12 (Section VI-E, the experiment):
the controlled leg direction errors.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from legvision.models.io import new_figure, save_figure_atomic

FIGURE_NAMES = ("leg_errors.png", "joint_velocities.png", "trajectories.png")
LEG_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def leg_error_figure(result):
    """Fig. 7: per-leg e_i^T e_i (eq. 20) on a log scale, with the e^(-2 lambda t) reference."""
    fig = new_figure(figsize=(6.4, 4.2))
    ax = fig.add_subplot(1, 1, 1)
    t = result.times
    for i in range(6):
        y = result.leg_error_sq[:, i]
        if np.any(y > 0):
            ax.semilogy(t, np.where(y > 0, y, np.nan), color=LEG_COLOURS[i], label=f"leg {i}")
    s = result.summary
    if s.get("expected_decay_rate") is not None and np.any(result.E_sq > 0):
        ref = result.E_sq[0] / 6 * np.exp(s["expected_decay_rate"] * t)
        ax.semilogy(t, ref, "k:", label=r"$e^{-2\lambda t}$")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(r"$e_i^T e_i$")
    ax.set_title(f"Leg errors (lambda = {s['gain']:g}, noise {s['noise_deg']:g} deg)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    return fig


def joint_velocity_figure(result):
    """Fig. 8: the commanded joint velocities q_dot of eq. (32)."""
    fig = new_figure(figsize=(6.4, 4.2))
    ax = fig.add_subplot(1, 1, 1)
    for i in range(6):
        ax.step(result.times, result.leg_velocity_command[:, i], where="post", color=LEG_COLOURS[i], label=f"leg {i}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("joint velocity (m/s)")
    ax.set_title("Joint velocities (command held between camera samples)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, ncol=3)
    return fig


def trajectory_figure(result, cfg):
    """Fig. 9: platform centre trajectory in 3-D (top) and each leg's image trajectory (bottom).

    In the image: the projected leg axis A_iB_i at the start (dashed) and the goal (dash-dotted),
    and the path of the projected B_i during the run.
    """
    fig = new_figure(figsize=(6.4, 9.0))
    ax3 = fig.add_subplot(2, 1, 1, projection="3d")
    p = np.array([X.p for X in result.platform_poses])
    ax3.plot(p[:, 0], p[:, 1], p[:, 2], "b-", label="platform centre")
    ax3.scatter(*result.start.p, color="m", marker="o", label="initial")
    ax3.scatter(*result.goal.p, color="r", marker="*", s=80, label="desired")
    points = np.vstack([p, result.start.p, result.goal.p])
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    half = max(0.5 * np.ptp(points, axis=0).max(), 0.01) * 1.1  # equal scales on the three axes
    ax3.set_xlim(centre[0] - half, centre[0] + half)
    ax3.set_ylim(centre[1] - half, centre[1] + half)
    ax3.set_zlim(centre[2] - half, centre[2] + half)
    ax3.set_box_aspect((1, 1, 1))
    ax3.set_xlabel("x (m)")
    ax3.set_ylabel("y (m)")
    ax3.set_zlabel("z (m)")
    ax3.set_title("Platform trajectory")
    ax3.legend(fontsize=8)

    ax = fig.add_subplot(2, 1, 2)
    cam, g = cfg.camera, cfg.geometry
    X_CW = cam.X_CW
    a_px = cam.project(X_CW.apply(g.p_WA))
    b_px = np.array([cam.project(X_CW.apply(X.apply(g.p_EB))) for X in result.platform_poses])  # (n, 6, 2)
    goal_b = cam.project(X_CW.apply(result.goal.apply(g.p_EB)))
    for i in range(6):
        c = LEG_COLOURS[i]
        ax.plot([a_px[i, 0], b_px[0, i, 0]], [a_px[i, 1], b_px[0, i, 1]], "--", color=c, lw=1)
        ax.plot([a_px[i, 0], goal_b[i, 0]], [a_px[i, 1], goal_b[i, 1]], "-.", color=c, lw=1)
        ax.plot(b_px[:, i, 0], b_px[:, i, 1], "-", color=c, lw=2, label=f"leg {i}")
    ax.set_xlim(0, cam.width)
    ax.set_ylim(cam.height, 0)
    ax.set_aspect("equal")
    ax.set_xlabel("column (px)")
    ax.set_ylabel("row (px)")
    ax.set_title("Image trajectories (dashed: start, dash-dotted: goal, solid: path of B_i)")
    ax.legend(fontsize=8, ncol=3)
    return fig


def error_history_figure(results: dict, path, title: str) -> Path:
    """E^T E (eq. 20) against time, log scale, one curve per labelled closed-loop result (Fig. 10 style)."""
    fig = new_figure(figsize=(6.4, 4.0))
    ax = fig.add_subplot(1, 1, 1)
    for label, result in results.items():
        ax.semilogy(result.times, np.maximum(result.E_sq, 1e-30), label=label)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("E^T E")
    ax.set_title(title)
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    return save_figure_atomic(fig, path)


def leg_direction_error_figure(result, legs):
    """Fig. 12 (Section VI-E): the three components of each controlled leg's direction error e_i (eq. 20) against time."""
    fig = new_figure(figsize=(6.4, 4.2))
    ax = fig.add_subplot(1, 1, 1)
    t = result.times
    e = result.signals["servo_error"].reshape(len(t), 6, 3)
    for i in legs:
        for c, style in enumerate(("-", "--", ":")):
            ax.plot(t, e[:, i, c], style, color=LEG_COLOURS[i], lw=1.0, label=f"leg {i}" if c == 0 else None)
    s = result.summary
    conv = s.get("convergence_time_s")
    if conv is not None:
        ax.axvline(conv, color="k", lw=0.8, alpha=0.5)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(r"$e_i$ components (x solid, y dashed, z dotted)")
    ax.set_title(f"Controlled leg direction errors ({s.get('scenario', '')}, noise {s['noise_deg']:g} deg)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, ncol=3)
    return fig


# Written for the experiment scenario (docs/experiment.md) beside FIGURE_NAMES.
EXPERIMENT_FIGURE = "leg_direction_errors.png"


def save_figures(result, cfg, out_dir) -> list[Path]:
    """Write the three PNG figures into out_dir (atomically), and Fig. 12 for the experiment; returns their paths."""
    out_dir = Path(out_dir)
    figures = [leg_error_figure(result), joint_velocity_figure(result), trajectory_figure(result, cfg)]
    names = list(FIGURE_NAMES)
    if cfg.scenario.name == "experiment":
        figures.append(leg_direction_error_figure(result, cfg.controller.legs))
        names.append(EXPERIMENT_FIGURE)
    return [save_figure_atomic(fig, out_dir / name) for fig, name in zip(figures, names)]
