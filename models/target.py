"""A target on the platform seen by the fixed camera, and its pose by PnP (OpenCV `solvePnP`).

The end-effector visual servoing of the 2006 paper's Section I-2 ([22]-[24]): the camera measures the
pose of a target rigidly attached to the platform, here a few points given in the platform frame E.
Image noise uses the paper's model (Section VI-A) on each point's bearing (its unit viewing ray), so
one amplitude in degrees means the same for legs and target.
"""
from __future__ import annotations

import cv2
import numpy as np

from legvision.models.camera import CameraModel
from legvision.models.errors import ConfigError, KinematicsError, VisibilityError
from legvision.models.noise import perturb_unit_vectors
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec, rotvec_from_rotation

MIN_TARGET_POINTS = 4


def target_points(flat) -> np.ndarray:
    """The configured target.points (x y z of each point in E) as (n, 3); ConfigError unless n >= 4 and finite."""
    values = np.asarray(flat, dtype=float).reshape(-1)
    if values.size % 3 != 0:
        raise ConfigError(f"target.points: expected x y z triples, got {values.size} numbers")
    points = values.reshape(-1, 3)
    if len(points) < MIN_TARGET_POINTS:
        raise ConfigError(f"target.points: PnP needs at least {MIN_TARGET_POINTS} target points, got {len(points)}")
    if not np.all(np.isfinite(points)):
        raise ConfigError("target.points: expected finite numbers")
    centred = points - points.mean(axis=0)
    if np.linalg.svd(centred, compute_uv=False)[1] < 1e-6:
        raise ConfigError("target.points: the points are collinear, their pose is not defined")
    return points


def observe_target(camera: CameraModel, X_WE: Pose, p_ET: np.ndarray, amplitude_rad: float = 0.0,
                   rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (n, 2) of the target points at platform pose X_WE and their visibility (n,) (in front, in the image).

    With noise, each point's bearing is rotated by the Section VI-A model (all n drawn whatever the visibility).
    """
    p_C = camera.X_CW.apply(X_WE.apply(p_ET))
    depth = p_C[:, 2]
    if amplitude_rad > 0.0:
        bearings = p_C / np.linalg.norm(p_C, axis=1, keepdims=True)
        p_C = perturb_unit_vectors(bearings, amplitude_rad, rng)
    pixels = camera.project(p_C)
    visible = (depth > 1e-9) & camera.in_image(pixels)
    return pixels, visible


def check_target_visible(camera: CameraModel, X_WE: Pose, p_ET: np.ndarray, where: str) -> None:
    """VisibilityError naming the hidden points unless the camera sees every target point at X_WE."""
    _, visible = observe_target(camera, X_WE, p_ET)
    if not visible.all():
        hidden = [int(i) for i in np.nonzero(~visible)[0]]
        raise VisibilityError(f"the camera cannot see target points {hidden} at the {where} pose "
                              "(outside the image or behind the camera; check target.points)")


def target_pose(pixels: np.ndarray, p_ET: np.ndarray, camera: CameraModel, guess: Pose | None = None) -> Pose:
    """X_CE from the pixels of the target points (n >= 4) and their model p_ET.

    Without `guess`: SQPnP (the global minimum of the reprojection error), then Levenberg-Marquardt.
    With `guess` (the previous sample's pose, as a tracker does): Levenberg-Marquardt from it, so the
    estimate stays on the same branch when two poses explain the image almost equally well.
    """
    obj = np.ascontiguousarray(p_ET, dtype=np.float64).reshape(-1, 1, 3)
    img = np.ascontiguousarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
    if len(obj) < MIN_TARGET_POINTS:
        raise KinematicsError(f"PnP needs at least {MIN_TARGET_POINTS} points, got {len(obj)}")
    if guess is None:
        ok, rvec, tvec = cv2.solvePnP(obj, img, camera.K, None, flags=cv2.SOLVEPNP_SQPNP)
        if not ok:
            raise KinematicsError("solvePnP found no pose for the target")
    else:
        rvec, tvec = rotvec_from_rotation(guess.R).reshape(3, 1), guess.p.reshape(3, 1).copy()
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, camera.K, None, rvec, tvec,
                                      (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 50, 1e-12))
    return Pose(rotation_from_rotvec(rvec.reshape(3)), tvec.reshape(3))
