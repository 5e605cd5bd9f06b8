"""`DesiredLegDirections`: the leg directions u_di the camera would see at the goal pose (eq. 3, 20)."""
from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from legvision.models.camera import CameraModel
from legvision.models.hexapod import HexapodGeometry, inverse_kinematics
from legvision.models.pose import Pose


def desired_leg_directions(geometry: HexapodGeometry, camera: CameraModel, X_WE_goal: Pose) -> np.ndarray:
    """u_di in C at the goal: eq. (3) u_i = A_iB_i / q_i, rotated into the camera frame. (6, 3)."""
    _, u_W = inverse_kinematics(geometry, X_WE_goal)
    return camera.X_CW.rotate(u_W)


class DesiredLegDirections(LeafSystem):
    """Constant source of the desired leg directions u_di (the target of eq. 20), from a goal pose.

    Args:
        geometry, camera: the robot and the camera pose X_WC.
        X_WE_goal: the goal pose of the platform in the base frame.

    Output `desired_leg_directions` (18, u_di in C, leg-major). Noise-free: the goal is what a
    perfect camera would see with the robot at the goal ("teaching by showing").
    """

    def __init__(self, geometry: HexapodGeometry, camera: CameraModel, X_WE_goal: Pose):
        super().__init__()
        self.u_desired_C = desired_leg_directions(geometry, camera, X_WE_goal)
        flat = self.u_desired_C.reshape(18).copy()
        self.DeclareVectorOutputPort(
            "desired_leg_directions", 18, lambda context, output: output.SetFromVector(flat),
            prerequisites_of_calc={self.nothing_ticket()},
        )
