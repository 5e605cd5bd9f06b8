"""The leg cameras of a closed loop and their observation of the legs: one camera or several (issue 11).

`add_leg_cameras` adds every configured camera (geometric `LegCamera` or rendered RgbdSensor + tracker on
the one VTK render engine), and what turns their edges into leg directions in C0:

- one healthy camera: `LegDirectionEstimator` (eq. 17), today's loop unchanged;
- several cameras (or fault injection): a `FrameGrabber` per camera (its latest frame and time stamp,
  dark/frozen faults) and `MultiCameraLegFusion` (edges of the fresh cameras fused in C0).

Camera k draws its noise from its own stream: seed for camera 0 (the single-camera runs are unchanged),
SeedSequence([seed, k]) for the others.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from legvision.diagrams.rendered_camera import add_rendered_leg_camera
from legvision.models.calibration_problem import noise_sigma
from legvision.models.errors import ConfigError
from legvision.systems.frame_grabber import GRAB_DELAY_S, FrameGrabber
from legvision.systems.leg_camera import LegCamera
from legvision.systems.leg_direction_estimator import LegDirectionEstimator
from legvision.systems.multi_camera_fusion import MultiCameraLegFusion

KINDS = ("geometric", "rendered")
# LegCamera samples this long after k / rate (+ phase): strictly after the plant step of the same tick.
GEOMETRIC_SAMPLE_DELAY_S = 1e-5
# Edge sigma assumed for a rendered camera's edges without a tracker uncertainty (docs/image_loop.md: 0.03 deg amplitude).
RENDERED_SIGMA_RAD = noise_sigma(np.deg2rad(0.03))
# Default age limit of a camera's frame, in periods of that camera.
MAX_AGE_PERIODS = 1.5
# Camera k samples (and its frame is grabbed) k times this later than camera 0: Drake may skip one of two periodic
# events of different rates that meet at one instant up to rounding (measured: a 25 Hz camera beside a 50 Hz one
# lost its frame of 0.32 s when both were sampled 1e-5 s after the tick).
STAGGER_S = 1e-6


def camera_kinds(cfg, camera: str | None = None) -> list[str]:
    """Each camera's kind: `camera` for all ("geometric" or "rendered", the CLI's --camera) or as configured."""
    if camera is not None and camera not in KINDS:
        raise ConfigError(f"camera must be one of {', '.join(KINDS)}, got {camera!r}")
    return [camera or c.kind for c in cfg.cameras]


def camera_rate(c, kind: str) -> float:
    return c.rendered_rate_hz if kind == "rendered" else c.rate_hz


def camera_seed(seed: int, k: int) -> int:
    """Camera k's noise seed: `seed` for camera 0, an independent stream for the others."""
    return int(seed) if k == 0 else int(np.random.SeedSequence([int(seed), k]).generate_state(1, np.uint32)[0])


def needs_fusion(cfg) -> bool:
    c = cfg.camera_settings
    return len(cfg.cameras) > 1 or any(v is not None for v in (c.dark_after_s, c.frozen_after_s, c.max_sample_age_s))


def true_camera_rotations(cfg) -> np.ndarray:
    """(K, 3, 3) R_C0Ck of the configured cameras (identity first)."""
    R_C0W = cfg.camera.X_CW.R
    return np.stack([R_C0W @ m.X_WC.R for m in cfg.camera_models])


@dataclass
class LegCameras:
    """Handles of the cameras in a diagram: per camera its kind, LegCamera (geometric) or RenderedLegCamera (rendered),
    its FrameGrabber (several cameras); the estimator or fusion and its outputs; every port worth logging."""

    kinds: list
    geometric: list
    rendered: list
    grabbers: list
    estimator: object
    rate_hz: float  # camera 0's rate: the controller's
    logged: dict = field(default_factory=dict)

    @property
    def leg_directions_output(self):
        return self.estimator.GetOutputPort("leg_directions")

    @property
    def leg_validity_output(self):
        return self.estimator.GetOutputPort("leg_validity")


