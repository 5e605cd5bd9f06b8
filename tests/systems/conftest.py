import numpy as np
import pytest

from models.config import load_config


@pytest.fixture(scope="session")
def cfg():
    return load_config(None)


def near_goal_pose(cfg, fraction=0.9):
    """A pose on the way from home to the default goal (position and rotation interpolated)."""
    from models.pose import Pose
    from models.so3 import rotation_from_rotvec, rotvec_from_rotation

    home, goal = cfg.geometry.home_pose(), cfg.goal_pose()
    w = rotvec_from_rotation(home.R.T @ goal.R)
    return Pose(home.R @ rotation_from_rotvec(fraction * w), home.p + fraction * (goal.p - home.p))


def set_vector_inputs(system, context, **values):
    for name, value in values.items():
        system.GetInputPort(name).FixValue(context, np.asarray(value, dtype=float).reshape(-1))
