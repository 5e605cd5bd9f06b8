"""Kabsch with the fewest points: three non-collinear points give the exact pose; two, or collinear ones, are refused."""
import numpy as np
import pytest

from legvision.models.errors import KinematicsError
from legvision.models.pose import Pose
from legvision.models.pose_from_legs import fit_rigid_transform
from legvision.models.so3 import rotation_from_rotvec


def test_three_points_give_the_exact_pose_and_fewer_or_collinear_ones_are_refused():
    X = Pose(rotation_from_rotvec([0.4, -0.3, 1.2]), np.array([0.1, -0.2, 0.7]))
    p_E = np.array([[0.2, 0.0, 0.0], [0.0, 0.15, 0.0], [-0.1, -0.1, 0.05]])
    fit = fit_rigid_transform(p_E, X.apply(p_E))
    np.testing.assert_allclose(fit.R, X.R, atol=1e-12)
    np.testing.assert_allclose(fit.p, X.p, atol=1e-12)
    with pytest.raises(KinematicsError, match="at least three points, got 2"):
        fit_rigid_transform(p_E[:2], X.apply(p_E[:2]))
    line = np.outer([0.0, 1.0, 2.5], [0.1, 0.2, 0.3])
    with pytest.raises(KinematicsError, match="collinear"):
        fit_rigid_transform(line, X.apply(line))
