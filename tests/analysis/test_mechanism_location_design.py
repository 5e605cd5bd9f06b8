"""Designed camera locations of the 2005 method (analysis/mechanism_location_design.py): the information carried
into the base frame, the candidates, the choice against an exhaustive search, and the command's refusals."""
import numpy as np
import pytest

from legvision.analysis.mechanism_design import _edges, _tangent, bar_centre_information
from legvision.analysis.mechanism_experiment import delta_cameras, run
from legvision.analysis.mechanism_location_design import (
    AZIMUTHS_DEG,
    DESIGN_IMAGES,
    DESIGN_POSES,
    DISTANCE_FACTORS,
    ELEVATIONS_DEG,
    LocationDesign,
    aim_point,
    candidate_cameras,
    location_information,
    predicted_rms_mm,
)
from legvision.cli.main import main
from legvision.models.camera import look_at


def test_the_information_in_the_base_frame_is_that_of_finite_differences_in_the_base_frame():
    """location_information's I_W = R_WC I_C R_WC^T: the Schur complement over the bar's direction of the edges'
    Jacobian taken with respect to the centre P_W itself (the camera transform inside the finite differences);
    two images of the same centre add."""
    cam = delta_cameras(1)[0]
    X_CW, radius = cam.X_CW, 0.01
    P_W, u_W = np.array([0.05, -0.02, 0.12]), np.array([0.3, 0.2, 0.93]) / np.linalg.norm([0.3, 0.2, 0.93])
    T = _tangent(u_W)
    basis = _tangent(_edges(X_CW.apply(P_W), X_CW.rotate(u_W), radius))
    h = 1e-6
    steps = [(np.eye(3)[i], np.zeros(3)) for i in range(3)] + [(np.zeros(3), T[i]) for i in range(2)]
    J = np.empty((4, 5))
    for col, (dP, du) in enumerate(steps):
        plus = _edges(X_CW.apply(P_W + h * dP), X_CW.rotate(u_W + h * du), radius)
        minus = _edges(X_CW.apply(P_W - h * dP), X_CW.rotate(u_W - h * du), radius)
        J[:, col] = np.einsum("eij,ej->ei", basis, (plus - minus) / (2 * h)).reshape(4)
    JP, Ju = J[:, :3], J[:, 3:]
    expected = JP.T @ JP - JP.T @ Ju @ np.linalg.solve(Ju.T @ Ju, Ju.T @ JP)
    start, end = P_W.reshape(1, 1, 3), (P_W + 0.2 * u_W).reshape(1, 1, 3)
    info, usable = location_information((cam,), (0,), radius, {(0, 0): [(start, end), (start, end)]})
    assert usable[0] and info.shape == (1, 1, 3, 3)
    assert np.allclose(info[0, 0], 2 * expected, rtol=1e-5, atol=1e-6 * np.abs(expected).max())
    # The camera is turned well away from the base axes: the information in C is not the one in W.
    I_C = bar_centre_information(X_CW.apply(P_W), X_CW.rotate(u_W), radius)
    assert not np.allclose(2 * I_C, info[0, 0], rtol=1e-3, atol=1e-3 * np.abs(expected).max())


def test_the_candidates_look_at_the_aim_point_from_the_stated_distances():
    cam = delta_cameras(1)[0]
    target = aim_point(cam, np.array([[0.0, 0.0, 0.22], [0.1, 0.0, 0.3]]))
    # The aim point is on the optical axis, nearest the centroid.
    p, z = cam.X_WC.p, cam.X_WC.R[:, 2]
    assert np.linalg.norm(np.cross(target - p, z)) < 1e-12
    cams = candidate_cameras(cam, target)
    assert len(cams) == len(DISTANCE_FACTORS) * len(AZIMUTHS_DEG) * len(ELEVATIONS_DEG)
    d0 = np.linalg.norm(p - target)
    distances = sorted({round(float(np.linalg.norm(c.X_WC.p - target) / d0), 9) for c in cams})
    assert distances == sorted(DISTANCE_FACTORS)
    for c in cams:
        assert np.allclose(c.project(c.X_CW.apply(target)), [c.cx, c.cy], atol=1e-6)
        assert (c.fx, c.width) == (cam.fx, cam.width)
    # Factor 1, azimuth 0, elevation 0 puts the camera where it was, looking the same way.
    same = [c for c in cams if np.allclose(c.X_WC.p, p, atol=1e-12)]
    assert len(same) == 1 and np.allclose(same[0].X_WC.R, look_at(p, target, up_W=-cam.X_WC.R[:, 1]).R)


