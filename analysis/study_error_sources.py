"""The `error-sources` study: what the controller does not know, against the final pose error and eq. (34)-(36).

One curve per source, each point a magnitude of it:

- `encoder-offset`: every encoder reads q_i + s_i m (signs s_i fixed by the seed): the q_i of eq. (27). The paper
  (Section IV-D): "a millimetric accuracy [...] is highly sufficient".
- `focal-length`: the real fx, fy are (1 + m) times the nominal ones; `principal-point`: the real (cx, cy) are m px
  off along the image diagonal; `radial-distortion`: the real lens has k1 = m, not compensated (the tracker fits
  straight lines to curved edges). These act on the calibration too (it sees through the same camera).
- `camera-rotation`: the camera turned by m deg about its own x axis after the calibration; `camera-translation`:
  moved by m mm along (1, 1, 1)/sqrt(3) (base frame) after the calibration.

Each point: `reps` linear calibrations (eq. 39, through the real camera) and servo runs at the study's noise on
the batched loop (analysis.batched_loop.LoopPerturbation), whose tails are the simulated effect; the noise-free
run (noise-free calibration) gives the bias and whether the legs settle; the same with the goal taught through the
real camera (its own image at the goal) shows what teach-by-showing removes. Beside them, the prediction:
the positivity margins of eq. (34), (35), (36) (analysis.stability.condition_margins, min over 11 poses from the
start to the goal, noise-free) and the servo's equilibrium, N_hat E = 0 (the fixed point of eq. 31, tau = 0), solved
for the platform pose by least squares, whose distance to the goal is the predicted final error.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares

from legvision.analysis.batched_loop import (
    LoopPerturbation,
    measured_directions,
    perceived_edges,
    simulate_batched_loop,
)
from legvision.analysis.calibration import estimate_linear_batch, extremal_configurations, kinematic_edges
from legvision.analysis.campaign import repetition_rng, repetition_seed
from legvision.analysis.stability import LegState, condition_margins, stacked_N_T
from legvision.analysis.studies import tail_pose_errors, tail_summary
from legvision.diagrams.closed_loop import scenario_poses
from legvision.models.errors import ConfigError, LegvisionError
from legvision.models.hexapod import inverse_kinematics_batch
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec, rotvec_from_rotation

# source -> (unit of the magnitude, full sweep, quick sweep); 0 is the unperturbed reference of every curve.
SOURCES = {
    "encoder-offset": ("mm", [0.0, 1.0, 3.0, 10.0, 30.0, 100.0, 200.0, 300.0], [0.0, 1.0, 10.0, 100.0]),
    "focal-length": ("%", [0.0, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0], [0.0, 1.0, 5.0, 10.0]),
    "principal-point": ("px", [0.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0], [0.0, 5.0, 20.0, 50.0]),
    "radial-distortion": ("k1", [0.0, -0.01, -0.02, -0.05, -0.1, -0.2, -0.4], [0.0, -0.02, -0.1, -0.2]),
    "camera-rotation": ("deg", [0.0, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0], [0.0, 0.2, 1.0, 2.0]),
    "camera-translation": ("mm", [0.0, 1.0, 5.0, 10.0, 20.0, 50.0, 100.0], [0.0, 5.0, 20.0, 50.0]),
}
AFTER_CALIBRATION = ("encoder-offset", "camera-rotation", "camera-translation")  # the calibration sees the nominal set-up
PATH_POSES = 11  # poses from the start to the goal where the conditions are evaluated
SETTLED_M = 1e-5  # a noise-free run has settled when no leg moves more than this over the last 10 % of the run


@dataclass(frozen=True)
class ErrorSourceCell:
    source: str
    magnitude: float

    @property
    def key(self) -> str:
        return f"{self.source}_{self.magnitude:g}"


def check_sources(sources, noise_deg: float, reps: int) -> None:
    if not len(sources):
        raise ConfigError("the sweep is empty: give at least one error source")
    for s in sources:
        if s not in SOURCES:
            raise ConfigError(f"unknown error source {s!r} (known: {', '.join(SOURCES)})")
    if not (np.isfinite(noise_deg) and noise_deg >= 0.0):
        raise ConfigError(f"noise levels must be non-negative angles in degrees, got {noise_deg}")
    if reps < 1:
        raise ConfigError(f"--reps must be at least 1, got {reps}")


def encoder_signs(seed: int) -> np.ndarray:
    """The fixed +-1 pattern of the encoder offsets (one per leg)."""
    return np.where(np.random.default_rng([seed, 13]).random(6) < 0.5, -1.0, 1.0)


def perturbation_for(cfg, cell: ErrorSourceCell, seed: int) -> LoopPerturbation:
    """The LoopPerturbation of one point of one curve (module docstring)."""
    cam, m = cfg.camera, cell.magnitude
    if cell.source == "encoder-offset":
        return LoopPerturbation(encoder_offsets=tuple(1e-3 * m * encoder_signs(seed)))
    if cell.source == "focal-length":
        return LoopPerturbation(camera=replace(cam, fx=cam.fx * (1 + 0.01 * m), fy=cam.fy * (1 + 0.01 * m)))
    if cell.source == "principal-point":
        return LoopPerturbation(camera=replace(cam, cx=cam.cx + m / np.sqrt(2), cy=cam.cy + m / np.sqrt(2)))
    if cell.source == "radial-distortion":
        return LoopPerturbation(distortion=(m, 0.0, 0.0, 0.0, 0.0))
    if cell.source == "camera-rotation":
        turn = rotation_from_rotvec(np.deg2rad(m) * cam.X_WC.R[:, 0])  # about the camera's own x axis
        return LoopPerturbation(camera=replace(cam, X_WC=Pose(turn @ cam.X_WC.R, cam.X_WC.p)))
    if cell.source == "camera-translation":
        return LoopPerturbation(camera=replace(cam, X_WC=Pose(cam.X_WC.R, cam.X_WC.p + 1e-3 * m * np.ones(3) / np.sqrt(3))))
    raise ConfigError(f"unknown error source {cell.source!r}")


def calibrate_through(cfg, pert: LoopPerturbation, amplitude_deg: float, reps: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """`reps` linear calibrations (eq. 39) of the ^cA_i from the images of the real camera read through the nominal
    one: p_CA (reps, 6, 3) and each one's largest component error (m) against the true ^cA_i of the nominal camera."""
    g, cam = cfg.geometry, cfg.camera
    real = cam if pert.camera is None else pert.camera
    problem = extremal_configurations(g, real)
    amplitude = float(np.deg2rad(amplitude_deg))
    edges = np.stack([kinematic_edges(problem, amplitude, repetition_rng(seed, r)) for r in range(reps)])
    if pert.changes_image:
        R = np.stack([X.R for X in problem.X_WE])
        p = np.stack([X.p for X in problem.X_WE])
        p_RB = real.X_CW.apply(inverse_kinematics_batch(g, R, p)[2])  # (n, 6, 3)
        p_RA = np.broadcast_to(real.X_CW.apply(g.p_WA), p_RB.shape)
        edges = perceived_edges(edges, p_RA, p_RB, real, cam, pert.distortion)
        edges = np.where(problem.visible[None, ..., None, None], edges, 0.0)
    p_CA, _ = estimate_linear_batch(edges, g.leg_radius, np.broadcast_to(problem.visible, edges.shape[:3]))
    return p_CA, np.max(np.abs(p_CA - cam.X_CW.apply(g.p_WA)), axis=(1, 2))


