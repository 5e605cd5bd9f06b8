"""Self-occlusion of the legs in the geometric camera (models/occlusion.py, 2006 paper Fig. 11 future work)."""
import dataclasses

import numpy as np
import pytest

from legvision.models.camera import CameraModel, look_at, observe_legs
from legvision.models.config import merge_and_validate
from legvision.models.errors import ConfigError
from legvision.models.hexapod import HexapodGeometry, inverse_kinematics
from legvision.models.measurement import measure_leg_edges
from legvision.models.occlusion import TUBE_LENGTH, SolidCylinders, edge_sample_points, ray_entry_distance
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec, unit


def camera_behind(cfg, near, far, distance=0.25):
    """A wide camera on the line through the tube midpoints of legs `far` and `near`, beyond `near`, looking at `far`."""
    g, X = cfg.geometry, cfg.geometry.home_pose()
    _, u = inverse_kinematics(g, X)
    mid = g.p_WA + 0.5 * TUBE_LENGTH * u
    d = unit(mid[near] - mid[far])
    return CameraModel(1024, 768, 300.0, 300.0, 511.5, 383.5, look_at(mid[near] + distance * d, mid[far]), model_occlusions=True)


@pytest.mark.parametrize("near, far", [(3, 0), (0, 3), (1, 4)])
def test_leg_behind_a_nearer_leg_is_flagged_and_the_nearer_one_is_not(cfg, near, far):
    obs = observe_legs(cfg.geometry, camera_behind(cfg, near, far), cfg.geometry.home_pose())
    assert not obs.visible[far] and np.all(obs.edges[far] == 0.0)
    assert np.all(obs.visible_fraction[far] < 0.1)
    assert obs.visible[near] and np.all(obs.visible_fraction[near] > 0.9)
    # The same camera without the occlusion model sees both.
    plain = observe_legs(cfg.geometry, camera_behind(cfg, near, far), cfg.geometry.home_pose(), model_occlusions=False)
    assert plain.visible[far] and plain.visible[near] and plain.visible_fraction is None


def test_default_camera_keeps_six_legs_at_home_and_goal():
    cfg = merge_and_validate({"camera": {"model_occlusions": True}})
    assert cfg.camera.model_occlusions and cfg.camera.min_visible_fraction == 0.5
    for X in (cfg.geometry.home_pose(), cfg.goal_pose()):
        obs = observe_legs(cfg.geometry, cfg.camera, X)
        assert obs.visible.all()
        assert np.all(obs.visible_fraction > 0.5) and np.all(obs.visible_fraction <= 1.0)


def test_a_stricter_threshold_flags_the_partly_hidden_legs(cfg):
    X = cfg.geometry.home_pose()
    obs = observe_legs(cfg.geometry, cfg.camera, X, model_occlusions=True)
    partly = np.any(obs.visible_fraction < 0.9, axis=1)
    assert 0 < partly.sum() < 6  # the default view: some legs partly behind others
    strict = observe_legs(cfg.geometry, cfg.camera, X, model_occlusions=True, min_visible_fraction=0.9)
    np.testing.assert_array_equal(strict.visible, ~partly)
    np.testing.assert_array_equal(strict.edges[~partly], obs.edges[~partly])


def test_off_by_default_nothing_changes(cfg):
    X = cfg.goal_pose()
    a = observe_legs(cfg.geometry, cfg.camera, X)
    assert not cfg.camera.model_occlusions and a.visible_fraction is None
    b = observe_legs(cfg.geometry, dataclasses.replace(cfg.camera, model_occlusions=True), X, model_occlusions=False)
    np.testing.assert_array_equal(a.edges, b.edges)


def test_noise_stream_does_not_depend_on_the_occlusion_model(cfg):
    cam = camera_behind(cfg, 3, 0)
    X = cfg.geometry.home_pose()
    on = measure_leg_edges(cfg.geometry, cam, X, np.deg2rad(0.1), np.random.default_rng(3))
    off = measure_leg_edges(cfg.geometry, cam, X, np.deg2rad(0.1), np.random.default_rng(3), model_occlusions=False)
    assert not on.visible[0] and off.visible[0]
    np.testing.assert_array_equal(on.edges[on.visible], off.edges[on.visible])


