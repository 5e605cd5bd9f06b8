"""The rotation-vector log map (models/so3.py rotvec_from_rotation), including its near-pi branch."""
import numpy as np
import pytest

from legvision.models.so3 import rotation_from_rotvec, rotvec_from_rotation


def _axes():
    rng = np.random.default_rng(3)
    axes = rng.normal(size=(8, 3))
    return np.concatenate([np.eye(3), [[1.0, 1.0, 0.0], [0.3, -0.2, 0.9]], axes]) 


@pytest.mark.parametrize("angle", [np.pi, np.pi - 1e-7, np.pi - 5e-7])  # the near-pi branch: pi - angle < 1e-6
def test_log_map_near_pi_gives_back_the_rotation(angle):
    for axis in _axes():
        n = axis / np.linalg.norm(axis)
        R = rotation_from_rotvec(angle * n)
        w = rotvec_from_rotation(R)
        assert abs(np.linalg.norm(w) - angle) < 1e-6
        np.testing.assert_allclose(rotation_from_rotvec(w), R, atol=1e-6)
        # At pi, w and -w are the same rotation; the axis found is +-n.
        assert abs(abs(w @ n) / np.linalg.norm(w) - 1.0) < 1e-9


def test_a_half_turn_about_a_known_axis():
    # R = 2 n n^T - I for a half turn about n (Rodrigues at pi).
    n = np.array([2.0, -1.0, 2.0]) / 3.0
    R = 2.0 * np.outer(n, n) - np.eye(3)
    w = rotvec_from_rotation(R)
    np.testing.assert_allclose(np.abs(w), np.pi * np.abs(n), atol=1e-12)


@pytest.mark.parametrize("angle", [1e-10, 0.3, 2.0, 3.1])  # the other branches
def test_log_map_round_trip_elsewhere(angle):
    for axis in _axes():
        w = angle * axis / np.linalg.norm(axis)
        np.testing.assert_allclose(rotvec_from_rotation(rotation_from_rotvec(w)), w, rtol=0, atol=1e-9)
