"""PnP with the fewest points it is given (MIN_TARGET_POINTS = 4, docs: "PnP needs at least 4 target points"): four
points are accepted and give the pose from exact pixels, three are refused before OpenCV sees them."""
import numpy as np
import pytest

from legvision.models.errors import ConfigError, KinematicsError
from legvision.models.target import MIN_TARGET_POINTS, observe_target, target_points, target_pose


def test_four_target_points_are_enough_and_three_are_not(cfg):
    assert MIN_TARGET_POINTS == 4
    four = target_points(cfg.target.points)[:4]
    assert target_points(four.ravel()).shape == (4, 3)
    with pytest.raises(ConfigError, match="at least 4 target points, got 3"):
        target_points(four[:3].ravel())
    X_WE = cfg.goal_pose()
    pixels, visible = observe_target(cfg.camera, X_WE, four)
    assert visible.all()
    X_CE = target_pose(pixels, four, cfg.camera)
    truth = cfg.camera.X_CW @ X_WE
    np.testing.assert_allclose(X_CE.R, truth.R, atol=1e-8)
    np.testing.assert_allclose(X_CE.p, truth.p, atol=1e-8)
    with pytest.raises(KinematicsError, match="PnP needs at least 4 points, got 3"):
        target_pose(pixels[:3], four[:3], cfg.camera)