def test_result_does_not_depend_on_leg_order(cfg, rng):
    g = cfg.geometry
    cam = dataclasses.replace(camera_behind(cfg, 1, 4), model_occlusions=True)
    X = Pose(rotation_from_rotvec(np.deg2rad([3.0, -2.0, 4.0])) @ g.home_pose().R, g.home_pose().p + [0.01, 0.0, 0.05])
    obs = observe_legs(g, cam, X)
    perm = rng.permutation(6)
    shuffled = HexapodGeometry(g.p_WA[perm], g.p_EB[perm], g.stroke_min, g.stroke_max, g.leg_radius)
    other = observe_legs(shuffled, cam, X)
    np.testing.assert_array_equal(other.visible, obs.visible[perm])
    np.testing.assert_allclose(other.visible_fraction, obs.visible_fraction[perm])


def brute_force_entry(d, cyl, k, s_max=3.0, n=30001):
    """First s on a fine grid where the point s d is inside solid cylinder k (inf if none)."""
    s = np.linspace(0.0, s_max, n)
    w = s[:, None] * d - cyl.bottom[k]
    along = w @ cyl.axis[k]
    radial = np.linalg.norm(w - along[:, None] * cyl.axis[k], axis=1)
    inside = (along >= 0) & (along <= cyl.length[k]) & (radial <= cyl.radius[k])
    return s[np.argmax(inside)] if inside.any() else np.inf


def test_ray_entry_matches_brute_force_including_the_caps(rng):
    K = 6
    axis = unit(rng.normal(size=(K, 3)))
    bottom = rng.uniform(-0.3, 0.3, (K, 3)) + [0.0, 0.0, 1.0]
    cyl = SolidCylinders(bottom, axis, rng.uniform(0.02, 0.3, K), rng.uniform(0.01, 0.5, K), np.arange(K))
    # Rays aimed at points near each cylinder (most hit, some miss, some enter through a cap).
    targets = bottom[:, None, :] + rng.uniform(-0.4, 0.6, (K, 5, 1)) * axis[:, None, :] + rng.normal(scale=0.15, size=(K, 5, 3))
    d = unit(targets.reshape(-1, 3))
    entry = ray_entry_distance(d, cyl)
    hits = 0
    for n in range(len(d)):
        for k in range(K):
            ref = brute_force_entry(d[n], cyl, k)
            if np.isinf(ref):
                assert np.isinf(entry[n, k]) or entry[n, k] > 0  # grazing rays may differ by a grid step
                if not np.isinf(entry[n, k]):
                    assert brute_force_entry(d[n], SolidCylinders(cyl.bottom, cyl.axis, cyl.radius * 1.001, cyl.length * 1.001, cyl.owner), k) < np.inf
            else:
                hits += 1
                assert entry[n, k] == pytest.approx(ref, abs=1.5e-4)  # grid step 1e-4
    assert hits > 15


def test_ray_entry_known_values():
    # A disc of radius 1, thickness 0.1, bottom centre at z = 2 on the optical axis.
    disc = SolidCylinders(np.array([[0.0, 0.0, 2.0]]), np.array([[0.0, 0.0, 1.0]]), np.array([1.0]), np.array([0.1]), np.array([-1]))
    d = unit(np.array([[0.0, 0.0, 1.0], [0.3, 0.0, 1.0], [0.6, 0.0, 1.0]]))
    entry = ray_entry_distance(d, disc)[:, 0]
    assert entry[0] == pytest.approx(2.0)  # through the bottom cap
    assert entry[1] == pytest.approx(2.0 * np.sqrt(1 + 0.09))
    assert np.isinf(entry[2])  # passes x = 1 at z = 1.67, below the disc, and is outside it at z = 2
    # A bar along x (radius 0.5, axis at z = 2): the optical axis enters through its side at z = 1.5.
    bar = SolidCylinders(np.array([[-1.0, 0.0, 2.0]]), np.array([[1.0, 0.0, 0.0]]), np.array([0.5]), np.array([2.0]), np.array([-1]))
    assert ray_entry_distance(d[:1], bar)[0, 0] == pytest.approx(1.5)
    assert np.isinf(ray_entry_distance(unit(np.array([[0.8, 0.0, 1.0]])), bar)[0, 0])  # beyond the end cap x = 1
    # A cylinder behind the camera is never hit.
    behind = SolidCylinders(np.array([[0.0, 0.0, -2.0]]), np.array([[1.0, 0.0, 0.0]]), np.array([0.5]), np.array([1.0]), np.array([-1]))
    assert np.isinf(ray_entry_distance(d, behind)).all()


def test_edge_samples_lie_on_the_edge_planes_and_are_evenly_spaced_in_the_image(cfg):
    obs = observe_legs(cfg.geometry, cfg.camera, cfg.goal_pose())
    pts = edge_sample_points(obs.p_CA, obs.u_C, obs.edges, cfg.geometry.leg_radius, 20)
    np.testing.assert_allclose(np.einsum("lkj,lksj->lks", obs.edges, pts), 0.0, atol=1e-12)  # h^e . G = 0
    px = cfg.camera.project(pts)
    steps = np.linalg.norm(np.diff(px, axis=2), axis=-1)
    np.testing.assert_allclose(steps, np.broadcast_to(steps[..., :1], steps.shape), rtol=1e-9)


