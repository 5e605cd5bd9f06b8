"""The configuration: a typed schema of frozen dataclasses, read from TOML.

`Settings` holds one dataclass per TOML table (robot, camera, noise, controller, scenario, simulation,
recording);
each field carries its default, its unit and help (printed as the comment of `legvision info
--print-config`) and its range. `load_config(path, overrides)` reads a user file over the defaults,
applies `section.key=value` overrides (the CLI's `--set`), refuses unknown keys, wrong types and
impossible values with one ConfigError naming the key, and builds the models (`Config.geometry`,
`Config.camera`).
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Literal

import numpy as np

from legvision.models.camera import CameraModel, look_at, observe_legs
from legvision.models.errors import ConfigError
from legvision.models.gain import GainSchedule
from legvision.models.hexapod import HexapodGeometry, forward_kinematics, table_de_stewart
from legvision.models.io import read_text
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rpy


def _field(default, help: str, *, minimum: float | None = None, positive: bool = False, maximum: float | None = None,
           length: int | None = None):
    """A schema field: default, help (the TOML comment) and range (checked by `_check_range`)."""
    meta = {"help": help, "minimum": minimum, "positive": positive, "maximum": maximum, "length": length}
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class RobotConfig:
    """The DeltaLab "Table de Stewart" of Section VI of the 2006 paper (misprint corrected, see README)."""

    base_radius: float = _field(0.270, "R_b, m", positive=True)
    base_half_angle_deg: float = _field(4.25, "alpha, deg")
    platform_radius: float = _field(0.195, "R_e, m", positive=True)
    platform_half_angle_deg: float = _field(5.885, "beta, deg")
    stroke_min: float = _field(0.345, "shortest leg, m", positive=True)
    stroke_max: float = _field(0.485, "longest leg, m", positive=True)
    leg_radius: float = _field(0.02, "radius of the observed cylinder of each leg (axis through A_i), m", positive=True)
    platform_mass: float = _field(2.0, "kg, for the Drake plant", positive=True)
    max_leg_speed: float = _field(0.08, "largest leg speed of the actuators, m/s (the drive scales q_dot to it; the qp law keeps below it)",
                                  positive=True)


@dataclass(frozen=True)
class CameraConfig:
    """A leg camera: pinhole intrinsics, its pose (look-at in the base frame, or an explicit rotation), rates,
    phase, kind and the occlusion model. Several cameras: one [[camera]] table each; the first is the
    reference camera C0 in which the servo works (docs/multi_camera.md)."""

    name: str = _field("", "unique name (default: camera0, camera1, ...)")
    kind: Literal["geometric", "rendered"] = _field("geometric", "geometric: exact edges + noise model; rendered: VTK images + edge tracker")
    width: int = _field(1024, "pixels", positive=True)
    height: int = _field(768, "pixels", positive=True)
    fx: float = _field(1024.0, "focal length in pixels (4.8 mm lens of the experiment)", positive=True)
    fy: float = _field(1024.0, "focal length in pixels", positive=True)
    cx: float | None = _field(None, "principal point, pixels (default: the image centre)")
    cy: float | None = _field(None, "principal point, pixels (default: the image centre)")
    position: tuple[float, float, float] = _field((1.0, 0.0, 0.35), "optical centre in the base frame, m", length=3)
    target: tuple[float, float, float] = _field((0.0, 0.0, 0.2), "point the optical axis passes through, m", length=3)
    rotation: tuple[float, ...] | None = _field(None, "R_WC row by row (9 numbers, columns: camera x right, y down, z "
                                                "forward in the base frame); replaces target", length=9)
    rate_hz: float = _field(50.0, "geometric camera sampling rate, Hz", positive=True)
    rendered_rate_hz: float = _field(15.0, "rendered camera frame rate (the experiment's camera), Hz", positive=True)
    phase_s: float = _field(0.0, "delay of this camera's samples after k / rate, s (less than one period)", minimum=0.0)
    max_sample_age_s: float | None = _field(None, "several cameras: a sample older than this makes the camera's legs "
                                            "invalid, s (default: 1.5 periods)", positive=True)
    dark_after_s: float | None = _field(None, "fault injection: the camera sees no leg from this time on, s", minimum=0.0)
    frozen_after_s: float | None = _field(None, "fault injection: the camera stops sampling from this time on, s", minimum=0.0)
    model_occlusions: bool = _field(False, "geometric camera: flag legs hidden by other legs or the discs (docs/occlusion.md)")
    min_visible_fraction: float = _field(0.5, "with model_occlusions: share of each edge that must stay visible, in (0, 1]",
                                         positive=True, maximum=1.0)


@dataclass(frozen=True)
class NoiseConfig:
    """The edge noise of Section VI-A: each edge's unit vector rotated by a random angle about a random axis."""

    amplitude_deg: float = _field(0.0, "maximal rotation angle of each edge's unit vector, deg (at most 180)", minimum=0.0,
                                  maximum=180.0)
    seed: int = _field(0, "random seed of every draw", minimum=0)