def _controller_view(cfg, pert: LoopPerturbation, R_WE, p_WE, u_d):
    """At poses (n, ...): the true legs in the real camera's frame, what the controller measures, q_hat."""
    g, cam = cfg.geometry, cfg.camera
    real = cam if pert.camera is None else pert.camera
    q, u_W, p_WB = inverse_kinematics_batch(g, R_WE, p_WE)
    u_R, p_RA, p_RB = real.X_CW.rotate(u_W), real.X_CW.apply(g.p_WA), real.X_CW.apply(p_WB)
    up_C = cam.X_CW.rotate(np.array([0.0, 0.0, 1.0]))
    u_hat, valid = measured_directions(g, real, cam, pert.distortion, u_R, p_RA, p_RB, up_C)
    q_hat = q + np.asarray(pert.encoder_offsets) if cfg.controller.use_joint_sensors else np.full_like(q, g.q_median)
    return LegState(q, u_R, np.broadcast_to(p_RA, u_R.shape)), u_hat, valid, q_hat


def desired_directions(cfg, pert: LoopPerturbation, goal: Pose) -> np.ndarray:
    """u_d as the batched loop computes it: eq. (2) at the goal in the nominal camera, or taught through the real one."""
    u_d = cfg.camera.X_CW.rotate(inverse_kinematics_batch(cfg.geometry, goal.R[None], goal.p[None])[1])[0]
    if pert.taught_goal:
        _, u_hat, valid, _ = _controller_view(cfg, pert, goal.R[None], goal.p[None], None)
        u_d = np.where(valid[0, :, None], u_hat[0], u_d)
    return u_d