@pytest.mark.parametrize("value", [0.0, -0.1, 1.5])
def test_config_rejects_fractions_outside_zero_one(value):
    with pytest.raises(ConfigError, match="min_visible_fraction"):
        merge_and_validate({"camera": {"min_visible_fraction": value}})


def test_config_rejects_a_non_boolean_switch():
    with pytest.raises(ConfigError, match="model_occlusions"):
        merge_and_validate({"camera": {"model_occlusions": 1}})


# --- agreement with the rendered camera's label image -------------------------------------------


def label_fraction(camera, labels, obs, leg, label, radius, inset_px=2.0, samples=48):
    """(2,) share of points just inside each edge (inset_px towards the axis) that show the leg's label."""
    pts = edge_sample_points(obs.p_CA[leg:leg + 1], obs.u_C[leg:leg + 1], obs.edges[leg:leg + 1], radius, samples)[0]
    out = []
    for k in range(2):
        l = camera.line_to_pixels(obs.edges[leg, k])  # (l0, l1) points outwards (h^e . A = -R)
        px = np.round(camera.project(pts[k]) - inset_px * l[:2]).astype(int)
        out.append(np.mean(labels[px[:, 1], px[:, 0]] == label))
    return np.array(out)


def test_visible_fractions_match_the_rendered_label_image(cfg):
    pytest.importorskip("pydrake")
    from legvision.diagrams.posed_legs_scene import PosedLegsScene

    g, home = cfg.geometry, cfg.geometry.home_pose()
    near_camera = dataclasses.replace(camera_behind(cfg, 1, 4, distance=0.6), width=cfg.camera.width, height=cfg.camera.height)
    cases = [
        (cfg, home),
        (cfg, cfg.goal_pose()),
        (cfg, Pose(rotation_from_rotvec(np.deg2rad([4.0, -3.0, 5.0])) @ home.R, home.p + [0.01, -0.01, 0.06])),
    ]
    c = near_camera
    other = merge_and_validate({"camera": {"fx": c.fx, "fy": c.fy, "position": c.X_WC.p.tolist(),
                                           "target": (c.X_WC.p + 0.5 * c.X_WC.R[:, 2]).tolist()}})
    cases.append((other, home))
    diffs, partial = [], 0
    for conf, X in cases:
        scene = PosedLegsScene(conf)
        obs = observe_legs(g, conf.camera, X, model_occlusions=True)
        exact = observe_legs(g, conf.camera, X, model_occlusions=False)  # edges of the hidden legs too
        _, labels = scene.render(X, label=True)
        for i in np.flatnonzero(~np.isnan(obs.visible_fraction[:, 0])):
            rendered = label_fraction(conf.camera, labels, exact, i, scene.leg_labels[i], g.leg_radius)
            diffs.append(np.abs(rendered - obs.visible_fraction[i]))
            partial += int(np.any(obs.visible_fraction[i] < 0.9))
    diffs = np.concatenate(diffs)
    assert partial >= 4  # the cases do contain occlusions
    print(f"geometric vs rendered visible fraction: {len(diffs)} edges, mean |diff| {diffs.mean():.3f}, max {diffs.max():.3f}")
    assert diffs.max() < 0.15 and diffs.mean() < 0.03


def test_edge_samples_are_the_midpoints_of_equal_parts_of_the_projected_tube_edge(cfg):
    # S samples of the edge generator from A + R h^e to A + R h^e + TUBE_LENGTH u: the centres of S equal parts of its
    # image, half a step from either end (so that no sample sits on the tube's end caps).
    obs = observe_legs(cfg.geometry, cfg.camera, cfg.goal_pose())
    S, R = 16, cfg.geometry.leg_radius
    pts = edge_sample_points(obs.p_CA, obs.u_C, obs.edges, R, S)
    start = obs.p_CA[:, None, :] + R * obs.edges
    end = start + TUBE_LENGTH * obs.u_C[:, None, :]
    px0, px1 = cfg.camera.project(start), cfg.camera.project(end)
    sigma = (np.arange(S) + 0.5) / S
    expected = px0[:, :, None, :] + sigma[:, None] * (px1 - px0)[:, :, None, :]
    np.testing.assert_allclose(cfg.camera.project(pts), expected, rtol=0, atol=1e-9)