@dataclass(frozen=True)
class ControllerConfig:
    """The leg-direction servo (eq. 28-32) and ViSP's adaptive gain."""

    gain: float = _field(1.0, "lambda of eq. (28), 1/s", positive=True)
    adaptive: bool = _field(False, "ViSP-style adaptive gain lambda(||E||_inf) instead of a constant")
    gain_zero: float = _field(4.0, "adaptive: lambda(0)", positive=True)
    gain_inf: float = _field(1.0, "adaptive: lambda(infinity)", positive=True)
    slope_zero: float = _field(30.0, "adaptive: -lambda'(0)", positive=True)
    legs: tuple[int, ...] = _field((0, 1, 2, 3, 4, 5), "legs used in the servo, 0-based (at least three, necessary condition 1)")
    use_joint_sensors: bool = _field(True, "false: q_med instead of q_i in eq. (27)")
    law: Literal["classic", "qp"] = _field("classic", "classic: eq. (31); qp: the same least squares under stroke, speed "
                                           "(and singularity) constraints, docs/constrained_servo.md")
    stroke_margin: float = _field(0.002, "qp: every leg kept this far inside [q_min, q_max], m", minimum=0.0)
    min_singularity: float = _field(0.0, "qp: lower bound on sigma_min/sigma_max of singularity_measure (0: no bound)",
                                    minimum=0.0, maximum=1.0)
    singularity_measure: Literal["N", "D_inv"] = _field("N", "qp: N = N^T of the servoed legs (eq. 29), D_inv = eq. (13)")
    qp_solver: Literal["osqp", "clarabel"] = _field("osqp", "qp: the Drake-shipped solver (docs/constrained_servo.md)")
    allow_unstable: bool = _field(False, "accept a gain the sampled loop cannot follow (lambda T >= 2, or gain_inf > "
                                         "gain_zero); such a run reports diverged unless it converges")

    def gain_schedule(self) -> GainSchedule:
        return GainSchedule(self.gain, self.adaptive, self.gain_zero, self.gain_inf, self.slope_zero)


@dataclass(frozen=True)
class ScenarioConfig:
    """Section VI-B: start with all legs at minimum length; goal = a translation along the platform z axis,
    then a rotation about its axes (roll, pitch, yaw relative to the start)."""

    goal_translation: tuple[float, float, float] = _field((0.0, 0.0, 0.10), "goal offset in the start platform frame, m", length=3)
    goal_rotation_deg: tuple[float, float, float] = _field((15.0, 0.0, 0.0), "roll, pitch, yaw of the goal relative to the start, deg", length=3)
    duration: float = _field(10.0, "simulated time, s", positive=True)
    start_translation: tuple[float, float, float] = _field((0.0, 0.0, 0.0), "start offset from the home pose "
                                                           "(all legs at q_min), in its frame, m", length=3)
    start_rotation_deg: tuple[float, float, float] = _field((0.0, 0.0, 0.0), "roll, pitch, yaw of the start "
                                                            "relative to the home pose, deg", length=3)
    converged_position_mm: float = _field(1.0, "summary 'converged': final platform position error at most this, mm", positive=True)
    converged_orientation_deg: float = _field(0.1, "summary 'converged': final orientation error at most this, deg", positive=True)
    name: str = _field("section-vi-b", "label of the scenario in summary.json (legvision simulate --scenario sets it "
                       "with its preset, docs/experiment.md)")
    goal_leg_lengths: tuple[float, ...] | None = _field(None, "goal given by its six leg lengths (forward kinematics "
                                                        "from the start), m; replaces goal_translation/_rotation_deg",
                                                        length=6)
    settled_position_mm: float = _field(0.1, "summary convergence_time_s: first time the position error stays below "
                                        "this, mm", positive=True)
    settled_orientation_deg: float | None = _field(0.01, "... and the orientation error below this, deg (unset: "
                                                   "position only)", positive=True)


@dataclass(frozen=True)
class DriveConfig:
    """The legs' position loop (docs/experiment.md). stiff: the velocity command integrated at the plant step into a
    stiff PD (kp 1e6 N/m, no force limit); analog: the experiment's analog position loop (Section VI-E), its
    setpoint moved by the integrated velocity command every 1/setpoint_rate_hz s, a weaker PD whose force saturates."""

    position_loop: Literal["stiff", "analog"] = _field("stiff", "stiff: Section VI-B's drive; analog: the experiment's")
    setpoint_rate_hz: float = _field(50.0, "analog: setpoint rate (the experiment's ~20 ms period), Hz", positive=True)
    kp_n_per_m: float = _field(2.0e4, "analog: position gain of the loop, N/m", positive=True)
    kd_ns_per_m: float = _field(400.0, "analog: velocity (damping) gain of the loop, N.s/m", minimum=0.0)
    force_limit_n: float = _field(150.0, "analog: the motor's force limit (the loop's force saturates at it), N",
                                  positive=True)


