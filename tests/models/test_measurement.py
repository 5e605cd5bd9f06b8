"""The camera's per-sample measurement (models.measurement.LegEdgeMeasurement, models.noise.NoiseStream) against
measure_leg_edges on one Generator: the per-sample path must give the shared function's numbers."""
import dataclasses

import numpy as np

from legvision.models.measurement import LegEdgeMeasurement, measure_leg_edges
from legvision.models.noise import NoiseStream, noise_draws, perturb_unit_vectors, rotate_by_draws
from legvision.models.pose import Pose, pose_between
from legvision.models.so3 import rotation_from_rotvec, unit


def random_poses(cfg, rng, n):
    home, goal = cfg.geometry.home_pose(), cfg.goal_pose()
    for _ in range(n):
        X = pose_between(home, goal, rng.uniform(-0.5, 1.5))
        yield Pose(rotation_from_rotvec(rng.normal(size=3) * 0.15) @ X.R, X.p + rng.normal(size=3) * 0.03)


def test_noise_stream_gives_the_draws_of_one_generator_in_order():
    stream, rng = NoiseStream(5), np.random.default_rng(5)
    for k in range(NoiseStream.BLOCK + 3):  # across a block boundary
        axes, uniforms = noise_draws(rng, 12)
        got = stream.draws(k)
        assert np.array_equal(got[0], axes) and np.array_equal(got[1], uniforms)
    # random_rotvecs draws the same numbers: uniform(0, a) is a * random()
    again = np.random.default_rng(5)
    axes, uniforms = stream.draws(0)
    angle = again.normal(size=(12, 3)) is not None and again.uniform(0.0, 0.3, size=12)
    assert np.array_equal(angle, 0.3 * uniforms)


def test_rotate_by_draws_is_perturb_unit_vectors_with_the_same_draws(rng):
    v = unit(rng.normal(size=(500, 3)))
    for amplitude in (np.deg2rad(0.05), 0.3, 2.5):
        seed = int(rng.integers(1 << 30))
        axes, uniforms = noise_draws(np.random.default_rng(seed), len(v))
        want = perturb_unit_vectors(v, amplitude, np.random.default_rng(seed))
        np.testing.assert_allclose(rotate_by_draws(v, amplitude, axes, uniforms), want, rtol=0, atol=1e-15)
    assert np.array_equal(rotate_by_draws(v, 0.1, axes, np.zeros(len(v))), v)  # zero angle: unchanged


def test_exact_edges_are_those_of_measure_leg_edges_bit_for_bit(cfg, rng):
    narrow = dataclasses.replace(cfg.camera, width=500, cx=249.5)  # some legs leave the image
    for camera in (cfg.camera, narrow):
        m, seen = LegEdgeMeasurement(cfg.geometry, camera), []
        for X in random_poses(cfg, rng, 300):
            edges, visible = m.measure(X.R, X.p, 0.0)
            want = measure_leg_edges(cfg.geometry, camera, X, 0.0, None)
            assert np.array_equal(visible, want.visible) and np.array_equal(edges, want.edges)
            seen.append(visible.sum())
    assert min(seen) < 6 and max(seen) == 6


def test_noisy_edges_follow_the_stream_as_measure_leg_edges_follows_its_generator(cfg, rng):
    occluding = dataclasses.replace(cfg.camera, model_occlusions=True)
    amplitude = np.deg2rad(0.1)
    for camera in (cfg.camera, occluding):
        m, stream, generator = LegEdgeMeasurement(cfg.geometry, camera), NoiseStream(9), np.random.default_rng(9)
        for k, X in enumerate(random_poses(cfg, rng, 80)):
            edges, visible = m.measure(X.R, X.p, amplitude, stream.draws(k))
            want = measure_leg_edges(cfg.geometry, camera, X, amplitude, generator)
            assert np.array_equal(visible, want.visible)
            np.testing.assert_allclose(edges, want.edges, rtol=0, atol=1e-15)


def test_a_leg_whose_axis_passes_near_the_optical_centre_is_measured_iff_beyond_the_threshold(cfg):
    # A camera behind A_0, looking along leg 0, its optical centre h off the leg's axis: the axis distance of the
    # segment A_0 -> B_0 is h, the leg is measured iff h > MIN_AXIS_DISTANCE_FACTOR R (as segments_visible decides).
    from legvision.models.camera import MIN_AXIS_DISTANCE_FACTOR, look_at, segments_visible
    from legvision.models.hexapod import inverse_kinematics

    g, X = cfg.geometry, cfg.geometry.home_pose()
    _, u_W = inverse_kinematics(g, X)
    u, A = u_W[0], g.p_WA[0]
    n = unit(np.cross(u, [0.0, 0.0, 1.0]))
    limit = MIN_AXIS_DISTANCE_FACTOR * g.leg_radius
    for factor, expected in ((0.99, False), (1.01, True), (1.5, True)):
        offset = factor * limit * n
        camera = dataclasses.replace(cfg.camera, X_WC=look_at(A - 0.3 * u + offset, A + 0.5 * u + offset))
        edges, visible = LegEdgeMeasurement(g, camera).measure(X.R, X.p, 0.0)
        p_CA, p_CB = camera.X_CW.apply(A), camera.X_CW.apply(X.apply(g.p_EB[0]))
        np.testing.assert_allclose(np.linalg.norm(np.cross(p_CA, p_CB - p_CA)) / np.linalg.norm(p_CB - p_CA),
                                   factor * limit, rtol=1e-9)
        assert segments_visible(camera, p_CA[None], p_CB[None], g.leg_radius)[0] == expected
        assert visible[0] == expected
        assert np.array_equal(visible, measure_leg_edges(g, camera, X, 0.0, None).visible)
