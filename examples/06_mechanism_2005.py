"""06 - The 2005 paper: calibrating the I4 mechanism by observing its legs (Renaud et al., Section V).

A camera whose pose is never learnt sees only the I4's legs. From the image lines of each leg
(eq. 1-3) and the actuator encoders, the four steps of Table I identify the parameters:
  1. each leg's joint centre A_j and direction from images with the actuator locked (eq. 4-6);
  2. the actuator offsets q0_j and the base half-width H (Section V-C);
  3. the leg lengths L_j (F1-F3, eq. 7-16);
  4. the platform geometry S, S' (eq. 20-22).
The simulated truth is Table II's identified column; the calibration starts from its a-priori one.

Run: .venv/bin/python examples/06_mechanism_2005.py
"""
import os

import numpy as np

from legvision.analysis.mechanism_experiment import run_i4
from legvision.models.config import load_config

quick = bool(os.environ.get("LEGVISION_EXAMPLE_QUICK"))
noise_deg = 0.0007  # edge noise: joint centres found to about 1 mm, as in the paper's experiment
cfg = load_config()
result = run_i4(np.deg2rad(noise_deg), cfg.seed, images_per_locked_actuator=3 if quick else 5,
                pose_set_size=8 if quick else 20)

print(f"I4, edge noise {noise_deg} deg: Table II (mm)   a priori   identified   truth")
for name, p in result["parameters"].items():
    print(f"  {name:8s}                          {1e3 * p['a_priori']:8.2f}   {1e3 * p['identified']:8.2f}   "
          f"{1e3 * p['truth']:8.2f}")
print(f"largest parameter error {result['max_parameter_error_mm']:.3f} mm; "
      f"joint centres (step 1) to {result['joint_centre_rms_mm']:.3f} mm RMS")
print(f"displacement gaps, model vs truth ({result['displacement_pairs']} pairs): std "
      f"{result['displacement_gap_std_mm_before']:.3f} mm before -> {result['displacement_gap_std_mm_after']:.3f} mm after")