@dataclass(frozen=True)
class FrictionConfig:
    """Joint friction in each prismatic leg (docs/experiment.md): Coulomb (stick below the force, slip at it; SAP's
    regularized stiction) plus viscous, both implicit in the plant's step."""

    coulomb_n: float = _field(0.0, "Coulomb (dry) friction force of each leg, N", minimum=0.0)
    viscous_ns_per_m: float = _field(0.0, "viscous friction coefficient of each leg, N.s/m", minimum=0.0)
    stiction_speed_m_s: float = _field(1e-5, "regularization of stiction: kd = coulomb_n / this; a stuck leg creeps "
                                       "at about this speed under the Coulomb force (SAP may cap kd: 1.7x measured), m/s",
                                       positive=True)


@dataclass(frozen=True)
class TrajectoryConfig:
    """A path of desired leg directions instead of the constant goal (docs/constrained_servo.md): SE(3) geodesics
    from the start through the via-points to the goal, each timed by a minimum-jerk profile."""

    path: Literal["none", "geodesic"] = _field("none", "none: the constant goal of Section VI-B; geodesic: the timed path")
    via_points: tuple[tuple[float, ...], ...] = _field((), "poses [x, y, z (m), roll, pitch, yaw (deg)] in the start "
                                                       "frame, passed in order before the goal")
    times: tuple[float, ...] = _field((), "arrival time at each via-point and at the goal, s (empty: duration split "
                                          "by the geodesics' lengths)")
    duration: float = _field(5.0, "time to the goal when times is empty, s", positive=True)
    feed_forward: bool = _field(True, "add the target's rate u_i x du_di/dt to the servo (eq. 20 with a moving target)")
    min_rcond: float = _field(1e-3, "refuse a path where sigma_min/sigma_max of N^T or D falls below this",
                              minimum=0.0, maximum=1.0)


@dataclass(frozen=True)
class TargetConfig:
    """The target on the platform for end-effector visual servoing (legvision compare, docs/compare.md)."""

    points: tuple[float, ...] = _field(
        (0.05, -0.06, 0.03, 0.05, 0.06, 0.03, 0.05, 0.06, 0.15, 0.05, -0.06, 0.15, 0.15, -0.06, 0.03, 0.15, 0.06, 0.03),
        "target points in the platform frame E, x y z of each in turn, m (at least four; default: the corners of a "
        "12 cm square standing on the platform, facing the camera, and two points in front of it: not coplanar, "
        "so PnP has one solution, docs/compare.md)")


@dataclass(frozen=True)
class PlatformCameraConfig:
    """The camera welded to the platform, looking down at the legs (eq. 6-9; legvision compare)."""

    offset: tuple[float, float, float] = _field((0.0, 0.0, 0.25), "optical centre in the platform frame E, m "
                                                "(the optical axis points down, along -z_E)", length=3)
    focal_px: float = _field(220.0, "focal length in pixels (a wide lens: the legs spread below it)", positive=True)


@dataclass(frozen=True)
class SimulationConfig:
    """The Drake MultibodyPlant settings (a MultibodyPlantConfig, as in Drake's hardware_sim example)."""

    time_step: float = _field(0.005, "discrete MultibodyPlant step, s", positive=True)
    discrete_contact_approximation: Literal["sap"] = _field("sap", "SAP: the only solver that closes the legs' ball constraints")

    def plant_config(self):
        from pydrake.multibody.plant import MultibodyPlantConfig

        return MultibodyPlantConfig(time_step=self.time_step, discrete_contact_approximation=self.discrete_contact_approximation)


@dataclass(frozen=True)
class RecordingConfig:
    """Recordings of a real or simulated robot (docs/recordings.md): ROS 2 topic and joint names, the pairing of
    images with encoder readings, and what `--record` applies to the simulated images."""

    image_topic: str = _field("/camera/image_raw", "sensor_msgs/Image (or CompressedImage) topic")
    camera_info_topic: str = _field("/camera/camera_info", "sensor_msgs/CameraInfo topic (intrinsics, plumb-bob distortion)")
    joint_states_topic: str = _field("/joint_states", "sensor_msgs/JointState topic (positions: leg lengths, m)")
    joint_names: tuple[str, ...] = _field(("leg_1", "leg_2", "leg_3", "leg_4", "leg_5", "leg_6"),
                                          "joint names of legs 0..5 in the JointState messages (and the folder's CSV columns)",
                                          length=6)
    mechanism_views_topic: str = _field("/mechanism/bar_edges", "calibrate-mechanism --input: legvision_msgs/MechanismView "
                                        "topic (per image: location, step, bar edge points; docs/recordings.md)")
    match_tolerance_s: float = _field(0.005, "an image and an encoder reading pair when their stamps differ by at most this, s",
                                      positive=True)
    distortion: tuple[float, float, float, float, float] = _field(
        (0.0, 0.0, 0.0, 0.0, 0.0), "--record: plumb-bob k1, k2, p1, p2, k3 applied to the simulated images", length=5)
    jpeg_quality: int = _field(0, "--record: 0 = lossless PNG / raw images; 1..100 = JPEG of this quality", minimum=0,
                               maximum=100)


