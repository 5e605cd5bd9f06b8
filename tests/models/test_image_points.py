"""The point interaction matrix against finite differences of the projection."""
import numpy as np

from legvision.models.image_points import normalized_points, point_interaction
from legvision.models.so3 import rotation_from_rotvec


def test_point_interaction_matches_finite_differences(cfg, rng):
    p_C = rng.normal(size=(5, 3)) * [0.1, 0.1, 0.05] + [0.0, 0.0, 1.0]
    twist = np.r_[0.05 * rng.normal(size=3), 0.3 * rng.normal(size=3)]
    v_o, omega = twist[:3], twist[3:]  # the points move with v_o + omega x P (a platform twist in C)
    h = 1e-6

    def s(t):
        P = p_C @ rotation_from_rotvec(t * omega).T + t * v_o
        return P[:, :2] / P[:, 2:3]

    s_dot = (s(h) - s(-h)) / (2 * h)
    L = point_interaction(s(0.0), p_C[:, 2])
    np.testing.assert_allclose(L @ -twist, s_dot.reshape(-1), atol=1e-7)  # as the camera twist -twist would


def test_normalized_points_invert_the_projection(cfg):
    p_C = np.array([[0.1, -0.05, 1.2], [-0.2, 0.1, 0.9]])
    np.testing.assert_allclose(normalized_points(cfg.camera.project(p_C), cfg.camera.K), p_C[:, :2] / p_C[:, 2:3], atol=1e-12)
