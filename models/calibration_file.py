"""A calibration result on disk: the estimated ^cA_i, how they were obtained, and what for (JSON).

Format: {"format": "legvision-calibration/1", "method": str, "noise_deg": float, "seed": int,
"configurations_used": int, "p_CA": [[x, y, z] x 6] (m, camera frame),
"p_CA_std": [[...] x 6] or null, "made_for": {"robot": {...}, "camera": {...}} (the configuration
keys the ^cA_i depend on), "extra": {...}}.

`load_calibration(path, cfg)` refuses a file that cannot be the ^cA_i of `cfg`'s robot seen by its
camera: made for another robot or camera (made_for), points not in front of the camera, or points whose
distances between each other are not the base's (identical points, millimetres instead of metres).
With several cameras also "cameras": [{"name": str, "R_C0C": 3x3, "p_C0C": [x, y, z]} per camera, camera 0
first (identity)], and p_CA is in C0 (docs/multi_camera.md); a file without "cameras" holds one camera.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from legvision.models.errors import ConfigError
from legvision.models.io import read_json, write_json_atomic
from legvision.models.pose import Pose

ROTATION_TOL = 1e-6

FORMAT = "legvision-calibration/1"
# The configuration keys that determine the ^cA_i (robot geometry; camera intrinsics and pose).
ROBOT_KEYS = ("base_radius", "base_half_angle_deg", "platform_radius", "platform_half_angle_deg", "stroke_min",
              "stroke_max", "leg_radius")
CAMERA_KEYS = ("width", "height", "fx", "fy", "cx", "cy", "position", "target", "rotation")
# The distances between the six ^cA_i must be the base's A_i distances within this (m): far above any
# calibration error of Section VI-C (mm), far below a wrong unit or a degenerate file.
DISTANCE_TOLERANCE_M = 0.02


def made_for(cfg) -> dict[str, dict[str, Any]]:
    """The identity of the robot and camera (camera 0: the ^cA_i are in its frame) a calibration of `cfg` is made for."""
    tables = cfg.as_dict()
    camera = tables["camera"][0] if isinstance(tables["camera"], list) else tables["camera"]
    return {"robot": {k: tables["robot"][k] for k in ROBOT_KEYS}, "camera": {k: camera.get(k) for k in CAMERA_KEYS}}


def save_calibration(path, p_CA, method: str, noise_deg: float, seed: int, configurations_used: int,
                     p_CA_std=None, extra: dict[str, Any] | None = None, cfg=None, cameras: list | None = None) -> Path:
    """cameras: several cameras, [(name, X_C0C Pose)] camera 0 first; p_CA then in C0."""
    data = {
        "format": FORMAT,
        "method": method,
        "noise_deg": float(noise_deg),
        "seed": int(seed),
        "configurations_used": int(configurations_used),
        "p_CA": np.asarray(p_CA, dtype=float).reshape(6, 3),
        "p_CA_std": None if p_CA_std is None else np.asarray(p_CA_std, dtype=float).reshape(6, 3),
        "made_for": None if cfg is None else made_for(cfg),
        "extra": extra or {},
    }
    if cameras is not None:
        data["cameras"] = [{"name": name, "R_C0C": X.R, "p_C0C": X.p} for name, X in cameras]
    return write_json_atomic(path, data)


def calibration_camera_poses(path, data: dict) -> list[Pose]:
    """The camera poses X_C0Ck of a loaded calibration (one identity for a single-camera file), checked."""
    cameras = data.get("cameras")
    if cameras is None:
        return [Pose(np.eye(3), np.zeros(3))]
    poses = []
    try:
        for c in cameras:
            R, p = np.asarray(c["R_C0C"], dtype=float), np.asarray(c["p_C0C"], dtype=float)
            if R.shape != (3, 3) or p.shape != (3,) or not (np.all(np.isfinite(R)) and np.all(np.isfinite(p))):
                raise ValueError
            if np.max(np.abs(R.T @ R - np.eye(3))) > ROTATION_TOL or np.linalg.det(R) < 0:
                raise ConfigError(f"calibration {path}: camera {c.get('name')!r}: R_C0C is not a rotation")
            poses.append(Pose(R, p))
    except (KeyError, TypeError, ValueError):
        raise ConfigError(f"calibration {path}: cameras must be a list of {{name, R_C0C (3x3), p_C0C (3)}}") from None
    if not poses:
        raise ConfigError(f"calibration {path}: an empty camera list")
    return poses


def check_calibration_cameras(path, data: dict, n_cameras: int) -> list[Pose]:
    """The file's camera poses; ConfigError when it holds another number of cameras than the configuration."""
    poses = calibration_camera_poses(path, data)
    if len(poses) != n_cameras:
        raise ConfigError(f"calibration {path} holds {len(poses)} camera(s), the configuration {n_cameras}; "
                          "calibrate with the same configuration")
    return poses