@dataclass(frozen=True)
class Settings:
    """The whole configuration file, one field per TOML table."""

    robot: RobotConfig = field(default_factory=RobotConfig)
    camera: tuple[CameraConfig, ...] = field(default_factory=lambda: (CameraConfig(),))  # one or more [[camera]] tables
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    drive: DriveConfig = field(default_factory=DriveConfig)
    friction: FrictionConfig = field(default_factory=FrictionConfig)
    target: TargetConfig = field(default_factory=TargetConfig)
    platform_camera: PlatformCameraConfig = field(default_factory=PlatformCameraConfig)
    recording: RecordingConfig = field(default_factory=RecordingConfig)


# --- reading values against the schema -------------------------------------------------------------------


def _check_value(key: str, value: Any, annotation: Any, meta: dict) -> Any:
    """`value` from TOML checked against the field's type (and converted: lists to tuples, ints to floats)."""
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        if value is None:
            return None
        return _check_value(key, value, next(a for a in args if a is not type(None)), meta)
    if annotation is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: expected true or false, got {value!r}")
        return value
    if annotation in (int, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{key}: expected a finite number, got {value!r}")
        if annotation is int and not isinstance(value, int):
            raise ConfigError(f"{key}: expected an integer, got {value!r}")
        return annotation(value)
    if origin is Literal:
        if value not in args:
            raise ConfigError(f"{key}: expected one of {', '.join(map(repr, args))}, got {value!r}")
        return value
    if annotation is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key}: expected a string, got {value!r}")
        return value
    if origin is tuple:
        variable = len(args) == 2 and args[1] is Ellipsis
        n = meta.get("length") or (None if variable else len(args))
        item = args[0]
        what = {int: "integers", str: "strings"}.get(item, "numbers")
        if not isinstance(value, (list, tuple)) or (n is not None and len(value) != n):
            raise ConfigError(f"{key}: expected a list of {n if n is not None else ''}{' ' if n else ''}{what}, got {value!r}")
        return tuple(_check_value(key, v, item, {}) for v in value)
    raise TypeError(f"{key}: unsupported schema type {annotation!r}")  # a schema bug, not a user error


def _check_range(key: str, value: Any, meta: dict) -> None:
    if value is None or isinstance(value, (bool, str, tuple)):
        return
    if meta.get("positive") and not value > 0:
        raise ConfigError(f"{key}: must be positive, got {value}")
    minimum = meta.get("minimum")
    if minimum is not None and value < minimum:
        bound = "non-negative" if minimum == 0 else f"at least {minimum}"
        raise ConfigError(f"{key}: must be {bound}, got {value}")
    if meta.get("maximum") is not None and value > meta["maximum"]:
        raise ConfigError(f"{key}: must be at most {meta['maximum']}, got {value}")


def _section_fields(cls) -> dict[str, dataclasses.Field]:
    return {f.name: f for f in dataclasses.fields(cls)}


def _apply_table(current, section: str, table: dict[str, Any]):
    """`current` (a section dataclass) with the keys of `table` checked and applied."""
    fields = _section_fields(type(current))
    hints = typing.get_type_hints(type(current))
    values = {}
    for key, value in table.items():
        full = f"{section}.{key}"
        if key not in fields:
            raise ConfigError(f"unknown key {full} (known: {', '.join(fields)})")
        values[key] = _check_value(full, value, hints[key], fields[key].metadata)
        _check_range(full, values[key], fields[key].metadata)
    return dataclasses.replace(current, **values)


def _apply_cameras(current: tuple[CameraConfig, ...], value: Any) -> tuple[CameraConfig, ...]:
    """[[camera]] (a list of tables) replaces the cameras; [camera] or --set camera.KEY changes camera 0,
    --set camera.K.KEY camera K."""
    if isinstance(value, list):
        if not value:
            raise ConfigError("camera: at least one camera is needed, got an empty list")
        if not all(isinstance(t, dict) for t in value):
            raise ConfigError("camera: expected [[camera]] tables")
        return tuple(_apply_table(CameraConfig(), f"camera[{k}]" if len(value) > 1 else "camera", t)
                     for k, t in enumerate(value))
    if not isinstance(value, dict):
        raise ConfigError("camera: expected a table")
    cameras = list(current)
    per_camera: dict[int, dict[str, Any]] = {}
    for key, v in value.items():
        index, dot, name = key.partition(".")
        if dot and index.isdigit():
            if int(index) >= len(cameras):
                raise ConfigError(f"camera.{key}: there are {len(cameras)} camera(s), numbered from 0")
            per_camera.setdefault(int(index), {})[name] = v
        else:
            per_camera.setdefault(0, {})[key] = v
    for k, table in per_camera.items():
        cameras[k] = _apply_table(cameras[k], "camera" if len(cameras) == 1 else f"camera[{k}]", table)
    return tuple(cameras)