@pytest.fixture(scope="module")
def delta_design():
    """The Delta's designed single location (a-optimal), and what the experiment handed the design."""
    import legvision.analysis.mechanism_experiment as me

    captured = {}
    original = me.choose_locations

    def spy(design, defaults, legs, radius, draw_locked, draw_poses, q_positions, amplitude_rad, rng):
        captured.update(defaults=defaults, legs=legs, radius=radius, draw_locked=draw_locked, draw_poses=draw_poses,
                        q_positions=q_positions, amplitude=amplitude_rad)
        return original(design, defaults, legs, radius, draw_locked, draw_poses, q_positions, amplitude_rad, rng)

    me.choose_locations = spy
    try:
        result = run("delta", np.deg2rad(0.0007), 0, 1, location_design=LocationDesign("a-optimal"))
    finally:
        me.choose_locations = original
    return result, captured


def test_the_a_optimal_location_is_the_best_usable_candidate_by_exhaustive_search(delta_design):
    """With one location, greedy then exchange must find the exhaustive minimum of the predicted RMS among the
    usable candidates, and it is never worse than the mechanism's own location (a candidate too)."""
    result, c = delta_design
    d = result["location_design"]
    rng = np.random.default_rng([0, 2005])  # the design's own stream: the same draws again
    locked = {(j, i): c["draw_locked"](j, q, DESIGN_IMAGES, rng) for j in c["legs"] for i, q in enumerate(c["q_positions"][j])}
    poses = c["draw_poses"](DESIGN_POSES, rng)
    bars = np.concatenate([s.reshape(-1, 3) for group in locked.values() for s, _ in group])
    candidates = tuple(c["defaults"]) + candidate_cameras(c["defaults"][0], aim_point(c["defaults"][0], bars))
    info, usable = location_information(candidates, c["legs"], c["radius"], locked, poses)
    usable[0] = True
    rms = [predicted_rms_mm(info[k], c["amplitude"]) if usable[k] else np.inf for k in range(len(candidates))]
    assert d["chosen_candidates"] == [int(np.argmin(rms))]
    assert d["predicted_joint_centre_rms_mm"] == pytest.approx(min(rms), rel=1e-9)
    assert d["predicted_joint_centre_rms_mm"] <= d["predicted_joint_centre_rms_mm_default_locations"]
    assert d["predicted_joint_centre_rms_mm_default_locations"] == pytest.approx(rms[0], rel=1e-9)
    assert np.isfinite(result["joint_centre_error_rms_mm"])


