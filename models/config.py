"""The configuration file: one TOML file for robot, camera, noise, controller and scenario.

`load_config(path)` reads a user file over the shipped defaults (models/default_config.toml)
and validates every value; a problem raises ConfigError naming the key.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from legvision.models.camera import CameraModel, look_at, observe_legs
from legvision.models.errors import ConfigError
from legvision.models.hexapod import HexapodGeometry, table_de_stewart
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rpy

DEFAULT_CONFIG_TEXT = resources.files("legvision.models").joinpath("default_config.toml").read_text()


def _defaults() -> dict[str, dict[str, Any]]:
    return tomllib.loads(DEFAULT_CONFIG_TEXT)


# Keys that may be absent from the defaults but are accepted.
_OPTIONAL = {"camera": {"cx": float, "cy": float}}


@dataclass(frozen=True)
class Config:
    """Validated configuration; `raw` keeps the merged tables for reports."""

    raw: dict[str, dict[str, Any]]
    geometry: HexapodGeometry
    camera: CameraModel
    source: str

    def section(self, name: str) -> dict[str, Any]:
        return self.raw[name]

    @property
    def noise_deg(self) -> float:
        return float(self.raw["noise"]["amplitude_deg"])

    @property
    def seed(self) -> int:
        return int(self.raw["noise"]["seed"])

    def goal_pose(self, start: Pose | None = None) -> Pose:
        """X_WE of the goal: the start pose moved along its own z, then rotated about its own axes."""
        s = self.raw["scenario"]
        start = start if start is not None else self.geometry.home_pose()
        offset = Pose(rotation_from_rpy(np.deg2rad(s["goal_rotation_deg"])), s["goal_translation"])
        return start @ offset


def _check_type(key: str, value: Any, expected: Any) -> Any:
    if isinstance(expected, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: expected true or false, got {value!r}")
        return value
    if isinstance(expected, (int, float)) and not isinstance(expected, bool):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key}: expected a number, got {value!r}")
        if not np.isfinite(value):
            raise ConfigError(f"{key}: expected a finite number, got {value!r}")
        if isinstance(expected, int) and not isinstance(value, int):
            raise ConfigError(f"{key}: expected an integer, got {value!r}")
        return value
    if isinstance(expected, list):
        if not isinstance(value, list) or len(value) != len(expected) and key.split(".")[-1] != "legs":
            raise ConfigError(f"{key}: expected a list of {len(expected)} numbers, got {value!r}")
        for v in value:
            _check_type(key, v, expected[0])
        return value
    return value


def merge_and_validate(user: dict[str, Any], source: str = "defaults") -> Config:
    """Merge `user` tables over the defaults, check keys, types and ranges, build the models."""
    raw = _defaults()
    for section, table in user.items():
        if section not in raw:
            raise ConfigError(f"unknown section [{section}] (known: {', '.join(raw)})")
        if not isinstance(table, dict):
            raise ConfigError(f"{section}: expected a table")
        for key, value in table.items():
            full = f"{section}.{key}"
            optional = _OPTIONAL.get(section, {})
            if key in raw[section]:
                raw[section][key] = _check_type(full, value, raw[section][key])
            elif key in optional:
                raw[section][key] = _check_type(full, value, optional[key]())
            else:
                raise ConfigError(f"unknown key {full}")
    return _build(raw, source)


def _positive(raw, section, key, strict=True):
    v = raw[section][key]
    if v < 0 or (strict and v == 0):
        raise ConfigError(f"{section}.{key}: must be {'positive' if strict else 'non-negative'}, got {v}")


def _build(raw: dict[str, dict[str, Any]], source: str) -> Config:
    for key in ("base_radius", "platform_radius", "stroke_min", "stroke_max", "leg_radius", "platform_mass"):
        _positive(raw, "robot", key)
    r = raw["robot"]
    if r["stroke_min"] >= r["stroke_max"]:
        raise ConfigError(f"robot.stroke_min ({r['stroke_min']}) must be smaller than robot.stroke_max ({r['stroke_max']})")
    for key in ("width", "height", "fx", "fy", "rate_hz", "rendered_rate_hz"):
        _positive(raw, "camera", key)
    if not 0.0 < raw["camera"]["min_visible_fraction"] <= 1.0:
        raise ConfigError(f"camera.min_visible_fraction: must lie in (0, 1], got {raw['camera']['min_visible_fraction']}")
    _positive(raw, "noise", "amplitude_deg", strict=False)
    _positive(raw, "noise", "seed", strict=False)
    _positive(raw, "controller", "gain")
    for key in ("gain_zero", "gain_inf", "slope_zero"):
        _positive(raw, "controller", key)
    _positive(raw, "scenario", "duration")
    _positive(raw, "simulation", "time_step")
    legs = raw["controller"]["legs"]
    if len(set(legs)) != len(legs) or any(not 0 <= i <= 5 for i in legs):
        raise ConfigError(f"controller.legs: expected distinct leg indices in 0..5, got {legs}")
    if len(legs) < 3:
        raise ConfigError(f"controller.legs: at least three legs are needed (necessary condition 1), got {legs}")
    geometry = table_de_stewart(
        base_radius=r["base_radius"],
        base_half_angle_deg=r["base_half_angle_deg"],
        platform_radius=r["platform_radius"],
        platform_half_angle_deg=r["platform_half_angle_deg"],
        stroke_min=r["stroke_min"],
        stroke_max=r["stroke_max"],
        leg_radius=r["leg_radius"],
    )
    c = raw["camera"]
    camera = CameraModel(
        width=int(c["width"]),
        height=int(c["height"]),
        fx=float(c["fx"]),
        fy=float(c["fy"]),
        cx=float(c.get("cx", (c["width"] - 1) / 2.0)),
        cy=float(c.get("cy", (c["height"] - 1) / 2.0)),
        X_WC=look_at(c["position"], c["target"]),
        model_occlusions=bool(c["model_occlusions"]),
        min_visible_fraction=float(c["min_visible_fraction"]),
    )
    try:
        home = geometry.home_pose()
    except Exception as exc:  # noqa: BLE001 - reported as a config problem
        raise ConfigError(f"robot: {exc}") from None
    seen = observe_legs(geometry, camera, home).visible
    if seen.sum() < 3:
        raise ConfigError(
            f"camera: sees only {int(seen.sum())} of the six legs at the home pose "
            "(check camera.position, camera.target and the intrinsics)"
        )
    return Config(raw, geometry, camera, source)


def load_config(path: str | Path | None = None) -> Config:
    """The configuration from `path` (TOML) over the defaults, or the defaults alone."""
    if path is None:
        return merge_and_validate({})
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read configuration {path}: {exc.strerror}") from None
    try:
        user = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
    return merge_and_validate(user, str(path))
