"""`DesiredLegTrajectory`: the moving target u_di(t) and its rate du_di/dt along a timed platform path (eq. 3, 20)."""
from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from legvision.models.camera import CameraModel
from legvision.models.errors import ConfigError
from legvision.models.hexapod import HexapodGeometry
from legvision.models.leg_path import PosePath, desired_directions_and_rates
from legvision.models.pose import Pose


class DesiredLegTrajectory(LeafSystem):
    """Source of u_di(t) and du_di/dt in C along `path` (models.leg_path.PosePath), read at the context's time.

    Outputs `desired_leg_directions` (18) and `desired_leg_direction_rates` (18), leg-major; after the path's
    last time the goal's directions and zero rates. The path is built in (the diagram's structure): `set_goal`
    only accepts its own goal, so that the same calls as for DesiredLegDirections work.
    """

    def __init__(self, geometry: HexapodGeometry, camera: CameraModel, path: PosePath):
        super().__init__()
        self._geometry, self._camera, self.path = geometry, camera, path
        self._goal_directions = self._at(path.duration)[0]
        ticket = {self.time_ticket()}
        self.DeclareVectorOutputPort("desired_leg_directions", 18,
                                     lambda context, out: out.SetFromVector(self._at(context.get_time())[0].reshape(18)),
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("desired_leg_direction_rates", 18,
                                     lambda context, out: out.SetFromVector(self._at(context.get_time())[1].reshape(18)),
                                     prerequisites_of_calc=ticket)

    def set_goal(self, context, X_WE_goal: Pose) -> None:
        """Accept the path's own goal; any other goal needs another path (another diagram)."""
        goal = self.path.poses[-1]
        if not (np.allclose(X_WE_goal.R, goal.R, atol=1e-12) and np.allclose(X_WE_goal.p, goal.p, atol=1e-12)):
            raise ConfigError("this diagram's desired-direction path ends at another goal; build one for this goal")

    def u_desired_C(self, context=None) -> np.ndarray:
        """The goal's u_di (6, 3)."""
        return self._goal_directions.copy()

    def _at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        return desired_directions_and_rates(self._geometry, self._camera, *self.path.state(t))