def predicted_margins(cfg, pert: LoopPerturbation, p_CA_hat, u_d) -> dict:
    """Min over PATH_POSES poses from the start to the goal of the positivity margins of eq. (34), (35), (36)."""
    start, goal = scenario_poses(cfg)
    s = np.linspace(0.0, 1.0, PATH_POSES)
    w = rotvec_from_rotation(goal.R @ start.R.T)
    R = rotation_from_rotvec(s[:, None] * w[None]) @ start.R
    p = start.p + s[:, None] * (goal.p - start.p)
    true, u_hat, valid, q_hat = _controller_view(cfg, pert, R, p, u_d)
    legs = list(cfg.controller.legs)
    m = condition_margins(true, u_hat, np.broadcast_to(p_CA_hat, u_hat.shape), q_hat, np.broadcast_to(u_d, u_hat.shape),
                          legs, valid)
    return {f"margin_{k}": (float(np.nanmin(v)) if np.isfinite(v).any() else None) for k, v in m.items()}


def predicted_equilibrium(cfg, pert: LoopPerturbation, p_CA_hat, u_d) -> dict:
    """The pose where tau = 0 in eq. (31), i.e. N_hat E = 0 with E, N_hat from what the controller measures (noise
    free, the legs seen at the goal), solved by least squares from the goal; its distance (mm, deg) to the goal is the
    predicted final error."""
    _, goal = scenario_poses(cfg)
    seen = _controller_view(cfg, pert, goal.R[None], goal.p[None], u_d)[2][0]
    legs = [i for i in cfg.controller.legs if seen[i]]  # the servoed legs the real camera sees at the goal

    def residual(x):
        R = rotation_from_rotvec(x[:3]) @ goal.R
        _, u_hat, _, q_hat = _controller_view(cfg, pert, R[None], (goal.p + x[3:])[None], u_d)
        E = np.cross(u_hat[0, legs], u_d[legs]).reshape(-1)
        N_T = stacked_N_T(u_hat[0], p_CA_hat, q_hat[0], u_d, legs)
        return N_T.T @ E

    sol = least_squares(residual, np.zeros(6), xtol=1e-14, ftol=1e-14, gtol=1e-14)
    return {"predicted_final_position_error_mm": 1e3 * float(np.linalg.norm(sol.x[3:])),
            "predicted_final_orientation_error_deg": float(np.rad2deg(np.linalg.norm(sol.x[:3]))),
            "predicted_equilibrium_residual": float(np.linalg.norm(sol.fun))}


def _noise_free_run(cfg, pert, p_CA_hat) -> dict:
    result = simulate_batched_loop(cfg.with_overrides([("noise", "amplitude_deg", 0.0)]), [0],
                                   p_CA_estimates=p_CA_hat[None], perturbation=pert)
    last = result.leg_lengths[0, -max(2, int(round(0.1 * len(result.times)))):]
    return {"final_position_error_mm": 1e3 * float(result.final_position_error_m()[0]),
            "final_orientation_error_deg": float(np.rad2deg(result.final_orientation_error_rad()[0])),
            "settled": bool(np.ptp(last, axis=0).max() < SETTLED_M) and int(result.safe_stop_samples[0]) == 0}


