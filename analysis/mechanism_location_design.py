"""Designed camera locations for the 2005 method, by the Cramér–Rao bound of step 1's joint centres.

Section VI of the 2005 paper leaves "the optimal choice of poses and camera locations" open;
analysis/mechanism_design.py chooses the poses, this module the locations. While an actuator is locked, each bar's
joint centre P is a fixed point of the base; one image of the bar from location c informs P through
mechanism_design.bar_centre_information, I_C (3 x 3, in C), in the base frame W
    I_W = R_WC I_C R_WC^T,
summed over the location's images. Step 1 estimates the centres at each location on its own (eq. 4 in that
camera's frame), so a set of locations is worth the sum of its locations' own criteria: a-optimal
sum_c sum_centres trace I_c^-1 (the CRLB's mean squared joint-centre error of each location's estimates), d-optimal
-sum_c sum_centres log det I_c (analysis/calibration_design.criterion_value); the best `count` locations are the
`count` best single ones. The candidates are cameras around the mechanism's first location: its intrinsics, the
position turned about the point of the optical axis nearest the bars (azimuth about the image's up direction,
elevation about the horizontal) and moved nearer or farther, each looking at that point; the mechanism's own
locations are candidates too. A candidate is usable when it sees every observed bar in every sampled locked pose
and every sampled workspace pose within a margin of VISIBILITY_MARGIN of the image (the experiment draws its own
step-1 poses and pose set from the same distributions); the mechanism's own locations are always usable. `random`
draws `count` usable candidates. The design is computed from the simulated mechanism, as the pose design is (the
experimenter's nominal model).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from legvision.analysis.calibration_design import check_design_request, criterion_value
from legvision.analysis.mechanism_design import MIN_POSES, bar_centre_information
from legvision.models.camera import CameraModel, look_at, segments_visible
from legvision.models.errors import CalibrationError
from legvision.models.so3 import rotation_from_rotvec, unit

LOCATION_CRITERIA = ("a-optimal", "d-optimal", "random")
DISTANCE_FACTORS = (0.8, 1.0, 1.25)
AZIMUTHS_DEG = (-60.0, -30.0, 0.0, 30.0, 60.0)
ELEVATIONS_DEG = (-20.0, 0.0, 20.0)
DESIGN_IMAGES = 16  # sampled locked poses per actuator position behind each candidate's information
DESIGN_POSES = 60  # sampled workspace poses a usable candidate must see whole


@dataclass(frozen=True)
class LocationDesign:
    """How the camera locations are chosen: `criterion` among candidate_cameras' usable candidates."""

    criterion: str


def check_location_design(criterion: str, locations: int) -> LocationDesign:
    """One-line errors for an unknown criterion or a number of locations the candidate set cannot hold."""
    n = len(DISTANCE_FACTORS) * len(AZIMUTHS_DEG) * len(ELEVATIONS_DEG)
    check_design_request(criterion, locations, n, LOCATION_CRITERIA, 1, "--camera-locations",
                         "the design chooses at least one camera location", "candidate camera locations")
    return LocationDesign(criterion)


def aim_point(camera: CameraModel, points_W: np.ndarray) -> np.ndarray:
    """The point of the camera's optical axis nearest the centroid of `points_W` (n, 3)."""
    p, z = camera.X_WC.p, camera.X_WC.R[:, 2]
    return p + z * float(z @ (np.mean(points_W, axis=0) - p))


def candidate_cameras(default: CameraModel, target_W: np.ndarray) -> tuple[CameraModel, ...]:
    """The candidate locations around `default` (module docstring), all looking at target_W."""
    p, up = default.X_WC.p, -default.X_WC.R[:, 1]  # look_at's up is minus the image's y axis
    v = p - np.asarray(target_W, float)
    horizontal = unit(np.cross(up, v))
    cams = []
    for factor in DISTANCE_FACTORS:
        for azimuth in AZIMUTHS_DEG:
            for elevation in ELEVATIONS_DEG:
                R = rotation_from_rotvec(np.deg2rad(azimuth) * unit(up)) @ rotation_from_rotvec(np.deg2rad(elevation) * horizontal)
                cams.append(replace(default, X_WC=look_at(target_W + factor * (R @ v), target_W, up_W=up)))
    return tuple(cams)


VISIBILITY_MARGIN = 0.1  # of the image size on each side: the experiment's own draws are not those of the design


def _sees(cam: CameraModel, legs, radius: float, start: np.ndarray, end: np.ndarray, margin: float = 0.0) -> bool:
    """Every bar of `legs` measurable in the image shrunk by `margin` (a share of its size) on each side."""
    mx, my = int(margin * cam.width), int(margin * cam.height)
    X_CW, cam = cam.X_CW, cam.region((mx, my, cam.width - 2 * mx, cam.height - 2 * my))
    s_C, e_C = X_CW.apply(start[list(legs)]).reshape(-1, 3), X_CW.apply(end[list(legs)]).reshape(-1, 3)
    return bool(np.all(segments_visible(cam, s_C, e_C, radius)))


