"""Camera locations of the 2005 method chosen by the Cramér–Rao bound of step 1's joint centres.

Usage: python examples/07_camera_locations.py [MECHANISM] [LOCATIONS] [SEEDS]   (default: delta 1 5)

For each choice (the mechanism's own locations, a-optimal, d-optimal, random among the same candidates) the
medians over the seeds of the true joint-centre error of step 1 (eq. 4), the largest parameter error after
steps 2-4 and the CRLB's joint-centre RMS of the chosen locations, at the default 0.0007 deg of edge noise:
what `legvision calibrate-mechanism --design-locations CRITERION --seed S` gives run by run.
"""
import os
import sys

import numpy as np

from legvision.analysis.mechanism_experiment import run
from legvision.analysis.mechanism_location_design import LocationDesign

mechanism = sys.argv[1] if len(sys.argv) > 1 else "delta"
locations = int(sys.argv[2]) if len(sys.argv) > 2 else 1
seeds = range(1 if os.environ.get("LEGVISION_EXAMPLE_QUICK") else int(sys.argv[3]) if len(sys.argv) > 3 else 5)
noise = np.deg2rad(0.0007)

print(f"{mechanism}, {locations} camera location(s), medians over seeds {seeds.start}-{seeds.stop - 1}, 0.0007 deg\n")
print("| locations | joint centres, true error (mm) | largest parameter error (mm) | CRLB joint-centre RMS (mm) |")
print("| --- | --- | --- | --- |")
results = {}
for criterion in (None, "a-optimal", "d-optimal", "random"):
    rows = []
    for seed in seeds:
        r = run(mechanism, noise, seed, locations, location_design=None if criterion is None else LocationDesign(criterion))
        d = r.get("location_design") or {}
        rows.append((r["joint_centre_error_rms_mm"], r["max_parameter_error_mm"],
                     d.get("predicted_joint_centre_rms_mm", np.nan), d.get("predicted_joint_centre_rms_mm_default_locations", np.nan)))
    results[criterion] = np.median(np.array(rows, float), axis=0)
results[None][2] = results["a-optimal"][3]  # the own locations' bound, computed by the design runs
for criterion, (centre, parameter, bound, _) in results.items():
    print(f"| {criterion or 'own'} | {centre:.3f} | {parameter:.2f} | {bound:.3f} |")
