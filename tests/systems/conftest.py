import numpy as np
import pytest

from legvision.models.config import load_config


@pytest.fixture(scope="session")
def cfg():
    return load_config(None)


def near_goal_pose(cfg, fraction=0.9):
    """A pose on the way from home to the default goal (position and rotation interpolated)."""
    from legvision.models.pose import pose_between

    return pose_between(cfg.geometry.home_pose(), cfg.goal_pose(), fraction)


def set_vector_inputs(system, context, **values):
    for name, value in values.items():
        system.GetInputPort(name).FixValue(context, np.asarray(value, dtype=float).reshape(-1))
