import numpy as np
import pytest

from legvision.models.errors import KinematicsError
from legvision.models.hexapod import (
    forward_kinematics,
    inverse_jacobian_about,
    inverse_kinematics,
    inverse_kinematics_batch,
    leg_lengths,
    table_de_stewart,
)
from tests.models.helpers import random_reachable_poses


def test_home_pose_matches_the_corrected_geometry():
    g = table_de_stewart()
    X = g.home_pose()
    assert X.p[2] == pytest.approx(0.2756, abs=5e-5)
    assert np.allclose(leg_lengths(g, X), 0.345, atol=1e-12)
    q, u = inverse_kinematics(g, X)
    D = inverse_jacobian_about(u, X.apply(g.p_EB), X.p)
    assert np.linalg.cond(D) == pytest.approx(7.3, abs=0.1)


def test_attachment_points_lie_on_their_circles_with_the_stated_angles():
    g = table_de_stewart()
    assert np.allclose(np.linalg.norm(g.p_WA, axis=1), 0.270)
    assert np.allclose(np.linalg.norm(g.p_EB, axis=1), 0.195)
    a = np.rad2deg(np.arctan2(g.p_WA[:, 1], g.p_WA[:, 0])) % 360
    assert np.allclose(a, [4.25, 355.75, 124.25, 115.75, 244.25, 235.75])
    b = np.rad2deg(np.arctan2(g.p_EB[:, 1], g.p_EB[:, 0])) % 360
    assert np.allclose(b, [60 - 5.885, 300 + 5.885, 180 - 5.885, 60 + 5.885, 300 - 5.885, 180 + 5.885])


def test_forward_kinematics_inverts_inverse_kinematics(rng):
    g = table_de_stewart()
    for X in random_reachable_poses(g, rng, 25):
        q = leg_lengths(g, X)
        fk = forward_kinematics(g, q)
        assert fk.residual < 1e-12
        assert np.max(np.abs(fk.X_WE.p - X.p)) < 1e-9
        assert np.max(np.abs(fk.X_WE.R - X.R)) < 1e-9
        assert fk.iterations >= 1


def test_forward_kinematics_refuses_out_of_stroke_and_impossible_leg_vectors():
    g = table_de_stewart()
    with pytest.raises(KinematicsError, match="outside the stroke"):
        forward_kinematics(g, [0.3, 0.4, 0.4, 0.4, 0.4, 0.4])
    # Legs 0 and 1 of the first pair 10 m apart in length: no platform can be assembled.
    with pytest.raises(KinematicsError, match="did not converge"):
        forward_kinematics(g, [0.05, 3.0, 0.4, 0.4, 0.4, 0.4], check_stroke=False, max_iterations=60)


def test_batch_inverse_kinematics_agrees_with_single(rng):
    g = table_de_stewart()
    poses = random_reachable_poses(g, rng, 5)
    q, u, p_WB = inverse_kinematics_batch(g, np.stack([X.R for X in poses]), np.stack([X.p for X in poses]))
    for k, X in enumerate(poses):
        qk, uk = inverse_kinematics(g, X)
        assert np.allclose(q[k], qk) and np.allclose(u[k], uk)
        assert np.allclose(p_WB[k], X.apply(g.p_EB))


def test_platform_inverse_jacobian_is_the_derivative_of_leg_lengths(rng):
    """Eq. (5): q_dot = D (v_C, omega) for a platform twist about its centre C."""
    g = table_de_stewart()
    X = random_reachable_poses(g, rng, 1)[0]
    _, u = inverse_kinematics(g, X)
    D = inverse_jacobian_about(u, X.apply(g.p_EB), X.p)
    eps = 1e-6
    for k in range(6):
        t = np.zeros(6)
        t[k] = 1.0
        v, w = t[:3], t[3:]
        # Spatial velocity of the point at W's origin is v_C - omega x p_WC.
        v_O = v - np.cross(w, X.p)
        qp = leg_lengths(g, X.moved_by_spatial_twist(w, v_O, eps))
        qm = leg_lengths(g, X.moved_by_spatial_twist(w, v_O, -eps))
        assert np.allclose((qp - qm) / (2 * eps), D[:, k], atol=1e-7)