def _apply(settings: Settings, user: dict[str, Any]) -> Settings:
    """`settings` with the tables of `user` applied (unknown sections and keys refused)."""
    sections = _section_fields(Settings)
    replaced = {}
    for section, table in user.items():
        if section not in sections:
            raise ConfigError(f"unknown section [{section}] (known: {', '.join(sections)})")
        current = replaced.get(section, getattr(settings, section))
        if section == "camera":
            replaced[section] = _apply_cameras(current, table)
            continue
        if not isinstance(table, dict):
            raise ConfigError(f"{section}: expected a table")
        replaced[section] = _apply_table(current, section, table)
    return dataclasses.replace(settings, **replaced)


def parse_override(text: str) -> tuple[str, str, Any]:
    """'controller.gain=2' -> ('controller', 'gain', 2); the value is read as TOML, else kept as a string."""
    key, sep, value_text = text.partition("=")
    section, dot, name = key.strip().partition(".")
    if not sep or not dot or not section or not name:
        raise ConfigError(f"--set {text!r}: expected SECTION.KEY=VALUE, for instance controller.gain=2")
    try:
        value = tomllib.loads(f"v = {value_text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = value_text.strip()
    return section, name, value


def _overrides_as_tables(overrides) -> dict[str, dict[str, Any]]:
    tables: dict[str, dict[str, Any]] = {}
    for item in overrides or ():
        section, name, value = parse_override(item) if isinstance(item, str) else item
        tables.setdefault(section, {})[name] = value
    return tables


# --- the validated configuration and its models ----------------------------------------------------------


@dataclass(frozen=True)
class Config:
    """The validated settings and the models built from them (geometry, camera), with where they came from."""

    settings: Settings
    geometry: HexapodGeometry
    camera: CameraModel  # camera 0, the reference camera C0
    source: str
    camera_models: tuple = ()  # every camera's CameraModel, camera 0 first

    @property
    def cameras(self) -> tuple[CameraConfig, ...]:
        """The [[camera]] tables, camera 0 first."""
        return self.settings.camera

    @property
    def camera_names(self) -> tuple[str, ...]:
        """Each camera's name (camera0, camera1, ... where unset)."""
        return camera_names(self.settings.camera)

    @property
    def robot(self) -> RobotConfig:
        return self.settings.robot

    @property
    def camera_settings(self) -> CameraConfig:
        """The table of camera 0."""
        return self.settings.camera[0]

    @property
    def noise(self) -> NoiseConfig:
        return self.settings.noise

    @property
    def controller(self) -> ControllerConfig:
        return self.settings.controller

    @property
    def scenario(self) -> ScenarioConfig:
        return self.settings.scenario

    @property
    def trajectory(self) -> TrajectoryConfig:
        return self.settings.trajectory

    @property
    def simulation(self) -> SimulationConfig:
        return self.settings.simulation

    @property
    def drive(self) -> DriveConfig:
        return self.settings.drive

    @property
    def friction(self) -> FrictionConfig:
        return self.settings.friction

    @property
    def target(self) -> TargetConfig:
        return self.settings.target

    @property
    def platform_camera(self) -> PlatformCameraConfig:
        return self.settings.platform_camera

    @property
    def recording(self) -> RecordingConfig:
        return self.settings.recording

    @property
    def noise_deg(self) -> float:
        return self.settings.noise.amplitude_deg

    @property
    def seed(self) -> int:
        return self.settings.noise.seed

    @cached_property
    def p_CA_true(self) -> np.ndarray:
        """The true ^cA_i (6, 3): the base attachment points in the camera frame."""
        return self.camera.X_CW.apply(self.geometry.p_WA)

    def start_pose(self) -> Pose:
        """X_WE of the start: the home pose (all legs at q_min) moved by scenario.start_translation/_rotation_deg."""
        s = self.settings.scenario
        offset = Pose(rotation_from_rpy(np.deg2rad(s.start_rotation_deg)), np.asarray(s.start_translation, dtype=float))
        return self.geometry.home_pose() @ offset

    def goal_pose(self, start: Pose | None = None) -> Pose:
        """X_WE of the goal: the start pose moved along its own z, then rotated about its own axes; or, with
        scenario.goal_leg_lengths, the forward kinematics of those lengths from the start (KinematicsError outside
        the stroke)."""
        s = self.settings.scenario
        start = start if start is not None else self.start_pose()
        if s.goal_leg_lengths is not None:
            return forward_kinematics(self.geometry, np.asarray(s.goal_leg_lengths), seed=start).X_WE
        offset = Pose(rotation_from_rpy(np.deg2rad(s.goal_rotation_deg)), np.asarray(s.goal_translation, dtype=float))
        return start @ offset

    def unstable_reason(self, rate_hz: float) -> str | None:
        """Why the gain cannot be followed by the loop sampled at `rate_hz`, or None.

        Sampled at T = 1/rate, eq. (28) gives e_{k+1} = (1 - lambda T) e_k: stable iff 0 < lambda T < 2.
        ViSP's adaptive lambda(x) = (l0 - linf) exp(-l0' x / (l0 - linf)) + linf is negative for large
        errors when linf > l0, and its largest value is l0.
        """
        k = self.controller
        if k.adaptive and k.gain_inf > k.gain_zero:
            return (f"controller.gain_inf ({k.gain_inf}) > controller.gain_zero ({k.gain_zero}): the adaptive gain turns "
                    "negative for large errors")
        lam, key = (k.gain_zero, "controller.gain_zero") if k.adaptive else (k.gain, "controller.gain")
        if lam / rate_hz >= 2.0:
            return (f"{key} = {lam} at {rate_hz:g} Hz gives lambda T = {lam / rate_hz:.3g} >= 2, the bound of the "
                    f"sampled loop (keep {key} < {2.0 * rate_hz:g})")
        return None

    def with_overrides(self, overrides) -> Config:
        """This configuration with `section.key=value` overrides (strings, or (section, key, value) triples), re-validated."""
        return build_config(_apply(self.settings, _overrides_as_tables(overrides)), self.source)

    def as_dict(self) -> dict[str, dict[str, Any]]:
        """The settings as nested plain tables (lists for tuples), for manifests and reports."""
        return to_tables(self.settings)


def _plain(table) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(table).items()}