def _same(a, b) -> bool:
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return bool(np.isclose(a, b, rtol=1e-9, atol=1e-12))
    return a == b


def check_made_for(path, data: dict, cfg) -> None:
    """ConfigError naming the first robot or camera key whose value differs from the file's."""
    stored = data.get("made_for")
    if stored is None:
        return  # a file written before made_for existed: the plausibility checks still apply
    if not isinstance(stored, dict):
        raise ConfigError(f"calibration {path}: made_for must be a table")
    ours = made_for(cfg)
    for section, keys in (("robot", ROBOT_KEYS), ("camera", CAMERA_KEYS)):
        table = stored.get(section) or {}
        for key in keys:
            if key in table and not _same(table[key], ours[section][key]):
                raise ConfigError(f"calibration {path} was made for {section}.{key} = {table[key]}, this configuration has "
                                  f"{ours[section][key]} (use its configuration, or calibrate again)")


def check_plausible(path, p: np.ndarray, cfg) -> None:
    """ConfigError unless the six points lie in front of the camera with the base's distances between them."""
    if np.any(p[:, 2] <= 0):
        i = int(np.argmin(p[:, 2]))
        raise ConfigError(f"calibration {path}: point {i} is behind the camera (z = {p[i, 2]:.4g} m)")
    ours = cfg.geometry.p_WA
    d_file = np.linalg.norm(p[:, None] - p[None], axis=-1)
    d_base = np.linalg.norm(ours[:, None] - ours[None], axis=-1)
    worst = float(np.max(np.abs(d_file - d_base)))
    if worst > DISTANCE_TOLERANCE_M:
        i, j = np.unravel_index(np.argmax(np.abs(d_file - d_base)), d_file.shape)
        raise ConfigError(f"calibration {path}: points {i} and {j} are {d_file[i, j]:.4g} m apart, the base's A_{i} "
                          f"and A_{j} {d_base[i, j]:.4g} m (tolerance {DISTANCE_TOLERANCE_M} m; metres expected)")


def load_calibration(path, cfg=None) -> dict[str, Any]:
    """Read and check a calibration file; returns the dict with p_CA as a (6, 3) array.

    With `cfg`, also refuses a file made for another robot or camera, or implausible for this one.
    """
    path = Path(path)
    data = read_json(path, "calibration")
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ConfigError(f"calibration {path}: not a {FORMAT} file")
    try:
        p = np.asarray(data["p_CA"], dtype=float)
    except (KeyError, TypeError, ValueError):
        raise ConfigError(f"calibration {path}: p_CA must be six [x, y, z] points") from None
    if p.shape != (6, 3) or not np.all(np.isfinite(p)):
        raise ConfigError(f"calibration {path}: p_CA must be six finite [x, y, z] points, got shape {p.shape}")
    if cfg is not None:
        check_made_for(path, data, cfg)
        check_plausible(path, p, cfg)
    data["p_CA"] = p
    return data
