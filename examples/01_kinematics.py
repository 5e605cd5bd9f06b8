"""01 - The robot, its inverse and forward kinematics, and what the camera sees of a leg.

The DeltaLab "Table de Stewart" of Section VI (2006 paper). Inverse kinematics is eq. (2)-(3);
forward kinematics a damped Newton on eq. (2). Each leg is a cylinder whose two image edges
(eq. 15-16) give its direction in the camera frame in closed form: the vanishing point, eq. (17).

Run: .venv/bin/python examples/01_kinematics.py
"""
import numpy as np

from legvision.models.camera import observe_legs
from legvision.models.config import load_config
from legvision.models.hexapod import forward_kinematics, inverse_kinematics
from legvision.models.lines import direction_from_edges
from legvision.models.so3 import rotation_angle_between

cfg = load_config()  # models/default_config.toml; load_config("my.toml") for your own
robot, camera = cfg.geometry, cfg.camera
print(f"stroke [{robot.stroke_min}, {robot.stroke_max}] m, leg radius {robot.leg_radius} m")

# Inverse kinematics (eq. 2-3): leg lengths q_i and unit directions u_i (base frame W) of a pose X_WE.
goal = cfg.goal_pose()  # Section VI-B: 10 cm up and 15 deg about the platform's x axis
q, u_W = inverse_kinematics(robot, goal)
print("goal leg lengths q (m):", np.round(q, 4))

# Forward kinematics: back from the six lengths to the pose (from the home pose as seed).
fk = forward_kinematics(robot, q)
print(f"FK: {fk.iterations} Newton iterations, position error {np.linalg.norm(fk.X_WE.p - goal.p):.1e} m, "
      f"orientation error {np.rad2deg(rotation_angle_between(fk.X_WE.R, goal.R)):.1e} deg")

# The camera sees two edges per leg: unit normals h^e1, h^e2 of their interpretation planes (eq. 15-16).
seen = observe_legs(robot, camera, goal)
print("visible legs:", np.flatnonzero(seen.visible).tolist())
e1, e2 = seen.edges[:, 0], seen.edges[:, 1]

# Eq. (17): u_i = h^e1 x h^e2 / ||...||, the sign fixed by the base's up axis seen in C (legs go up).
up_C = camera.X_CW.rotate(np.array([0.0, 0.0, 1.0]))
u_C = direction_from_edges(e1, e2, sign_reference=up_C)
error_deg = np.rad2deg(np.arccos(np.clip(np.sum(u_C * seen.u_C, axis=1), -1, 1)))
print(f"eq. (17) direction error, worst leg: {error_deg.max():.1e} deg (arccos round-off)")
print("same directions as IK rotated into C:", np.allclose(u_C, camera.X_CW.rotate(u_W), atol=1e-12))
