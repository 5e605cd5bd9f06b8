"""02 - The leg-direction visual servo (eq. 20-32) as a Drake diagram around the multibody hexapod.

diagrams.closed_loop wires the plant (six closed U-P-S loops, SAP), the actuation, the LegCamera
(edges at 50 Hz), the eq. (17) estimator, the desired directions of the goal and the controller:
e_i = u_i x u_di (eq. 20), tau_c = -lambda (N^T)^+ E (eq. 31), q_dot = D_inv tau_c (eq. 32).
Noise-free, E^T E decays like exp(-2 lambda t) (Fig. 7).

Run: .venv/bin/python examples/02_servo_in_drake.py   (5 s simulated, about 1 s of wall time)
"""
import os

import numpy as np

from legvision.diagrams.closed_loop import build_closed_loop, fitted_log_slope, run_and_log, scenario_poses
from legvision.models.config import load_config
from legvision.models.so3 import rotation_angle_between

duration = 1.0 if os.environ.get("LEGVISION_EXAMPLE_QUICK") else 5.0
cfg = load_config()
start, goal = scenario_poses(cfg)  # Section VI-B: all legs at q_min -> 10 cm up, 15 deg about x
p_CA = cfg.camera.X_CW.apply(cfg.geometry.p_WA)  # the true ^cA_i (example 03 estimates them)

loop = build_closed_loop(cfg, goal, p_CA)  # gain, legs, noise from cfg: lambda = 1, six legs, no noise
run = run_and_log(loop, start, duration)  # every port sampled once per camera period

E = run.signals["servo_error"]  # (n, 18): the six e_i of eq. (20)
E_sq = np.sum(E ** 2, axis=1)
final = run.platform_poses[-1]
print(f"simulated {duration:g} s in {run.wall_time_s:.2f} s of wall time")
print(f"E^T E: {E_sq[0]:.2e} -> {E_sq[-1]:.2e}, fitted slope of log E^T E {fitted_log_slope(run.times, E_sq):.3f} /s "
      f"(eq. 28 with lambda = 1: -2)")
print(f"final platform error {1e3 * np.linalg.norm(final.p - goal.p):.4f} mm, "
      f"{np.rad2deg(rotation_angle_between(final.R, goal.R)):.5f} deg")
print(f"ball constraints closed to {1e6 * run.signals['constraint_violation'].max():.2f} um")
