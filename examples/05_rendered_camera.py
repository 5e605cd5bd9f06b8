"""05 - A rendered camera image, the leg-edge tracker, and eq. (17) from real pixels.

PosedLegsScene poses the multibody hexapod and renders it with Drake's RenderEngineVtk (headless)
through the same RgbdSensor as diagrams.rendered_camera. LegEdgeTracking finds each leg's two
edges (Canny in a band around the prediction, robust line fit); we compare them with the exact
edges of eq. (15)-(16), turn them into leg directions (eq. 17) and save an annotated PNG.

Run: .venv/bin/python examples/05_rendered_camera.py [OUT_DIR]   (default results/examples)
"""
import sys
from pathlib import Path

import numpy as np

from legvision.models.pose import small_motion
from legvision.models.so3 import angle_between
from legvision.analysis.render_media import annotate_frame, write_png
from legvision.diagrams.posed_legs_scene import PosedLegsScene
from legvision.models.camera import observe_legs
from legvision.models.config import load_config
from legvision.models.lines import direction_from_edges
from legvision.models.leg_edge_tracking import LegEdgeTracking, TrackerSettings

out_dir = Path(sys.argv[1] if len(sys.argv) > 1 else "results/examples")
cfg = load_config()
robot, camera, X_WE = cfg.geometry, cfg.camera, cfg.goal_pose()

scene = PosedLegsScene(cfg)
rgba = scene.render(X_WE)  # (768, 1024, 4) uint8
print(f"rendered {rgba.shape[1]}x{rgba.shape[0]} image of the goal pose")

# The tracker predicts each edge from its last estimate: start it from a slightly different pose,
# as if the platform had moved during one camera period.
tracking = LegEdgeTracking(robot, camera, TrackerSettings(observed_length=scene.observed_length))
memory = tracking.start(small_motion(X_WE, np.random.default_rng(cfg.seed)))
memory, tracked = tracking.track(memory, rgba)

exact = observe_legs(robot, camera, X_WE)
up_C = camera.X_CW.rotate(np.array([0.0, 0.0, 1.0]))  # legs rise from A_i to B_i: the sign of eq. (17)
for i in range(6):
    if not tracked.valid[i]:
        print(f"leg {i}: lost")
        continue
    edge_err = np.rad2deg(angle_between(tracked.edges[i], exact.edges[i]))
    u = direction_from_edges(tracked.edges[i, 0], tracked.edges[i, 1], up_C)
    print(f"leg {i}: edge errors {edge_err[0]:.3f}, {edge_err[1]:.3f} deg -> direction error (eq. 17) "
          f"{np.rad2deg(angle_between(u, exact.u_C[i])):.3f} deg")

image = annotate_frame(rgba, cfg, tracked.edges, tracked.valid, scene.observed_length, "tracked leg edges")
print("wrote", write_png(out_dir / "05_rendered_camera.png", image))
