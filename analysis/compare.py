"""`legvision compare`: the leg-direction servo against what a user would pick instead (docs/compare.md).

Every controller runs from the same start to the same goal with the same noise amplitude and seed,
under the same sweeps: image noise (the Section VI-A amplitude, on leg edges or target bearings) and
model error (each point of the controller's model moved by the same distance along a fixed random
direction: ^cA_i for the leg servo, ^cA_i and ^eB_i for joint-space control, the target points with
^cA_i and ^eB_i for PBVS, ^eB_i for the platform camera). The statistics are computed from the logged
platform poses and commands (the tail as in summary.json: diagrams.closed_loop.tail_errors).
"""
from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

from legvision.diagrams.closed_loop import TAIL_FRACTION, run_and_log, scenario_poses, tail_errors
from legvision.diagrams.compare_loop import (
    DEFAULT_CONTROLLERS,
    ControllerModel,
    build_compared_loop,
    check_compared_scenario,
    check_controller,
    true_model,
)
from legvision.models.errors import ConfigError
from legvision.models.eye_in_hand import (
    eye_in_hand_error_interaction,
    eye_in_hand_interaction,
    eye_in_hand_inverse_jacobian,
)
from legvision.models.hexapod import inverse_kinematics
from legvision.models.io import new_figure, save_figure_atomic
from legvision.models.pose import pose_between
from legvision.models.so3 import rotation_angle_between
from legvision.models.vision_kinematics import interaction_matrices_M, interaction_matrices_N, stack_rows

# Converged: position within CONVERGED_MM and orientation within CONVERGED_DEG of the goal from then on.
CONVERGED_MM = 1.0
CONVERGED_DEG = 0.1
# Which parts of its model each controller holds (and that the model-error sweep moves).
MODEL_PARTS = {"leg_servo": ("p_CA",), "joint_space": ("p_CA", "p_EB"), "pbvs": ("p_ET", "p_CA", "p_EB"),
               "eye_in_hand": ("p_EB",), "ibvs": ("p_ET", "p_CA", "p_EB")}
FULL_SWEEP = {"noise_deg": (0.02, 0.05, 0.1), "model_error_mm": (1.0, 2.0, 5.0)}
QUICK_SWEEP = {"noise_deg": (0.05,), "model_error_mm": (2.0,)}


@dataclass(frozen=True)
class ErrorSetting:
    """One column of the sweep: image noise amplitude (deg) and model error (mm)."""

    noise_deg: float
    model_error_mm: float


def error_settings(noise_deg, model_error_mm) -> list[ErrorSetting]:
    """The nominal setting (no noise, exact model), then each noise level alone, then each model error alone."""
    for value, flag in [(v, "--noise-deg") for v in noise_deg] + [(v, "--model-error-mm") for v in model_error_mm]:
        if not (np.isfinite(value) and value >= 0):
            raise ConfigError(f"{flag}: expected non-negative numbers, got {value}")
    return ([ErrorSetting(0.0, 0.0)] + [ErrorSetting(float(n), 0.0) for n in noise_deg if n > 0]
            + [ErrorSetting(0.0, float(e)) for e in model_error_mm if e > 0])


def parse_controllers(text: str | None) -> list[str]:
    """'leg_servo,pbvs' -> ['leg_servo', 'pbvs'] (default: the four of DEFAULT_CONTROLLERS); ConfigError naming an unknown one."""
    if text is None:
        return list(DEFAULT_CONTROLLERS)
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise ConfigError("--controllers: expected a comma-separated list such as leg_servo,pbvs")
    return [check_controller(n) for n in dict.fromkeys(names)]


def perturbed_model(cfg, name: str, error_m: float, seed: int) -> ControllerModel:
    """The true model with each point of `name`'s parts (MODEL_PARTS) moved by error_m along a random unit direction.

    The directions depend only on the seed, so every size and controller moves the same points the same way.
    """
    model = true_model(cfg)
    rng = np.random.default_rng([seed, 14])
    moved = {}
    for part in ("p_CA", "p_EB", "p_ET"):
        points = getattr(model, part)
        d = rng.normal(size=points.shape)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        moved[part] = points + error_m * d if part in MODEL_PARTS[name] else points
    return ControllerModel(**moved)


def convergence_time(times: np.ndarray, position_mm: np.ndarray, orientation_deg: np.ndarray) -> float | None:
    """First time from which the error stays within CONVERGED_MM and CONVERGED_DEG; None if it never does."""
    inside = (position_mm < CONVERGED_MM) & (orientation_deg < CONVERGED_DEG)
    outside = np.nonzero(~inside)[0]
    if outside.size == 0:
        return float(times[0])
    k = int(outside[-1]) + 1
    return float(times[k]) if k < len(times) else None