def to_tables(settings: Settings) -> dict[str, Any]:
    """Nested plain tables; "camera" is a list of tables (one per camera)."""
    return {name: [_plain(c) for c in value] if isinstance(value, tuple) else _plain(value)
            for name in _section_fields(Settings) for value in [getattr(settings, name)]}


# An explicit camera rotation must be orthonormal with determinant +1 to this tolerance.
ROTATION_TOL = 1e-6


def camera_pose(c: CameraConfig, label: str) -> Pose:
    """X_WC of one camera table: position with target (look-at) or with an explicit rotation."""
    if c.rotation is None:
        try:
            return look_at(c.position, c.target)
        except Exception as exc:  # noqa: BLE001 - e.g. the target at the optical centre
            raise ConfigError(f"{label}.position/{label}.target: {exc}") from None
    R = np.asarray(c.rotation, dtype=float).reshape(3, 3)
    worst = float(np.max(np.abs(R.T @ R - np.eye(3))))
    if worst > ROTATION_TOL or np.linalg.det(R) < 0:
        raise ConfigError(f"{label}.rotation: not a rotation (R^T R differs from I by {worst:.2g}, "
                          f"det {np.linalg.det(R):.3g}); give an orthonormal matrix with determinant +1, row by row")
    return Pose(R, np.asarray(c.position, dtype=float))


def camera_model(c: CameraConfig, label: str = "camera") -> CameraModel:
    """The CameraModel of one camera table."""
    return CameraModel(
        width=c.width, height=c.height, fx=c.fx, fy=c.fy,
        cx=(c.width - 1) / 2.0 if c.cx is None else c.cx,
        cy=(c.height - 1) / 2.0 if c.cy is None else c.cy,
        X_WC=camera_pose(c, label), model_occlusions=c.model_occlusions, min_visible_fraction=c.min_visible_fraction,
    )


def camera_names(cameras: tuple[CameraConfig, ...]) -> tuple[str, ...]:
    return tuple(c.name or f"camera{k}" for k, c in enumerate(cameras))


def _check_cameras(cameras: tuple[CameraConfig, ...]) -> None:
    """Unique names; each phase less than one period."""
    names = camera_names(cameras)
    for name in names:
        if names.count(name) > 1:
            raise ConfigError(f"camera: two cameras are named {name!r}; camera names must be unique")
    for name, c in zip(names, cameras):
        rate = c.rendered_rate_hz if c.kind == "rendered" else c.rate_hz
        if c.phase_s >= 1.0 / rate:
            raise ConfigError(f"camera {name}: phase_s ({c.phase_s} s) must be less than one period ({1.0 / rate:.4g} s)")


