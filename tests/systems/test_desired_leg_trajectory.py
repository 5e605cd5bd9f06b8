"""`DesiredLegTrajectory` (systems/desired_leg_trajectory.py): u_di(t) of eq. (3) along a timed path, the goal's
directions after its end, computed here from the inverse kinematics of the goal pose (eq. 2-3)."""
import numpy as np
import pytest

from legvision.models.errors import ConfigError
from legvision.models.hexapod import inverse_kinematics
from legvision.models.leg_path import PosePath
from legvision.models.pose import pose_between
from legvision.systems.desired_leg_trajectory import DesiredLegTrajectory


def _directions_C(cfg, X_WE):
    return cfg.camera.X_CW.rotate(inverse_kinematics(cfg.geometry, X_WE)[1])


def test_goal_directions_are_those_of_the_path_end_and_held_after_it(cfg):
    start, goal = cfg.geometry.home_pose(), cfg.goal_pose()
    path = PosePath((start, pose_between(start, goal, 0.5), goal), (0.0, 1.0, 2.0))
    system = DesiredLegTrajectory(cfg.geometry, cfg.camera, path)
    u_goal = _directions_C(cfg, goal)
    np.testing.assert_allclose(system.u_desired_C(), u_goal, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(system.u_desired_C(), axis=1), 1.0)
    context = system.CreateDefaultContext()
    for t, pose in ((0.0, start), (1.0, path.poses[1]), (2.5, goal)):
        context.SetTime(t)
        u = system.GetOutputPort("desired_leg_directions").Eval(context).reshape(6, 3)
        np.testing.assert_allclose(u, _directions_C(cfg, pose), atol=1e-12)
    np.testing.assert_array_equal(system.GetOutputPort("desired_leg_direction_rates").Eval(context), 0.0)
    system.set_goal(context, goal)
    with pytest.raises(ConfigError, match="another goal"):
        system.set_goal(context, path.poses[1])