def location_information(cameras, legs, radius: float, locked_bars: dict, pose_bars=()) -> tuple[np.ndarray, np.ndarray]:
    """(n_cameras, n_centres, 3, 3) information on every joint centre in W from the images that see every bar of
    `legs`, and (n_cameras,) usable: every bar seen, within VISIBILITY_MARGIN, in every locked pose and every pose of
    `pose_bars`.

    locked_bars[(leg, position)] = list of (start_W, end_W), each (n_legs, m, 3): the bars in the sampled poses with
    that leg's actuator locked at that position; the centres are the starts of that leg's bars. pose_bars: the same
    for sampled workspace poses."""
    keys = list(locked_bars)
    m = next(iter(locked_bars.values()))[0][0].shape[1]
    info = np.zeros((len(cameras), len(keys) * m, 3, 3))
    usable = np.ones(len(cameras), bool)
    for c, cam in enumerate(cameras):
        R_WC, X_CW = cam.X_WC.R, cam.X_CW
        usable[c] = all(_sees(cam, legs, radius, start, end, VISIBILITY_MARGIN) for start, end in pose_bars)
        starts, ends, centres = [], [], []
        for k, key in enumerate(keys):
            leg, seen = key[0], 0
            for start, end in locked_bars[key]:
                if not _sees(cam, legs, radius, start, end):
                    usable[c] = False
                    continue
                seen += 1
                usable[c] &= _sees(cam, legs, radius, start, end, VISIBILITY_MARGIN)
                starts.append(start[leg])
                ends.append(end[leg])
                centres.extend(k * m + np.arange(m))
            usable[c] &= seen >= MIN_POSES
        if starts:
            s_C, e_C = X_CW.apply(np.concatenate(starts)), X_CW.apply(np.concatenate(ends))
            np.add.at(info[c], np.array(centres), R_WC @ bar_centre_information(s_C, e_C - s_C, radius) @ R_WC.T)
    return info, usable


def predicted_rms_mm(info: np.ndarray, amplitude_rad: float) -> float | None:
    """The CRLB's RMS joint-centre error (mm) of the estimates with information (..., n_centres, 3, 3), e.g. one per
    location, at the Section VI-A noise amplitude (a / 3 per tangent component, as
    mechanism_design.predicted_centre_rms); None without noise."""
    if not amplitude_rad > 0:
        return None
    cov = np.linalg.inv(info / (amplitude_rad / 3.0) ** 2)
    return 1e3 * float(np.sqrt(np.mean(np.trace(cov, axis1=-2, axis2=-1))))


def choose_locations(design: LocationDesign, defaults, legs, radius: float, draw_locked: Callable, draw_poses: Callable,
                     q_positions: dict, amplitude_rad: float, rng) -> tuple[tuple[CameraModel, ...], dict]:
    """`len(defaults)` camera locations among the candidates around defaults[0], and what the design found.

    draw_locked(leg, q_lock, count, rng) -> [(start_W, end_W), ...]: the bars in `count` sampled poses with that
    actuator locked; draw_poses(count, rng): the same for workspace poses; q_positions[leg] = step 1's lock positions."""
    count = len(defaults)
    locked = {(j, i): draw_locked(j, q, DESIGN_IMAGES, rng) for j in legs for i, q in enumerate(q_positions[j])}
    poses = draw_poses(DESIGN_POSES, rng)
    bars = np.concatenate([s.reshape(-1, 3) for group in locked.values() for s, _ in group])
    candidates = tuple(defaults) + candidate_cameras(defaults[0], aim_point(defaults[0], bars))
    info, usable = location_information(candidates, legs, radius, locked, poses)
    usable[:count] = True  # the mechanism's own locations: its experiment runs there
    ok = np.flatnonzero(usable)
    if len(ok) < count:
        raise CalibrationError(f"only {len(ok)} of {len(candidates)} candidate camera locations see every bar in the "
                               f"sampled poses; ask for fewer --camera-locations than {count}")
    if design.criterion == "random":
        chosen = [int(k) for k in rng.choice(ok, count, replace=False)]
    else:
        values = criterion_value(info[ok], design.criterion)
        chosen = [int(ok[k]) for k in np.argsort(values, kind="stable")[:count]]
    report = {"criterion": design.criterion, "candidates": len(candidates), "usable_candidates": int(len(ok)),
              "chosen_candidates": chosen,
              "positions_m": [[float(x) for x in candidates[k].X_WC.p] for k in chosen],
              "predicted_joint_centre_rms_mm": predicted_rms_mm(info[chosen], amplitude_rad),
              "predicted_joint_centre_rms_mm_default_locations": predicted_rms_mm(info[:count], amplitude_rad)}
    return tuple(candidates[k] for k in chosen), report