def build_config(settings: Settings, source: str = "defaults") -> Config:
    """Cross-field checks and the models: geometry, camera; the camera must see three legs at home."""
    r, k = settings.robot, settings.controller
    if len(settings.camera) < 1:
        raise ConfigError("camera: at least one camera is needed")
    _check_cameras(settings.camera)
    if r.stroke_min >= r.stroke_max:
        raise ConfigError(f"robot.stroke_min ({r.stroke_min}) must be smaller than robot.stroke_max ({r.stroke_max})")
    if len(set(k.legs)) != len(k.legs) or any(not 0 <= i <= 5 for i in k.legs):
        raise ConfigError(f"controller.legs: expected distinct leg indices in 0..5, got {list(k.legs)}")
    if len(k.legs) < 3:
        raise ConfigError(f"controller.legs: at least three legs are needed (necessary condition 1), got {list(k.legs)}")
    if 2 * k.stroke_margin >= r.stroke_max - r.stroke_min:
        raise ConfigError(f"controller.stroke_margin ({k.stroke_margin} m) leaves no stroke: it must be below half of "
                          f"{r.stroke_max - r.stroke_min:.4f} m")
    tr = settings.trajectory
    for j, point in enumerate(tr.via_points):
        if len(point) != 6:
            raise ConfigError(f"trajectory.via_points[{j}]: expected [x, y, z, roll, pitch, yaw], got {list(point)}")
    if tr.times and len(tr.times) != len(tr.via_points) + 1:
        raise ConfigError(f"trajectory.times: expected {len(tr.via_points) + 1} times (one per via-point and the goal), "
                          f"got {len(tr.times)}")
    if tr.times and (tr.times[0] <= 0 or any(b <= a for a, b in zip(tr.times[:-1], tr.times[1:]))):
        raise ConfigError(f"trajectory.times: expected positive increasing times, got {list(tr.times)}")
    geometry = table_de_stewart(
        base_radius=r.base_radius,
        base_half_angle_deg=r.base_half_angle_deg,
        platform_radius=r.platform_radius,
        platform_half_angle_deg=r.platform_half_angle_deg,
        stroke_min=r.stroke_min,
        stroke_max=r.stroke_max,
        leg_radius=r.leg_radius,
    )
    _check_sampling(settings)
    _check_leg_overlap(geometry, r.leg_radius)
    several = len(settings.camera) > 1
    models = tuple(camera_model(c, f"camera[{i}]" if several else "camera") for i, c in enumerate(settings.camera))
    try:
        home = geometry.home_pose()
    except Exception as exc:  # noqa: BLE001 - reported as a config problem
        raise ConfigError(f"robot: {exc}") from None
    seen = np.any([observe_legs(geometry, m, home).visible for m in models], axis=0)
    if seen.sum() < 3:
        raise ConfigError(
            f"camera: {'the cameras together see' if several else 'sees'} only {int(seen.sum())} of the six legs "
            "at the home pose (check camera.position, camera.target and the intrinsics)"
        )
    config = Config(settings, geometry, models[0], source, models)
    unstable = config.unstable_reason(camera_rate_hz(settings.camera[0]))
    if unstable and not k.allow_unstable:
        raise ConfigError(f"{unstable}; set controller.allow_unstable = true to run it anyway")
    return config


def camera_rate_hz(c: CameraConfig) -> float:
    """The sampling rate of a camera of its kind (geometric: rate_hz; rendered: rendered_rate_hz)."""
    return c.rendered_rate_hz if c.kind == "rendered" else c.rate_hz


def _check_sampling(settings: Settings) -> None:
    """The plant step must resolve every camera period, and the run must last one period at least."""
    step, duration = settings.simulation.time_step, settings.scenario.duration
    for i, c in enumerate(settings.camera):
        key = "camera.rendered_rate_hz" if c.kind == "rendered" else "camera.rate_hz"
        key = key if len(settings.camera) == 1 else key.replace("camera.", f"camera[{i}].")
        period = 1.0 / camera_rate_hz(c)
        if step > period * (1 + 1e-9):
            raise ConfigError(f"simulation.time_step ({step} s) exceeds the camera period ({period:.4g} s = 1/{key}): "
                              "the plant would step over camera samples")
        if duration < period * (1 - 1e-9):
            raise ConfigError(f"scenario.duration ({duration} s) is shorter than one camera period ({period:.4g} s = 1/{key})")


def _check_leg_overlap(geometry: HexapodGeometry, radius: float) -> None:
    """Two legs whose axes start closer than one leg radius overlap (robot.leg_radius against the joints)."""
    for name, points in (("base", geometry.p_WA), ("platform", geometry.p_EB)):
        d = np.linalg.norm(points[:, None] - points[None], axis=-1)
        d[np.diag_indices(6)] = np.inf
        if radius > d.min():
            i, j = np.unravel_index(np.argmin(d), d.shape)
            raise ConfigError(f"robot.leg_radius ({radius} m) exceeds the distance between the {name} joints of legs "
                              f"{i} and {j} ({d.min():.4g} m): the leg cylinders would overlap")