def run_statistics(times, poses, goal, q_dot, constraint_violation) -> dict:
    """Final, tail (closed_loop.tail_errors: the last TAIL_FRACTION of the run) and peak statistics, from the logged signals."""
    position_mm = np.array([1e3 * np.linalg.norm(X.p - goal.p) for X in poses])
    orientation_deg = np.array([np.rad2deg(rotation_angle_between(X.R, goal.R)) for X in poses])
    return {
        "final_position_error_mm": float(position_mm[-1]),
        "final_orientation_error_deg": float(orientation_deg[-1]),
        **tail_errors(times, poses, goal),
        "convergence_time_s": convergence_time(times, position_mm, orientation_deg),
        "peak_leg_speed_m_s": float(np.max(np.abs(q_dot))),
        "constraint_violation_max_um": float(1e6 * np.max(constraint_violation)),
    }, position_mm, orientation_deg


def pose_estimate_error(cfg, estimated_pose, poses) -> float | None:
    """Mean distance (mm) between the pose sensor's E (joint_space: legs + encoders; pbvs: PnP) and the true one."""
    if estimated_pose is None:
        return None
    seen = np.any(estimated_pose != 0.0, axis=1)
    p_C = np.array([cfg.camera.X_CW.apply(X.p) for X in poses])
    return float(1e3 * np.mean(np.linalg.norm(estimated_pose[seen, :3] - p_C[seen], axis=1))) if seen.any() else None


def path_conditioning(cfg, samples: int = 21) -> dict:
    """Smallest sigma_min / sigma_max along the straight start-goal path of the matrix each controller inverts.

    leg_servo: N^T of the six legs (eq. 29) and of legs 0, 2, 4; eye_in_hand: N in E; pbvs and joint_space
    invert nothing (eq. 5 maps the twist forward), so the robot's own D (eq. 5) is their limit.
    """
    g, camera = cfg.geometry, cfg.camera
    start, goal = scenario_poses(cfg)
    _, u_goal_W = inverse_kinematics(g, goal)
    u_d_C, u_d_E = camera.X_CW.rotate(u_goal_W), goal.inverse().rotate(u_goal_W)
    worst = {"robot_D": 1.0, "leg_servo_N": 1.0, "leg_servo_N_legs_0_2_4": 1.0, "eye_in_hand_N": 1.0}

    def rcond(A):
        s = np.linalg.svd(A, compute_uv=False)
        return float(s[-1] / s[0])

    for f in np.linspace(0.0, 1.0, samples):
        X = pose_between(start, goal, f)
        q, u_W = inverse_kinematics(g, X)
        u_C, u_E = camera.X_CW.rotate(u_W), X.inverse().rotate(u_W)
        M_T = interaction_matrices_M(u_C, cfg.p_CA_true, q)
        N_T = interaction_matrices_N(M_T, u_d_C)
        N_E = eye_in_hand_error_interaction(eye_in_hand_interaction(u_E, g.p_EB, q), u_d_E)
        values = {"robot_D": rcond(eye_in_hand_inverse_jacobian(u_E, g.p_EB)), "leg_servo_N": rcond(stack_rows(N_T)),
                  "leg_servo_N_legs_0_2_4": rcond(stack_rows(N_T[[0, 2, 4]])), "eye_in_hand_N": rcond(N_E.reshape(-1, 6))}
        worst = {k: min(worst[k], v) for k, v in values.items()}
    return worst


def run_controller(cfg, name: str, setting: ErrorSetting, seed: int) -> tuple[dict, dict]:
    """One run of controller `name` under `setting`: (row, series) with the series of errors against time."""
    run_cfg = cfg.with_overrides([("noise", "amplitude_deg", setting.noise_deg), ("noise", "seed", seed)])
    start, goal = scenario_poses(run_cfg)
    model = perturbed_model(run_cfg, name, 1e-3 * setting.model_error_mm, seed)
    check_compared_scenario(run_cfg, name, start, goal, model)
    loop = build_compared_loop(run_cfg, name, goal, start, model)
    run = run_and_log(loop, start, run_cfg.scenario.duration)
    stats, position_mm, orientation_deg = run_statistics(run.times, run.platform_poses, goal,
                                                         run.signals["leg_velocity_command"],
                                                         run.signals["constraint_violation"])
    status = run.signals["servo_status"][:, 0]
    row = {"controller": name, "noise_deg": setting.noise_deg, "model_error_mm": setting.model_error_mm, **stats,
           "pose_estimate_error_mm": pose_estimate_error(run_cfg, run.signals.get("estimated_pose"), run.platform_poses),
           "stopped_samples": int(np.count_nonzero(status != 0.0)),
           "min_measurements_used": int(run.signals["servo_status"][:, 1].min()), "wall_time_s": run.wall_time_s}
    return row, {"times": run.times, "position_error_mm": position_mm, "orientation_error_deg": orientation_deg}


