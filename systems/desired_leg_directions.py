"""`DesiredLegDirections`: the leg directions u_di the camera would see at the goal pose (eq. 3, 20)."""
from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem, NumericParameterIndex

from legvision.models.camera import CameraModel
from legvision.models.hexapod import HexapodGeometry, inverse_kinematics
from legvision.models.pose import Pose


def desired_leg_directions(geometry: HexapodGeometry, camera: CameraModel, X_WE_goal: Pose) -> np.ndarray:
    """u_di in C at the goal: eq. (3) u_i = A_iB_i / q_i, rotated into the camera frame. (6, 3)."""
    _, u_W = inverse_kinematics(geometry, X_WE_goal)
    return camera.X_CW.rotate(u_W)


class DesiredLegDirections(LeafSystem):
    """Source of the desired leg directions u_di (the target of eq. 20): a numeric parameter, set from a goal pose.

    Args:
        geometry, camera: the robot and the camera pose X_WC.
        X_WE_goal: the default goal pose of the platform in the base frame (`set_goal` changes it per context).

    Output `desired_leg_directions` (18, u_di in C, leg-major). Noise-free: the goal is what a
    perfect camera would see with the robot at the goal ("teaching by showing").
    """

    def __init__(self, geometry: HexapodGeometry, camera: CameraModel, X_WE_goal: Pose):
        super().__init__()
        self._geometry, self._camera = geometry, camera
        self._index = self.DeclareNumericParameter(BasicVector(self.directions_at(X_WE_goal).reshape(18)))
        self.DeclareVectorOutputPort(
            "desired_leg_directions", 18,
            lambda context, output: output.SetFrom(context.get_numeric_parameter(self._index)),
            prerequisites_of_calc={self.numeric_parameter_ticket(NumericParameterIndex(self._index))},
        )

    def directions_at(self, X_WE_goal: Pose) -> np.ndarray:
        """u_di (6, 3) in C for the goal X_WE_goal."""
        return desired_leg_directions(self._geometry, self._camera, X_WE_goal)

    def set_goal(self, context, X_WE_goal: Pose) -> None:
        """Set this run's goal in `context` (this system's own context)."""
        context.get_mutable_numeric_parameter(self._index).SetFromVector(self.directions_at(X_WE_goal).reshape(18))

    def u_desired_C(self, context) -> np.ndarray:
        """The u_di (6, 3) of `context`."""
        return context.get_numeric_parameter(self._index).get_value().reshape(6, 3).copy()