def add_leg_cameras(builder, hexapod, cfg, camera: str | None = None, start_pose=None, R_C0C=None) -> LegCameras:
    """Add the configured cameras and their estimator/fusion to `builder` (module docstring).

    camera: "geometric"/"rendered" for every camera, None: each camera's configured kind. R_C0C: the camera
    rotations in C0 the fusion uses (default: the true ones; a calibration's with `simulate --calibration`).
    """
    kinds = camera_kinds(cfg, camera)
    g, K = cfg.geometry, len(kinds)
    several = needs_fusion(cfg)
    geometric, rendered, outputs, logged = [], [], [], {}
    for k, (c, model, kind) in enumerate(zip(cfg.cameras, cfg.camera_models, kinds)):
        suffix = "" if k == 0 else f"_{k}"
        rate = camera_rate(c, kind)
        if kind == "geometric":
            cam = builder.AddNamedSystem(f"leg_camera{suffix}", LegCamera(
                g, model, cfg.noise_deg, rate, camera_seed(cfg.seed, k), hexapod.platform_body_index,
                phase_s=GEOMETRIC_SAMPLE_DELAY_S + k * STAGGER_S + c.phase_s))
            builder.Connect(hexapod.body_poses_output, cam.GetInputPort("body_poses"))
            geometric.append(cam)
            rendered.append(None)
            ports = {name: cam.GetOutputPort(name) for name in ("leg_edges", "leg_visibility", "leg_edges_pixels")}
        else:
            r = add_rendered_leg_camera(builder, hexapod, cfg, rate_hz=rate, start_pose=start_pose, camera=model,
                                        name_suffix=suffix, phase_s=k * STAGGER_S + c.phase_s)
            geometric.append(None)
            rendered.append(r)
            ports = {"leg_edges": r.leg_edges_output, "leg_visibility": r.leg_visibility_output,
                     "leg_edge_uncertainty": r.leg_edge_uncertainty_output}
        outputs.append(ports)
        logged.update({f"{name}{suffix}": port for name, port in ports.items()})
    rate0 = camera_rate(cfg.camera_settings, kinds[0])
    if not several:
        estimator = builder.AddNamedSystem("leg_direction_estimator", LegDirectionEstimator(g, cfg.camera))
        for name in ("leg_edges", "leg_visibility"):
            builder.Connect(outputs[0][name], estimator.GetInputPort(name))
        return LegCameras(kinds, geometric, rendered, [], estimator, rate0, logged)
    R = true_camera_rotations(cfg) if R_C0C is None else np.asarray(R_C0C, float).reshape(K, 3, 3)
    rates = [camera_rate(c, kind) for c, kind in zip(cfg.cameras, kinds)]
    max_age = [c.max_sample_age_s if c.max_sample_age_s is not None else MAX_AGE_PERIODS / rate
               for c, rate in zip(cfg.cameras, rates)]
    sigma = [max(noise_sigma(np.deg2rad(cfg.noise_deg)), 1e-9) if kind == "geometric" else RENDERED_SIGMA_RAD
             for kind in kinds]
    fusion = builder.AddNamedSystem("multi_camera_fusion", MultiCameraLegFusion(
        R, cfg.camera.X_CW.rotate(np.array([0.0, 0.0, 1.0])), max_age, sigma))
    grabbers = []
    for k, (c, ports, rate) in enumerate(zip(cfg.cameras, outputs, rates)):
        grabber = builder.AddNamedSystem(f"frame_grabber_{k}", FrameGrabber(
            rate, c.phase_s, c.dark_after_s, c.frozen_after_s, delay_s=GRAB_DELAY_S + k * STAGGER_S))
        for name, port in ports.items():
            if name != "leg_edges_pixels":
                builder.Connect(port, grabber.GetInputPort(name))
        for name in ("leg_edges", "leg_visibility", "leg_edge_uncertainty", "sample_time"):
            builder.Connect(grabber.GetOutputPort(name), fusion.GetInputPort(f"{name}_{k}"))
        grabbers.append(grabber)
    logged.update({name: fusion.GetOutputPort(name) for name in ("legs_seen_per_camera", "camera_age")})
    return LegCameras(kinds, geometric, rendered, grabbers, fusion, rate0, logged)
