"""03 - Calibrating the ^cA_i from the legs' edges in the 64 extremal configurations (Section V, VI-C).

Each leg at q_min or q_max: 64 poses (forward kinematics). In each, every edge h^e of leg i
satisfies h^e . ^cA_i = -R (eq. 37-38), so ^cA_i is a linear least-squares problem (eq. 39). The
"refined" estimator is the maximum-likelihood bundle adjustment over all the edges and encoders.
Both are compared, at the Section VI-A noise of 0.05 deg, with their Cramer-Rao lower bounds.

Run: .venv/bin/python examples/03_calibrate.py   (20 repetitions, a few seconds)
"""
import os

import numpy as np

from legvision.analysis.calibration import crlb, estimate, extremal_configurations, kinematic_edges, rms_point_error_bound
from legvision.models.config import load_config

reps = 2 if os.environ.get("LEGVISION_EXAMPLE_QUICK") else 20
noise_rad = np.deg2rad(0.05)
cfg = load_config()
problem = extremal_configurations(cfg.geometry, cfg.camera)
print(f"{problem.n} extremal configurations used, {len(problem.skipped)} skipped")

rng = np.random.default_rng(cfg.seed)
errors = {"linear": [], "refined": []}  # ||^cA_i estimate - ^cA_i|| (m), all legs, all repetitions
for _ in range(reps):
    edges = kinematic_edges(problem, noise_rad, rng)  # exact eq. (15-16) edges + the noise of Section VI-A
    for method in errors:
        est = estimate(method, edges, problem.q, cfg.geometry.leg_radius, noise_rad)
        errors[method].append(np.linalg.norm(est.p_CA - problem.p_CA_true, axis=1))

print(f"0.05 deg, {reps} repetitions   RMS point error   CRLB   median point error")
for method, e in errors.items():
    e = np.concatenate(e)
    bound = rms_point_error_bound(crlb(method, problem, noise_rad))
    print(f"  {method:8s}                 {1e3 * np.sqrt(np.mean(e ** 2)):6.3f} mm   {1e3 * bound:6.3f} mm   "
          f"{1e3 * np.median(e):6.3f} mm")