def error_source_cell(cfg, cell: ErrorSourceCell, noise_deg: float, gain_times_period: float, reps: int, seed: int) -> dict:
    """One point of one curve (module docstring); a point the loop or the calibration cannot run gives its `error`."""
    unit = SOURCES[cell.source][0]
    row = {"source": cell.source, "magnitude": cell.magnitude, "unit": unit, "noise_deg": noise_deg,
           "gain_times_period": gain_times_period, "reps": reps}
    run_cfg = cfg.with_overrides([("controller", "gain", gain_times_period * cfg.camera_settings.rate_hz),
                                  ("noise", "amplitude_deg", noise_deg)])
    pert = perturbation_for(run_cfg, cell, seed)
    calibration = LoopPerturbation() if cell.source in AFTER_CALIBRATION else pert
    try:
        p_CA, calib_error = calibrate_through(run_cfg, calibration, noise_deg, reps, seed)
        p_CA_exact, exact_error = calibrate_through(run_cfg, calibration, 0.0, 1, seed)
        result = simulate_batched_loop(run_cfg, [repetition_seed(seed + 1, r) for r in range(reps)], p_CA_estimates=p_CA,
                                       perturbation=pert)
        tails = tail_summary(tail_pose_errors(run_cfg, result))
        clean = _noise_free_run(run_cfg, pert, p_CA_exact[0])
        taught_pert = replace(pert, taught_goal=True)
        taught = _noise_free_run(run_cfg, taught_pert, p_CA_exact[0])
        _, goal = scenario_poses(run_cfg)
        u_d = desired_directions(run_cfg, pert, goal)
        prediction = {**predicted_margins(run_cfg, pert, p_CA_exact[0], u_d),
                      **predicted_equilibrium(run_cfg, pert, p_CA_exact[0], u_d)}
        taught_prediction = predicted_equilibrium(run_cfg, taught_pert, p_CA_exact[0],
                                                  desired_directions(run_cfg, taught_pert, goal))
    except LegvisionError as exc:
        return dict(row, error=str(exc))
    return dict(row,
                calibration_max_component_error_mm_median=1e3 * float(np.median(calib_error)),
                calibration_bias_mm=1e3 * float(exact_error[0]),
                **tails,
                final_position_error_mm_median=1e3 * float(np.median(result.final_position_error_m())),
                noise_free=clean, noise_free_taught_goal=taught,
                predicted=prediction,
                predicted_taught_goal_final_position_error_mm=taught_prediction["predicted_final_position_error_mm"])


def error_sources_figure(rows: list[dict]):
    """Per source: the simulated noise-free final error, the predicted one (equilibrium), the noisy tail median
    against the magnitude; the margin of eq. (34) on a second axis."""
    from matplotlib.figure import Figure

    sources = [s for s in SOURCES if any(r["source"] == s for r in rows)]
    cols = 3
    nrows = max(1, int(np.ceil(len(sources) / cols)))
    fig = Figure(figsize=(4.3 * cols, 3.4 * nrows))
    axes = np.atleast_1d(fig.subplots(nrows, cols, squeeze=False)).ravel()
    for ax, source in zip(axes, sources):
        cells = sorted((r for r in rows if r["source"] == source and "error" not in r), key=lambda r: abs(r["magnitude"]))
        x = [abs(r["magnitude"]) for r in cells]
        ax.plot(x, [r["noise_free"]["final_position_error_mm"] for r in cells], "o-", label="loop, noise-free")
        ax.plot(x, [r["predicted"]["predicted_final_position_error_mm"] for r in cells], "k+--", ms=9,
                label="predicted (N E = 0)")
        ax.plot(x, [r["tail_median_position_mm"] for r in cells], "s-", label="loop, noisy tail median")
        ax.plot(x, [r["noise_free_taught_goal"]["final_position_error_mm"] for r in cells], "^:", label="taught goal")
        ax.set_yscale("symlog", linthresh=1e-3)
        ax.set_xlabel(f"|{source}| ({SOURCES[source][0]})")
        ax.set_ylabel("final position error (mm)")
        ax.set_title(source)
        ax.grid(True, alpha=0.3)
        twin = ax.twinx()
        twin.plot(x, [r["predicted"]["margin_34"] for r in cells], "r.-", lw=0.8, label="margin eq. (34)")
        twin.axhline(0.0, color="r", lw=0.5)
        twin.set_ylabel("margin eq. (34)", color="r")
    for ax in axes[len(sources):]:
        ax.set_visible(False)
    axes[0].legend(fontsize=6, loc="upper left")
    fig.tight_layout()
    return fig
