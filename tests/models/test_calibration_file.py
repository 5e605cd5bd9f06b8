"""Calibration files: what is saved is what is loaded, and a file that cannot be this robot's ^cA_i is refused."""
import numpy as np
import pytest

from legvision.models.calibration_file import (
    DISTANCE_TOLERANCE_M,
    check_calibration_cameras,
    load_calibration,
    save_calibration,
)
from legvision.models.errors import ConfigError
from legvision.models.io import read_json, write_json_atomic
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec


def test_round_trip_with_cameras_and_the_configuration_it_was_made_for(cfg, tmp_path):
    X = Pose(rotation_from_rotvec([0.1, -0.2, 0.3]), np.array([0.5, 0.0, -0.1]))
    std = np.full((6, 3), 1e-4)
    path = save_calibration(tmp_path / "cal.json", cfg.p_CA_true, "linear", 0.1, 3, 12, p_CA_std=std, cfg=cfg,
                            cameras=[("c0", Pose(np.eye(3), np.zeros(3))), ("c1", X)])
    data = load_calibration(path, cfg)
    np.testing.assert_allclose(data["p_CA"], cfg.p_CA_true, rtol=0, atol=1e-15)
    np.testing.assert_allclose(data["p_CA_std"], std)
    assert (data["method"], data["seed"], data["configurations_used"]) == ("linear", 3, 12)
    assert data["made_for"]["robot"]["base_radius"] == cfg.robot.base_radius
    poses = check_calibration_cameras(path, data, 2)
    np.testing.assert_allclose(poses[1].R, X.R, atol=1e-15)
    np.testing.assert_allclose(poses[1].p, X.p, atol=1e-15)
    with pytest.raises(ConfigError, match="holds 2 camera"):
        check_calibration_cameras(path, data, 1)


def test_a_file_without_configuration_or_cameras_is_one_camera_for_any_robot(cfg, tmp_path):
    path = save_calibration(tmp_path / "cal.json", cfg.p_CA_true, "linear", 0.0, 0, 8)
    raw = read_json(path, "calibration")
    assert raw["made_for"] is None and "cameras" not in raw
    data = load_calibration(path, cfg.with_overrides(["robot.leg_radius=0.03"]))
    poses = check_calibration_cameras(path, data, 1)
    np.testing.assert_array_equal(poses[0].R, np.eye(3))
    np.testing.assert_array_equal(poses[0].p, np.zeros(3))


def test_a_file_made_for_another_robot_is_refused_naming_the_key(cfg, tmp_path):
    other = cfg.with_overrides(["robot.base_radius=%r" % (1.1 * cfg.robot.base_radius)])
    path = save_calibration(tmp_path / "cal.json", other.p_CA_true, "linear", 0.0, 0, 8, cfg=other)
    load_calibration(path, other)
    with pytest.raises(ConfigError, match="robot.base_radius"):
        load_calibration(path, cfg)


def _saved(tmp_path, p):
    return save_calibration(tmp_path / "cal.json", p, "linear", 0.0, 0, 8)


def test_plausibility_a_rigid_motion_passes_a_wrong_unit_or_a_moved_point_does_not(cfg, tmp_path):
    p = cfg.p_CA_true
    centre = p.mean(axis=0)
    moved = (p - centre) @ rotation_from_rotvec([0.05, 0.1, -0.2]).T + centre + [0.01, -0.02, 0.03]
    load_calibration(_saved(tmp_path, moved), cfg)  # distances between the points are those of the base
    with pytest.raises(ConfigError, match="metres expected"):
        load_calibration(_saved(tmp_path, 1000 * p), cfg)
    for shift, refused in ((0.5 * DISTANCE_TOLERANCE_M, False), (1.5 * DISTANCE_TOLERANCE_M, True)):
        q = p.copy()
        # Along the line to point 1, point 0's distance to it changes by exactly `shift`, the others' by less.
        q[0] += shift * (p[0] - p[1]) / np.linalg.norm(p[0] - p[1])
        if refused:
            with pytest.raises(ConfigError, match="points 0 and|points 1 and"):
                load_calibration(_saved(tmp_path, q), cfg)
        else:
            load_calibration(_saved(tmp_path, q), cfg)
    behind = p.copy()
    behind[4, 2] = -0.1
    with pytest.raises(ConfigError, match="point 4 is behind the camera"):
        load_calibration(_saved(tmp_path, behind), cfg)


@pytest.mark.parametrize("cameras, message", [
    ([], "empty camera list"),
    ([{"name": "c1", "R_C0C": np.diag([1.0, 1.0, -1.0]).tolist(), "p_C0C": [0, 0, 0]}], "not a rotation"),
    ([{"name": "c1", "R_C0C": (1.01 * np.eye(3)).tolist(), "p_C0C": [0, 0, 0]}], "not a rotation"),
    ([{"name": "c1", "R_C0C": np.eye(3).tolist(), "p_C0C": [0, 0]}], "must be a list"),
    ([{"name": "c1", "R_C0C": np.eye(3).tolist(), "p_C0C": [0, 0, float("nan")]}], "must be a list"),
    ([{"name": "c1", "p_C0C": [0, 0, 0]}], "must be a list"),
])
def test_bad_camera_lists_are_refused(cfg, tmp_path, cameras, message):
    path = write_json_atomic(tmp_path / "cal.json", {"format": "legvision-calibration/1", "p_CA": cfg.p_CA_true,
                                                      "cameras": cameras})
    data = load_calibration(path, cfg)
    with pytest.raises(ConfigError, match=message):
        check_calibration_cameras(path, data, len(cameras))


@pytest.mark.parametrize("content, message", [
    ({"format": "something-else", "p_CA": [[0, 0, 1]] * 6}, "not a legvision-calibration/1 file"),
    ({"format": "legvision-calibration/1"}, "p_CA must be six"),
    ({"format": "legvision-calibration/1", "p_CA": [[0, 0, 1]] * 5}, "got shape \\(5, 3\\)"),
    ({"format": "legvision-calibration/1", "p_CA": [[0, 0, None]] * 6}, "six finite"),
])
def test_malformed_files_are_refused(tmp_path, content, message):
    path = write_json_atomic(tmp_path / "cal.json", content)
    with pytest.raises(ConfigError, match=message):
        load_calibration(path)
