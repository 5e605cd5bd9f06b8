"""A run's goal set in its own context: the output and `u_desired_C` are the directions seen at that goal."""
import numpy as np

from legvision.models.camera import observe_legs
from legvision.systems.desired_leg_directions import DesiredLegDirections
from tests.systems.conftest import near_goal_pose


def test_set_goal_changes_this_context_only(cfg):
    source = DesiredLegDirections(cfg.geometry, cfg.camera, cfg.goal_pose())
    default, moved = source.CreateDefaultContext(), source.CreateDefaultContext()
    other = near_goal_pose(cfg, 0.5)
    source.set_goal(moved, other)
    np.testing.assert_allclose(source.u_desired_C(moved), observe_legs(cfg.geometry, cfg.camera, other).u_C, atol=1e-12)
    np.testing.assert_allclose(source.GetOutputPort("desired_leg_directions").Eval(moved).reshape(6, 3),
                               source.u_desired_C(moved), atol=0)
    np.testing.assert_allclose(source.u_desired_C(default), observe_legs(cfg.geometry, cfg.camera, cfg.goal_pose()).u_C,
                               atol=1e-12)
