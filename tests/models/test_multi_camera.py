"""The fused leg direction of several cameras (models/multi_camera.py)."""
import numpy as np
import pytest

from legvision.models.camera import CameraModel, look_at, observe_legs
from legvision.models.hexapod import table_de_stewart
from legvision.models.lines import direction_from_edges
from legvision.models.multi_camera import edges_in_reference, fresh_cameras, fuse_leg_directions
from legvision.models.so3 import rotation_from_rotvec
from tests.models.helpers import random_reachable_poses

UP_W = np.array([0.0, 0.0, 1.0])


def _camera(position):
    return CameraModel(1024, 768, 1024.0, 1024.0, 511.5, 383.5, look_at(position, (0.0, 0.0, 0.2)))


@pytest.fixture(scope="module")
def rig():
    """The default camera and one 90 deg around the robot."""
    return table_de_stewart(), [_camera((1.0, 0.0, 0.35)), _camera((0.0, 1.0, 0.35))]


def _observe(geometry, cameras, X_WE):
    obs = [observe_legs(geometry, c, X_WE) for c in cameras]
    R_C0Ck = np.stack([cameras[0].X_CW.R @ c.X_WC.R for c in cameras])
    edges = edges_in_reference(np.stack([np.nan_to_num(o.edges) for o in obs]), R_C0Ck)
    return obs, edges, np.stack([o.visible for o in obs])


def test_two_cameras_give_the_exact_direction_without_noise(rig):
    geometry, cameras = rig
    up_C0 = cameras[0].X_CW.rotate(UP_W)
    for X_WE in random_reachable_poses(geometry, np.random.default_rng(3), 4):
        obs, edges, seen = _observe(geometry, cameras, X_WE)
        assert seen.all()
        u, valid, _ = fuse_leg_directions(edges, seen, up_C0)
        assert valid.all()
        np.testing.assert_allclose(u, obs[0].u_C, atol=1e-12)
        # The second camera's own edges, alone, give the same direction in C0.
        alone = seen.copy()
        alone[0] = False
        np.testing.assert_allclose(fuse_leg_directions(edges, alone, up_C0)[0], obs[0].u_C, atol=1e-12)


def test_the_two_edge_case_is_eq_17():
    rng = np.random.default_rng(0)
    e = rng.normal(size=(1, 6, 2, 3))
    e /= np.linalg.norm(e, axis=-1, keepdims=True)
    up = rng.normal(size=3)
    weights = rng.uniform(0.1, 10.0, size=(1, 6, 2))  # any weights: the two planes meet in one line
    u, valid, _ = fuse_leg_directions(e, np.ones((1, 6), bool), up, weights)
    np.testing.assert_allclose(u, direction_from_edges(e[0, :, 0], e[0, :, 1], up), atol=1e-12)
    assert valid.all() and np.all(u @ up > 0)


def test_a_leg_is_valid_when_one_camera_sees_it():
    rng = np.random.default_rng(1)
    e = rng.normal(size=(2, 6, 2, 3))
    seen = np.array([[True, False, True, False, True, True], [False, False, True, True, True, False]])
    u, valid, cov = fuse_leg_directions(e, seen, np.array([0.0, 0.0, 1.0]))
    np.testing.assert_array_equal(valid, [True, False, True, True, True, True])
    assert np.all(u[1] == 0) and np.all(cov[1] == 0)
    # Hidden entries do not count, whatever they hold.
    e2 = e.copy()
    e2[~seen] = 1e3
    np.testing.assert_array_equal(fuse_leg_directions(e2, seen, np.array([0.0, 0.0, 1.0]))[0], u)


def test_covariance_matches_monte_carlo_and_the_second_camera_shrinks_it(rig):
    """Edges rotated by small Gaussian tangent noise of sigma: the spread of u is the predicted covariance."""
    geometry, cameras = rig
    up_C0 = cameras[0].X_CW.rotate(UP_W)
    obs, edges, seen = _observe(geometry, cameras, geometry.home_pose())
    sigma = np.deg2rad(0.02)
    weights = np.full((2, 6, 2), 1.0 / sigma**2)
    rng = np.random.default_rng(5)
    draws = {1: [], 2: []}
    for _ in range(1500):
        noisy = np.einsum("kleab,kleb->klea", rotation_from_rotvec(rng.normal(scale=sigma, size=(2, 6, 2, 3))), edges)
        for k in (1, 2):
            draws[k].append(fuse_leg_directions(noisy[:k], seen[:k], up_C0, weights[:k])[0] - obs[0].u_C)
    for k in (1, 2):
        _, _, cov = fuse_leg_directions(edges[:k], seen[:k], up_C0, weights[:k])
        d = np.array(draws[k])  # (n, 6, 3)
        # Rotating a unit vector by N(0, sigma^2 I) rotvecs gives tangent variance sigma^2 per direction (as weighted).
        predicted = np.trace(cov, axis1=1, axis2=2)
        measured = np.mean(np.sum(d**2, axis=2), axis=0)
        np.testing.assert_allclose(measured, predicted, rtol=0.12)
        draws[k] = predicted
    assert np.all(draws[2] < 0.2 * draws[1])  # the depth tilt one camera hardly sees, the other sees in its image


def test_fresh_cameras_drop_a_stale_sample():
    times = np.array([0.98, 0.90, -np.inf])
    np.testing.assert_array_equal(fresh_cameras(times, 1.0, np.array([0.05, 0.05, 0.05])), [True, False, False])
    np.testing.assert_array_equal(fresh_cameras(times, 1.0, np.array([0.05, 0.1, 0.05])), [True, True, False])
