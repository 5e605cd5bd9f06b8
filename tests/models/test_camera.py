import numpy as np

from legvision.models.camera import MIN_AXIS_DISTANCE_FACTOR, CameraModel, look_at, observe_legs, segments_visible
from legvision.models.lines import plucker_from_point_direction


def test_default_camera_pose_and_intrinsics(cfg):
    cam = cfg.camera
    assert (cam.width, cam.height, cam.fx, cam.fy) == (1024, 768, 1024.0, 1024.0)
    assert np.allclose([cam.cx, cam.cy], [511.5, 383.5])
    assert np.allclose(cam.X_WC.p, [1.0, 0.0, 0.35])
    # The optical axis passes through the target; image rows (camera x) are horizontal.
    z = cam.X_WC.R[:, 2]
    to_target = np.array([0, 0, 0.2]) - cam.X_WC.p
    assert np.allclose(np.cross(z, to_target), 0.0, atol=1e-12) and z @ to_target > 0
    assert abs(cam.X_WC.R[2, 0]) < 1e-12
    assert np.allclose(cam.X_WC.R.T @ cam.X_WC.R, np.eye(3))
    assert np.linalg.det(cam.X_WC.R) > 0


def test_pixel_line_round_trip_and_incidence(cfg, rng):
    cam = cfg.camera
    for _ in range(10):
        p_C = rng.normal(size=3) * 0.1 + [0, 0, 1.0]
        u_C = rng.normal(size=3)
        _, h_dir, _ = plucker_from_point_direction(p_C, u_C)
        l = cam.line_to_pixels(h_dir)
        assert np.isclose(np.linalg.norm(l[:2]), 1.0)
        assert np.allclose(cam.line_from_pixels(l), h_dir)
        for t in (0.0, 0.1):
            px = cam.project(p_C + t * u_C / np.linalg.norm(u_C))
            assert abs(l[0] * px[0] + l[1] * px[1] + l[2]) < 1e-9  # pixel distance to the line


def test_all_legs_visible_from_the_default_camera(cfg):
    obs = observe_legs(cfg.geometry, cfg.camera, cfg.geometry.home_pose())
    assert obs.visible.all()
    assert np.all(np.isfinite(obs.edges))


def test_camera_that_looks_away_sees_nothing(cfg):
    cam = cfg.camera
    away = CameraModel(cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy, look_at([1.0, 0, 0.35], [2.0, 0, 0.35]))
    obs = observe_legs(cfg.geometry, away, cfg.geometry.home_pose())
    assert not obs.visible.any() and np.all(obs.edges == 0.0)


def test_leg_axis_through_the_optical_centre_is_not_visible(cfg):
    g = cfg.geometry
    X = g.home_pose()
    A = g.p_WA[0]
    u = X.apply(g.p_EB[0]) - A
    u /= np.linalg.norm(u)
    # Camera on the extension of leg 0's axis, below A, looking up along it at the platform.
    position = A - 0.3 * u
    cam = CameraModel(1024, 768, 300.0, 300.0, 511.5, 383.5, look_at(position, A + 0.5 * u + [1e-3, 0, 0]))
    obs = observe_legs(g, cam, X)
    assert not obs.visible[0]
    assert np.all(obs.edges[0] == 0.0)


def test_segments_visible_threshold_on_the_axis_distance_and_the_image(cfg):
    """A segment along the optical axis offset by h has axis distance h: measured iff h > 1.5 R, ends in the image."""
    cam, R = cfg.camera, 0.02
    limit = MIN_AXIS_DISTANCE_FACTOR * R
    h = np.array([0.99 * limit, 1.01 * limit, 0.2, 0.2, 0.2])
    start = np.stack([h, np.zeros(5), np.full(5, 0.5)], axis=1)
    end = start + [0.0, 0.0, 0.5]
    start[3, 2] = -0.1  # one end behind the camera
    end[4, 0] = 2.0  # one end far outside the image
    np.testing.assert_array_equal(segments_visible(cam, start, end, R), [False, True, True, False, False])
    # The direction of travel along the segment does not matter.
    np.testing.assert_array_equal(segments_visible(cam, end, start, R), segments_visible(cam, start, end, R))
