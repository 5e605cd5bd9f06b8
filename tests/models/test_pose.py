"""Pose algebra (Drake's composition rules, checked against Drake) and the random and interpolated poses."""
import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

from legvision.models.pose import Pose, pose_between, small_motion
from legvision.models.so3 import rotation_angle_between, rotation_from_rotvec


def _random_pose(rng):
    return Pose(rotation_from_rotvec(rng.normal(size=3)), rng.normal(size=3))


def test_composition_inverse_and_apply_agree_with_drake(rng):
    a, b = _random_pose(rng), _random_pose(rng)
    Xa, Xb = a.to_drake(), b.to_drake()
    np.testing.assert_allclose((a @ b).to_drake().GetAsMatrix4(), (Xa @ Xb).GetAsMatrix4(), atol=1e-12)
    np.testing.assert_allclose(a.inverse().to_drake().GetAsMatrix4(), Xa.inverse().GetAsMatrix4(), atol=1e-12)
    points = rng.normal(size=(5, 3))
    np.testing.assert_allclose(a.apply(points), (Xa.GetAsMatrix34() @ np.c_[points, np.ones(5)].T).T, atol=1e-12)
    np.testing.assert_allclose(a.rotate(points), points @ Xa.rotation().matrix().T, atol=1e-12)
    back = Pose.from_drake(RigidTransform(RollPitchYaw(0.1, -0.2, 0.3), [1.0, 2.0, 3.0]))
    np.testing.assert_allclose(back.p, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(back.R, RollPitchYaw(0.1, -0.2, 0.3).ToRotationMatrix().matrix(), atol=1e-15)


def test_spatial_twist_moves_points_with_v_plus_omega_cross_p(rng):
    X = _random_pose(rng)
    omega, v, dt = rng.normal(size=3), rng.normal(size=3), 1e-6
    moved = X.moved_by_spatial_twist(omega, v, dt)
    p_B = rng.normal(size=3)
    before, after = X.apply(p_B), moved.apply(p_B)
    np.testing.assert_allclose((after - before) / dt, v + np.cross(omega, before), rtol=1e-5, atol=1e-5)
    pure = X.moved_by_spatial_twist(np.zeros(3), v, 0.5)  # no rotation: an exact translation
    np.testing.assert_allclose(pure.p, X.p + 0.5 * v, atol=1e-15)
    np.testing.assert_array_equal(pure.R, X.R)


def test_small_motion_stays_within_its_bounds_and_fills_them(rng):
    X = _random_pose(rng)
    shifts, angles = [], []
    for _ in range(300):
        Y = small_motion(X, rng)  # default: one camera period, at most 3 mm and 0.3 deg
        shifts.append(np.linalg.norm(Y.p - X.p))
        angles.append(np.rad2deg(rotation_angle_between(Y.R, X.R)))
    assert max(shifts) <= 0.003 + 1e-15 and max(angles) <= 0.3 + 1e-12
    assert max(shifts) > 0.0029 and max(angles) > 0.29  # uniform magnitudes: the bound is approached
    Y = small_motion(X, rng, shift=0.0, angle_deg=2.0)
    np.testing.assert_allclose(Y.p, X.p, atol=0)


@pytest.mark.parametrize("fraction", [0.0, 0.25, 1.0])
def test_pose_between_starts_and_ends_at_its_poses_and_moves_uniformly(rng, fraction):
    a, b = _random_pose(rng), Pose(rotation_from_rotvec([0.3, -0.2, 0.1]), rng.normal(size=3))
    b = Pose(a.R @ b.R, b.p)
    X = pose_between(a, b, fraction)
    np.testing.assert_allclose(X.p, (1 - fraction) * a.p + fraction * b.p, atol=1e-15)
    total = rotation_angle_between(a.R, b.R)
    assert rotation_angle_between(a.R, X.R) == pytest.approx(fraction * total, abs=1e-12)
    assert rotation_angle_between(X.R, b.R) == pytest.approx((1 - fraction) * total, abs=1e-12)