@pytest.mark.parametrize("args, message", [
    (["--mechanism", "delta", "--design-locations", "e-optimal"], "unknown design criterion 'e-optimal'"),
    (["--mechanism", "planar", "--design-locations", "a-optimal"], "built for the spatial mechanisms"),
    (["--mechanism", "hexaglide", "--design-locations", "a-optimal"], "need every location to see the same legs"),
    (["--mechanism", "delta", "--design-locations", "a-optimal", "--camera-locations", "46"], "more than the 45"),
    (["--mechanism", "i4", "--design-locations", "a-optimal", "--design", "a-optimal", "--design-curve", "2,3"],
     "not with --design-curve"),
    (["--mechanism", "i4", "--design-locations", "a-optimal", "--input", "nowhere.mcap"], "--design-locations"),
])
def test_bad_location_designs_are_refused_in_one_line(args, message, capsys, tmp_path):
    assert main(["calibrate-mechanism", *args, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o").exists()


def test_the_candidate_grid_is_the_documented_one():
    """docs/calibrate_mechanism.md: azimuths -60, -30, 0, 30, 60 deg about the image's up direction and elevations
    -20, 0, 20 deg, measured here from the candidates' positions (not from the module's constants)."""
    cam = delta_cameras(1)[0]
    target = aim_point(cam, np.array([[0.0, 0.0, 0.22]]))
    up = -cam.X_WC.R[:, 1]
    v0 = cam.X_WC.p - target
    horizontal = np.cross(up, v0) / np.linalg.norm(np.cross(up, v0))
    azimuths, elevations = set(), set()
    for c in candidate_cameras(cam, target):
        v = c.X_WC.p - target
        v = v / np.linalg.norm(v)
        # elevation: the angle turned about `horizontal` first; azimuth: then about `up`
        elevation = np.degrees(np.arcsin(np.clip(v @ up / 1.0, -1, 1)) - np.arcsin(np.clip(v0 @ up / np.linalg.norm(v0), -1, 1)))
        flat, flat0 = v - (v @ up) * up, v0 - (v0 @ up) * up
        azimuth = np.degrees(np.arctan2(np.cross(flat0, flat) @ up, flat0 @ flat))
        azimuths.add(round(float(azimuth)))
        elevations.add(round(float(elevation)))
    assert azimuths == {-60, -30, 0, 30, 60}
    assert elevations == {-20, 0, 20}
    assert abs(horizontal @ up) < 1e-12


def _bar_seen_by(cam, offset=(0.0, 0.0, 0.0)):
    """One bar (1 leg, 1 bar) 0.2 m long near the Delta's target, moved by `offset` (m) in W."""
    P = np.array([0.05, -0.02, 0.12]) + np.asarray(offset)
    u = np.array([0.3, 0.2, 0.93]) / np.linalg.norm([0.3, 0.2, 0.93])
    return P.reshape(1, 1, 3), (P + 0.2 * u).reshape(1, 1, 3)


def test_a_candidate_is_usable_only_if_it_sees_two_locked_poses_and_every_one():
    cam = delta_cameras(1)[0]
    seen = _bar_seen_by(cam)
    away = _bar_seen_by(cam, offset=(0.0, 0.0, 50.0))  # far out of the image
    usable = lambda poses: bool(location_information((cam,), (0,), 0.01, {(0, 0): poses})[1][0])
    assert usable([seen, seen])
    assert not usable([seen])  # eq. (4) needs two orientations
    assert not usable([seen, seen, away])  # the experiment would draw it and lose the bar
    assert not bool(location_information((cam,), (0,), 0.01, {(0, 0): [seen, seen]}, pose_bars=[away])[1][0])


def test_the_predicted_rms_is_the_bound_of_a_known_information():
    """One centre with information k I (unit noise): covariance (a/3)^2 / k I, RMS sqrt(3/k) a/3; two estimates with
    k and 4k: sqrt(mean(3/k, 3/(4k))) a/3."""
    a, k = np.deg2rad(0.01), 1e8
    one = predicted_rms_mm(k * np.eye(3)[None], a)
    assert one == pytest.approx(1e3 * np.sqrt(3 / k) * a / 3, rel=1e-12)
    two = predicted_rms_mm(np.stack([k * np.eye(3)[None], 4 * k * np.eye(3)[None]]), a)
    assert two == pytest.approx(1e3 * np.sqrt((3 / k + 3 / (4 * k)) / 2) * a / 3, rel=1e-12)
    assert predicted_rms_mm(k * np.eye(3)[None], 0.0) is None


def _bar_at_pixel(cam, col, row, depth=1.5, length=0.1):
    """A bar (1 leg, 1 bar, in W) whose middle projects on pixel (col, row), lying along the image rows."""
    ray = np.array([(col - cam.cx) / cam.fx, (row - cam.cy) / cam.fy, 1.0])
    mid_C = depth * ray
    start_C, end_C = mid_C - [0.0, length / 2, 0.0], mid_C + [0.0, length / 2, 0.0]
    X_WC = cam.X_WC
    return X_WC.apply(start_C).reshape(1, 1, 3), X_WC.apply(end_C).reshape(1, 1, 3)


@pytest.mark.parametrize("col", [40.0, 984.0])  # 1024-pixel image: within 10 % of the left, then of the right border
def test_a_workspace_pose_in_the_image_border_makes_a_candidate_unusable(col):
    cam = delta_cameras(1)[0]
    centre = _bar_at_pixel(cam, cam.cx, cam.cy)
    border = _bar_at_pixel(cam, col, cam.cy)
    locked = {(0, 0): [centre, centre]}
    assert location_information((cam,), (0,), 0.005, locked, pose_bars=[centre])[1][0]
    info, usable = location_information((cam,), (0,), 0.005, locked, pose_bars=[border])
    assert not usable[0]
    # ... while the bar itself is in the image (the margin, not the image, refuses it): its images inform the centre
    info, usable = location_information((cam,), (0,), 0.005, {(0, 0): [border, border]})
    assert not usable[0] and np.trace(info[0, 0]) > 0


def test_each_bar_of_a_leg_gets_its_own_centre_information():
    """Two bars of one leg (m = 2) at two lock positions: centre k*m + b holds bar b's information at position k,
    twice with two identical images."""
    cam = delta_cameras(1)[0]
    bars = {0: (_bar_at_pixel(cam, 400.0, 300.0), _bar_at_pixel(cam, 620.0, 420.0, depth=1.2)),
            1: (_bar_at_pixel(cam, 450.0, 500.0, depth=1.4), _bar_at_pixel(cam, 560.0, 250.0, depth=1.6))}
    locked = {}
    for k, ((s0, e0), (s1, e1)) in bars.items():
        start, end = np.concatenate([s0, s1], axis=1), np.concatenate([e0, e1], axis=1)  # (1 leg, 2 bars, 3)
        locked[(0, k)] = [(start, end), (start, end)]
    info, usable = location_information((cam,), (0,), 0.005, locked)
    assert usable[0] and info.shape == (1, 4, 3, 3)
    R_WC, X_CW = cam.X_WC.R, cam.X_CW
    for k, pair in bars.items():
        for b, (s, e) in enumerate(pair):
            I_C = bar_centre_information(X_CW.apply(s[0, 0]), X_CW.rotate(e[0, 0] - s[0, 0]), 0.005)
            assert np.allclose(info[0, 2 * k + b], 2 * R_WC @ I_C @ R_WC.T, rtol=1e-9, atol=1e-9 * np.abs(I_C).max())


def test_random_locations_are_distinct():
    """With only the mechanism's own two locations usable, `random` must return both, whatever the seed."""
    from legvision.analysis.mechanism_location_design import choose_locations

    defaults = delta_cameras(2)
    target_bar = _bar_at_pixel(defaults[0], defaults[0].cx, defaults[0].cy)
    mid = target_bar[0][0, 0]
    nowhere = ((mid - [0.0, 0.0, 500.0]).reshape(1, 1, 3), (mid + [0.0, 0.0, 500.0]).reshape(1, 1, 3))  # in no image

    def draw_locked(leg, q, count, rng):
        return [target_bar] * count

    for seed in range(8):
        cams, report = choose_locations(LocationDesign("random"), defaults, (0,), 0.005, draw_locked,
                                        lambda count, rng: [nowhere], {0: [0.0]}, np.deg2rad(0.001),
                                        np.random.default_rng(seed))
        assert sorted(report["chosen_candidates"]) == [0, 1] and report["usable_candidates"] == 2