def merge_and_validate(user: dict[str, Any], source: str = "defaults", overrides=None) -> Config:
    """The defaults with the tables of `user`, then `overrides` (`section.key=value`), validated."""
    settings = _apply(Settings(), user)
    settings = _apply(settings, _overrides_as_tables(overrides))
    return build_config(settings, source)


def load_config(path: str | Path | None = None, overrides=None) -> Config:
    """The configuration from `path` (TOML) over the defaults, or the defaults alone, then `overrides`."""
    if path is None:
        return merge_and_validate({}, overrides=overrides)
    text = read_text(path, "configuration")
    try:
        user = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
    except RecursionError:
        raise ConfigError(f"{path}: nested too deeply to be a legvision configuration") from None
    return merge_and_validate(user, str(path), overrides)


# --- the scenario presets (legvision simulate --scenario NAME) ----------------------------------------------

SCENARIOS = ("section-vi-b", "experiment")
# The experiment (Section VI-E, docs/experiment.md): the two rear legs stretched out to this far short of q_max (m).
REAR_LEG_MARGIN_M = 0.02
EXPERIMENT_SETTINGS = (
    ("scenario", "duration", 15.0),
    ("scenario", "settled_position_mm", 1.0),  # convergence_time_s: position error below 1 mm from then on
    ("scenario", "settled_orientation_deg", None),
    ("camera", "rate_hz", 15.0),  # the experiment's 15 Hz camera (rendered_rate_hz is 15 already)
    ("drive", "position_loop", "analog"),  # the analog position loop, setpoints every 20 ms
    ("friction", "coulomb_n", 20.0),
    ("friction", "viscous_ns_per_m", 50.0),
    ("controller", "adaptive", True),  # ViSP's lambda(||E||): low at init, high near convergence
    ("controller", "gain_zero", 2.0),
    ("controller", "gain_inf", 0.4),
    ("controller", "slope_zero", 20.0),
    ("noise", "amplitude_deg", 0.02),
)


def rear_legs(geometry: HexapodGeometry, camera: CameraModel) -> tuple[int, int]:
    """The two legs farthest from the camera ("rear as seen from the camera"): the largest depth z_C of their
    midpoints at the home pose, all legs retracted."""
    home = geometry.home_pose()
    middle_W = 0.5 * (geometry.p_WA + home.apply(geometry.p_EB))
    depth = camera.X_CW.apply(middle_W)[:, 2]
    first, second = np.argsort(depth)[::-1][:2]
    return tuple(sorted((int(first), int(second))))


def scenario_overrides(cfg: Config, name: str) -> list[tuple[str, str, Any]]:
    """The overrides of the preset `name` for `cfg` (its robot and camera 0): none for section-vi-b; for the
    experiment its settings and the goal: the two rear legs (`rear_legs`) at q_max - REAR_LEG_MARGIN_M, the other
    four at q_min, as in Fig. 11 (from all legs retracted to the two rear legs stretched out)."""
    if name not in SCENARIOS:
        raise ConfigError(f"unknown scenario {name!r} (known: {', '.join(SCENARIOS)})")
    if name == "section-vi-b":
        return []
    g = cfg.geometry
    goal = np.full(6, g.stroke_min)
    goal[list(rear_legs(g, cfg.camera))] = g.stroke_max - REAR_LEG_MARGIN_M
    return [("scenario", "name", name), *EXPERIMENT_SETTINGS, ("scenario", "goal_leg_lengths", tuple(goal.tolist()))]


# --- the configuration template ---------------------------------------------------------------------------


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(value)


def config_template(settings: Settings | None = None) -> str:
    """The configuration file with every key, its value and its help as a comment (`legvision info --print-config`)."""
    settings = settings or Settings()
    lines = ["# legvision configuration: copy this file, edit it, pass it with --config FILE;",
             "# or change one value on the command line: --set section.key=value.",
             "# Lengths in metres, angles in degrees, times in seconds, rates in hertz."]
    for name in _section_fields(Settings):
        value = getattr(settings, name)
        for table in value if isinstance(value, tuple) else (value,):
            header = f"[[{name}]]" if isinstance(value, tuple) else f"[{name}]"
            lines += ["", header, *(f"# {line.strip()}" for line in (type(table).__doc__ or "").strip().splitlines())]
            for f in dataclasses.fields(table):
                v = getattr(table, f.name)
                text = f"{f.name} = {_toml_value(v)}" if v is not None and v != "" else f"# {f.name} = (unset)"
                lines.append(f"{text:<40} # {f.metadata['help']}")
    return "\n".join(lines) + "\n"


DEFAULT_CONFIG_TEXT = config_template()
