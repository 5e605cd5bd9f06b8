"""04 - Where is the servo provably stable? Conditions (35)-(36) over a workspace slice (Section IV-D).

With a calibration error on the ^cA_i, the loop stays stable where P35 = D_hat D^+ > 0 and
P36 = N_hat^T+ N^T > 0 (a matrix P is positive when the symmetric part's smallest eigenvalue is).
The slice: platform at the goal's height and orientation, x and y over +-10 cm; the controller
servoes towards the goal's leg directions. Then the robustness radius: the largest error on every
^cA_i (any directions) for which both conditions hold on the whole slice.

Run: .venv/bin/python examples/04_stability_map.py
"""
import os

import numpy as np

from legvision.analysis import stability as st
from legvision.models.config import load_config
from legvision.models.hexapod import within_stroke

quick = bool(os.environ.get("LEGVISION_EXAMPLE_QUICK"))
n, n_sets, error_m = (7, 8, 0.15) if quick else (21, 30, 0.15)
cfg = load_config()
robot, camera, goal = cfg.geometry, cfg.camera, cfg.goal_pose()

x, y = np.meshgrid(np.linspace(-0.1, 0.1, n), np.linspace(-0.1, 0.1, n), indexing="xy")
p_WE = np.stack([goal.p[0] + x.ravel(), goal.p[1] + y.ravel(), np.full(n * n, goal.p[2])], axis=1)
R_WE = np.broadcast_to(goal.R, (n * n, 3, 3))
true = st.legs_in_camera(robot, camera, R_WE, p_WE)  # eq. (2-3) in the camera frame
reachable = within_stroke(robot, true.q)  # (n*n,) all six legs within the stroke
u_goal = st.legs_in_camera(robot, camera, goal.R[None], goal.p[None]).u_C  # desired directions (1, 6, 3)

# One calibration error: every ^cA_i moved by error_m in a random direction; exact u_i and q_i.
rng = np.random.default_rng(cfg.seed)
p_CA_hat = true.p_CA + error_m * st.perturbation_directions(rng, 1)
margins = st.condition_margins(true, true.u_C, p_CA_hat, true.q, u_goal)
stable = (margins["35"] > 0) & (margins["36"] > 0) & reachable
print(f"slice {n}x{n} at z = {goal.p[2]:.3f} m, ^cA error {1e3 * error_m:g} mm: conditions hold at "
      f"{stable.sum()} of {reachable.sum()} reachable poses ('+' holds, '-' fails, '.' out of stroke)")
for row in range(n - 1, -1, -1):  # y up
    k = slice(row * n, (row + 1) * n)
    print("   " + "".join("." if not r else "+" if s else "-" for r, s in zip(reachable[k], stable[k])))

# Robustness radius: worst case over n_sets random direction sets, at every reachable pose of the slice.
keep = np.flatnonzero(reachable)
true_kept = st.LegState(true.q[keep], true.u_C[keep], true.p_CA[keep])
radius, _, _ = st.robustness_radius(true_kept, true_kept.u_C, true_kept.q, np.broadcast_to(u_goal, true_kept.u_C.shape),
                                    st.perturbation_directions(rng, n_sets), radius_max=0.2, grid=11)
print(f"robustness radius over the slice ({n_sets} direction sets): {1e3 * radius:.1f} mm")