def compare(cfg, controllers, settings: list[ErrorSetting], seed: int, progress: bool = False) -> tuple[dict, dict]:
    """Every controller under every setting: ({rows, ...}, series keyed by (controller, setting))."""
    for name in controllers:  # every bad scenario before the first run
        check_compared_scenario(cfg, name, *scenario_poses(cfg), true_model(cfg))
    rows, series = [], {}
    total, done = len(controllers) * len(settings), 0
    for setting in settings:
        for name in controllers:
            row, s = run_controller(cfg, name, setting, seed)
            rows.append(row)
            series[(name, setting)] = s
            done += 1
            if progress:
                sys.stderr.write(f"\rcompare: {done}/{total} runs")
                sys.stderr.flush()
    if progress:
        sys.stderr.write("\n")
    result = {"rows": rows, "path_conditioning": path_conditioning(cfg), "controllers": list(controllers), "seed": seed, "duration_s": cfg.scenario.duration,
              "gain": cfg.controller.gain, "tail_fraction": TAIL_FRACTION,
              "converged_within": {"position_mm": CONVERGED_MM, "orientation_deg": CONVERGED_DEG},
              "model_parts": {n: list(MODEL_PARTS[n]) for n in controllers}, "config": cfg.source}
    return result, series


def table_text(result: dict) -> str:
    """The comparison table, one line per controller and setting."""
    head = (f"{'controller':12} {'noise':>6} {'model':>6} {'final mm':>9} {'final deg':>9} {'tail mm':>9} "
            f"{'tail max':>9} {'conv s':>6} {'peak m/s':>8}")
    lines = [head, "-" * len(head)]
    for r in result["rows"]:
        conv = "-" if r["convergence_time_s"] is None else f"{r['convergence_time_s']:.2f}"
        lines.append(f"{r['controller']:12} {r['noise_deg']:6.3f} {r['model_error_mm']:6.1f} "
                     f"{r['final_position_error_mm']:9.4f} {r['final_orientation_error_deg']:9.4f} "
                     f"{r['tail_mean_position_error_mm']:9.4f} {r['tail_max_position_error_mm']:9.4f} "
                     f"{conv:>6} {r['peak_leg_speed_m_s']:8.3f}")
    lines.append(f"(noise: deg, Section VI-A; model: mm moved per model point; tail: last {int(100 * TAIL_FRACTION)} % of "
                 f"{result['duration_s']:g} s; conv: within {CONVERGED_MM} mm and {CONVERGED_DEG} deg from then on)")
    return "\n".join(lines)


def save_figures(result: dict, series: dict, out) -> list[str]:
    """compare_sweeps.png (tail mean error against noise and against model error) and compare_errors.png (errors against time)."""
    names = result["controllers"]
    rows = result["rows"]
    fig = new_figure(figsize=(10, 4))
    axes = fig.subplots(1, 2)
    for ax, key, label in ((axes[0], "noise_deg", "image noise (deg)"), (axes[1], "model_error_mm", "model error (mm)")):
        for name in names:
            pts = sorted((r[key], r["tail_mean_position_error_mm"]) for r in rows if r["controller"] == name
                         and r["noise_deg" if key == "model_error_mm" else "model_error_mm"] == 0.0)
            if len(pts) > 1:
                ax.semilogy([p[0] for p in pts], [max(p[1], 1e-6) for p in pts], "o-", label=name)
        ax.set_xlabel(label)
        ax.set_ylabel("tail mean position error (mm)")
        ax.grid(True, which="both", alpha=0.3)
        if ax.lines:
            ax.legend()
    fig.tight_layout()
    files = [save_figure_atomic(fig, f"{out}/compare_sweeps.png").name]
    worst_model = max((s for _, s in series), key=lambda s: (s.model_error_mm, -s.noise_deg))
    shown = [ErrorSetting(0.0, 0.0)] + ([worst_model] if worst_model.model_error_mm > 0 else [])
    fig = new_figure(figsize=(5 * len(shown), 4))
    axes = fig.subplots(1, len(shown), squeeze=False)
    for ax, setting in zip(axes[0], shown):
        for name in names:
            s = series.get((name, setting))
            if s is not None:
                ax.semilogy(s["times"], np.maximum(s["position_error_mm"], 1e-6), label=name)
        ax.set_title(f"noise {setting.noise_deg:g} deg, model error {setting.model_error_mm:g} mm")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("platform position error (mm)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.tight_layout()
    files.append(save_figure_atomic(fig, f"{out}/compare_errors.png").name)
    return files
