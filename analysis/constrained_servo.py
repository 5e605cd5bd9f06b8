"""The constrained servo's reports (docs/constrained_servo.md): leg lengths against the stops for several runs, and
the QP solvers compared on the states along a path (speed, accuracy against scipy's bounded least squares)."""
from __future__ import annotations

import time

import numpy as np
from scipy.optimize import lsq_linear

from legvision.diagrams.figures import _figure
from legvision.models.constrained_servo import ConstrainedServoLaw, ServoLimits, servo_problem
from legvision.models.hexapod import inverse_kinematics
from legvision.models.io import save_figure_atomic
from legvision.models.leg_path import path_from_offsets


def leg_length_figure(results: dict, cfg, path, margin: float | None = None):
    """One panel per run (label -> ClosedLoopResult): the six leg lengths against q_min, q_max (and the qp margin)."""
    g = cfg.geometry
    fig = _figure(figsize=(6.0 * len(results), 4.2))
    axes = fig.subplots(1, len(results), sharey=True, squeeze=False)
    for ax, (label, result) in zip(axes[0], results.items()):
        for i in range(6):
            ax.plot(result.times, result.leg_lengths[:, i], label=f"leg {i}")
        for stop in (g.stroke_min, g.stroke_max):
            ax.axhline(stop, color="k", lw=1.2)
        if margin:
            for band in (g.stroke_min + margin, g.stroke_max - margin):
                ax.axhline(band, color="k", lw=0.8, ls=":")
        s = result.summary
        ax.set_title(f"{label}: {s['time_at_stroke_limit_s']:.2f} s at a stop, min margin {s['min_stroke_margin_mm']:.2f} mm",
                     fontsize=9)
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3)
    low = min(float(r.leg_lengths.min()) for r in results.values())
    high = max(float(r.leg_lengths.max()) for r in results.values())
    axes[0][0].set_ylim(max(g.stroke_min - 0.003, low - 0.01), min(g.stroke_max + 0.003, high + 0.01))
    axes[0][0].set_ylabel("leg length q_i (m); stops solid, qp margin dotted")
    axes[0][-1].legend(fontsize=7, loc="best")
    return save_figure_atomic(fig, path)


def compare_qp_solvers(cfg, samples: int = 200, repeat: int = 3) -> dict:
    """Median solve time (ms) and iterations per update of each Drake solver, warm and cold started, on `samples`
    states along the geodesic from the start to the goal (the QP of every update of a run; speed limit active).

    Accuracy: D_inv is invertible, so the QP is min ||N^T D_inv^-1 q_dot + r|| over the box of leg speeds,
    solved independently by scipy's bounded-variable least squares; reported as the largest leg-speed difference."""
    g = cfg.geometry
    start = cfg.start_pose()
    goal = cfg.goal_pose(start)
    path = path_from_offsets(start, [(*cfg.scenario.goal_translation, *cfg.scenario.goal_rotation_deg)], duration=1.0)
    u_d = cfg.camera.X_CW.rotate(inverse_kinematics(g, goal)[1])
    servoed = np.zeros(6, dtype=bool)
    servoed[list(cfg.controller.legs)] = True
    period = 1.0 / cfg.camera_settings.rate_hz
    limits = ServoLimits(g.stroke_min, g.stroke_max, cfg.controller.stroke_margin, cfg.robot.max_leg_speed, period)
    problems = []
    for t in np.linspace(0.0, 1.0, samples):
        q, u_W = inverse_kinematics(g, path.state(t)[0])
        u = cfg.camera.X_CW.rotate(u_W)
        problems.append((*servo_problem(u, u_d, q, cfg.p_CA_true, servoed, cfg.controller.gain), q))
    out = {}
    for solver in ("osqp", "clarabel"):
        for warm in (True, False):
            best = None
            for _ in range(repeat):
                law = ConstrainedServoLaw(solver, warm_start=warm)
                times, iterations, speeds = [], [], []
                for N_T, r, D, q in problems:
                    start_time = time.perf_counter()
                    sol = law.solve(N_T, r, D, q, limits)
                    times.append(time.perf_counter() - start_time)
                    iterations.append(sol.iterations if sol.iterations is not None else np.nan)
                    speeds.append(D @ sol.tau_c)
                median = float(np.median(times))
                if best is None or median < best["solve_ms_median_with_update"] / 1e3:
                    best = {"solve_ms_median_with_update": 1e3 * median,
                            "iterations_median": float(np.nanmedian(iterations)),
                            "speeds": np.array(speeds)}
            out[f"{solver}_{'warm' if warm else 'cold'}"] = best
    reference = []
    for N_T, r, D, q in problems:
        low, high = limits.speed_bounds(q)
        reference.append(lsq_linear(N_T @ np.linalg.inv(D), -r, bounds=(low, high), method="bvls", tol=1e-14).x)
    for entry in out.values():
        entry["max_leg_speed_error_m_s"] = float(np.max(np.abs(entry.pop("speeds") - np.array(reference))))
    return out
