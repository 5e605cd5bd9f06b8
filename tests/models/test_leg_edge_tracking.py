"""The leg-edge tracking (models.leg_edge_tracking) on synthetic images drawn from the exact silhouettes (no rendering).

Each leg is painted as the dark quadrilateral between its two exact edges (eq. 15-16), anti-aliased
at 1/256 px, on a light background; the tracker must recover the edges, oriented outwards and on
the right side, flag what is missing, and report larger uncertainty for noisier images.
"""
import cv2
import numpy as np
import pytest

from legvision.models.camera import observe_legs
from legvision.models.lines import direction_from_edges
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec
from legvision.models.leg_edge_tracking import LegEdgeTracking, TrackerSettings, memory_from_edges

LENGTH = 0.30
SS = 4  # supersampling of the synthetic images


def silhouette(cam, p_CA, u_C, e1, e2, length=LENGTH):
    """Corners (4, 2) in pixels of the leg's image between its two edge lines, from A to A + length u."""
    ends = cam.project(np.stack([p_CA, p_CA + length * u_C]))
    corners = []
    for k, e in enumerate((e1, e2)):
        l = cam.line_to_pixels(e)
        feet = [p - (l[:2] @ p + l[2]) * l[:2] for p in ends]
        corners += feet if k == 0 else feet[::-1]
    return np.array(corners)


def draw_legs(cfg, X_WE, skip=(), noise_sigma=0.0, rng=None):
    g, cam = cfg.geometry, cfg.camera
    obs = observe_legs(g, cam, X_WE)
    # Exact area coverage: paint at SS x SS resolution (pixel centres inside the polygon), then average.
    big = np.full((cam.height * SS, cam.width * SS, 3), 235, np.uint8)
    # Far legs first so nearer ones paint over them (depth of A_i in C).
    for i in np.argsort(-obs.p_CA[:, 2]):
        if i in skip or not obs.visible[i]:
            continue
        quad = silhouette(cam, obs.p_CA[i], obs.u_C[i], obs.edges[i, 0], obs.edges[i, 1])
        quad_big = SS * (quad + 0.5) - 0.5
        cv2.fillConvexPoly(big, np.round(quad_big * 16).astype(np.int32), (30, 30, 40), shift=4)
    img = cv2.resize(big, (cam.width, cam.height), interpolation=cv2.INTER_AREA)
    if noise_sigma > 0:
        img = np.clip(img + rng.normal(0, noise_sigma, img.shape), 0, 255).astype(np.uint8)
    return img, obs


def angle_deg(a, b):
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


def moved(X, dz=0.004, angle_deg_=0.5):
    return Pose(rotation_from_rotvec(np.deg2rad(angle_deg_) * np.array([1.0, 0.0, 0.0])) @ X.R, X.p + [0, 0, dz])


@pytest.fixture
def tracking(cfg):
    return LegEdgeTracking(cfg.geometry, cfg.camera, TrackerSettings(observed_length=LENGTH))


@pytest.fixture
def home(cfg, tracking):
    """The memory of a tracker started at the home pose."""
    return tracking.start(cfg.geometry.home_pose())


def test_recovers_exact_edges_oriented_outwards_on_the_right_side(cfg, tracking, home):
    X = moved(cfg.geometry.home_pose())  # a few pixels away from the prediction
    img, obs = draw_legs(cfg, X)
    _, res = tracking.track(home, img)
    assert res.valid.all()
    err = angle_deg(res.edges, obs.edges)
    assert np.mean(err) < 0.02, err
    assert np.max(err) < 0.05, err
    # Outwards (eq. 37-38): h^e . P = -R on the axis, in particular at A_i.
    sides = np.einsum("ijk,ik->ij", res.edges, obs.p_CA)
    np.testing.assert_allclose(sides, -cfg.geometry.leg_radius, rtol=0.05)
    # Right side: edge 1 is closer to the exact edge 1 than to the exact edge 2.
    assert np.all(angle_deg(res.edges[:, 0], obs.edges[:, 0]) < angle_deg(res.edges[:, 0], obs.edges[:, 1]))
    u = direction_from_edges(res.edges[:, 0], res.edges[:, 1], obs.u_C)
    assert np.max(angle_deg(u, obs.u_C)) < 1.0


def test_follows_a_moving_platform_over_frames(cfg, tracking, home):
    X, memory = cfg.geometry.home_pose(), home
    for _ in range(6):
        X = moved(X, dz=0.006, angle_deg_=0.8)
        img, obs = draw_legs(cfg, X)
        memory, res = tracking.track(memory, img)
    assert res.valid.all() and memory.frames == 6
    assert np.mean(angle_deg(res.edges, obs.edges)) < 0.1


def test_missing_leg_is_flagged_not_guessed(cfg, tracking, home):
    img, obs = draw_legs(cfg, moved(cfg.geometry.home_pose()), skip=(2,))
    memory, res = tracking.track(home, img)
    assert not res.valid[2]
    assert np.all(res.edges[2] == 0.0) and np.all(res.uncertainty[2] == 0.0)
    assert res.valid[[0, 1, 3, 4, 5]].all()
    # Later frames keep searching the last good estimate: the leg comes back when it reappears.
    img, obs = draw_legs(cfg, moved(cfg.geometry.home_pose()))
    assert tracking.track(memory, img)[1].valid.all()


