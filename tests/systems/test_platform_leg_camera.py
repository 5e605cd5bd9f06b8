"""`PlatformLegCamera` (systems/platform_leg_camera.py): the edges the camera on the platform sees, in its frame C'
(eq. 15-16: each edge normal orthogonal to the leg direction), and its noise argument checked."""
import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from legvision.models.eye_in_hand import platform_camera_model, platform_camera_pose
from legvision.models.errors import ConfigError
from legvision.models.hexapod import inverse_kinematics
from legvision.systems.platform_leg_camera import PlatformLegCamera


def _camera(cfg, noise_deg):
    X_EC = platform_camera_pose([0.0, 0.0, 0.25])
    home = platform_camera_model(cfg.camera, 220.0, cfg.geometry.home_pose() @ X_EC)
    return PlatformLegCamera(cfg.geometry, home, X_EC, noise_deg, 50.0, 0, 1), X_EC


def test_edges_are_orthogonal_to_the_leg_directions_in_the_platform_camera_frame(cfg):
    camera, X_EC = _camera(cfg, 0.0)
    X_WE = cfg.goal_pose()
    context = camera.CreateDefaultContext()
    camera.GetInputPort("body_poses").FixValue(context, [RigidTransform(), X_WE.to_drake()])
    Simulator(camera, context).Initialize()  # the first sample, at t = 0
    edges = camera.GetOutputPort("leg_edges").Eval(context).reshape(6, 2, 3)
    visible = camera.GetOutputPort("leg_visibility").Eval(context) > 0.5
    assert visible.sum() >= 3
    u_C = (X_WE @ X_EC).inverse().rotate(inverse_kinematics(cfg.geometry, X_WE)[1])  # u_i in C'
    np.testing.assert_allclose(np.einsum("lkj,lj->lk", edges[visible], u_C[visible]), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(edges[visible], axis=-1), 1.0)
    np.testing.assert_array_equal(edges[~visible], 0.0)


@pytest.mark.parametrize("noise_deg", [-0.1, float("nan"), float("inf")])
def test_a_negative_or_non_finite_noise_is_refused(cfg, noise_deg):
    with pytest.raises(ConfigError, match="non-negative angle"):
        _camera(cfg, noise_deg)