def test_blank_image_loses_every_leg(cfg, tracking, home):
    _, res = tracking.track(home, np.full((cfg.camera.height, cfg.camera.width, 3), 235, np.uint8))
    assert not res.valid.any()
    assert np.all(res.edges == 0.0)


def test_uncertainty_grows_with_image_noise(cfg, rng, tracking, home):
    X = moved(cfg.geometry.home_pose())
    results = []
    for sigma in (0.0, 25.0):
        img, obs = draw_legs(cfg, X, noise_sigma=sigma, rng=rng)
        results.append(tracking.track(home, img)[1])
    clean, noisy = results
    both = clean.valid & noisy.valid
    assert both.sum() >= 4
    assert np.median(noisy.uncertainty[both]) > 1.3 * np.median(clean.uncertainty[both])
    assert np.all(clean.uncertainty[both] > 0)


def with_unknown_leg(memory, leg: int):
    """`memory` as if `leg` had never been seen (out of view at the start)."""
    known = np.ones(6, bool)
    known[leg] = False
    return memory_from_edges(memory.last, known, memory.start_u_C)


def test_a_leg_not_seen_at_the_start_is_acquired_later(cfg, tracking, home):
    """Leg 2 unknown at the start (as if out of view); the platform then moves far beyond the search band."""
    g = cfg.geometry
    memory = with_unknown_leg(home, 2)
    X = moved(g.home_pose(), dz=0.04, angle_deg_=6.0)
    img, obs = draw_legs(cfg, X)
    start = observe_legs(g, cfg.camera, g.home_pose())
    assert np.degrees(np.arccos(start.u_C[2] @ obs.u_C[2])) > 2.0  # far from the start direction
    memory, res = tracking.track(memory, img)
    assert res.valid[2] and memory.known[2]
    assert np.max(angle_deg(res.edges[2], obs.edges[2])) < 0.05
    assert not res.valid[0]  # a known leg this far from its prediction is lost in that frame...
    memory, res = tracking.track(memory, img)  # ...and searched in its cone at the next one, like leg 2
    assert res.valid.all() and np.mean(angle_deg(res.edges, obs.edges)) < 0.05


def test_a_leg_never_shown_stays_invalid_and_unknown(cfg, tracking, home):
    g = cfg.geometry
    memory = with_unknown_leg(home, 2)
    img, _ = draw_legs(cfg, moved(g.home_pose()), skip=(2,))
    for _ in range(2):
        memory, res = tracking.track(memory, img)
        assert not res.valid[2] and not memory.known[2] and np.all(res.edges[2] == 0.0)
        assert res.valid[[0, 1, 3, 4, 5]].all()


def test_tracking_leaves_the_memory_it_was_given_unchanged(cfg, tracking, home):
    """The memory is a value: a second track from the same memory gives the same result (two runs can share it)."""
    before = {k: np.copy(v) for k, v in vars(home).items()}
    img, _ = draw_legs(cfg, moved(cfg.geometry.home_pose()))
    after, first = tracking.track(home, img)
    for k, v in before.items():
        np.testing.assert_array_equal(getattr(home, k), v)
    _, second = tracking.track(home, img)
    np.testing.assert_array_equal(first.edges, second.edges)
    assert after.frames == home.frames + 1 and not np.array_equal(after.last, home.last)


def test_region_of_interest_gives_the_full_image_result(cfg, tracking, home):
    """Tracking the crop region_of_interest(memory) (with its origin) = tracking the whole image; the region holds every tube."""
    g, cam = cfg.geometry, cfg.camera
    X = moved(g.home_pose())
    img, obs = draw_legs(cfg, X)
    c0, r0, w, h = tracking.region_of_interest(home)
    assert w * h < 0.5 * cam.width * cam.height
    ends = cam.project(np.concatenate([obs.p_CA, obs.p_CA + LENGTH * obs.u_C]))
    assert np.all((ends >= [c0 + 10, r0 + 10]) & (ends <= [c0 + w - 10, r0 + h - 10]))
    _, full = tracking.track(home, img)
    _, crop = tracking.track(home, img[r0:r0 + h, c0:c0 + w], origin=(c0, r0))
    assert crop.valid.all() and full.valid.all()
    assert np.max(angle_deg(crop.edges, full.edges)) < 1e-3
    # A leg still to acquire widens the region to its search cone; nothing known: the whole image.
    c, r, w2, h2 = tracking.region_of_interest(with_unknown_leg(home, 2))
    assert w2 * h2 > w * h
    nothing = memory_from_edges(home.last, np.zeros(6, bool), home.start_u_C)
    assert tracking.region_of_interest(nothing) == (0, 0, cam.width, cam.height)


def test_lost_legs_are_searched_in_turn_a_few_per_frame(cfg, tracking, home, monkeypatch):
    searched = []
    original = LegEdgeTracking._acquire
    monkeypatch.setattr(LegEdgeTracking, "_acquire", lambda self, i, *a: searched.append(i) or original(self, i, *a))
    blank = np.full((cfg.camera.height, cfg.camera.width, 3), 235, np.uint8)
    memory, _ = tracking.track(home, blank)  # every leg lost (searched from the next frame on)
    assert searched == []
    per_frame = []
    for _ in range(3):
        searched.clear()
        memory, res = tracking.track(memory, blank)
        assert not res.valid.any()
        per_frame.append(list(searched))
    assert all(len(f) == tracking.settings.acquire_max_legs for f in per_frame)
    assert sorted(sum(per_frame, [])) == list(range(6))
