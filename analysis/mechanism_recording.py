"""Mechanism calibration recordings in and out (docs/recordings.md, models/mechanism_recording.py).

Out: `MechanismRecorder` is the `record` hook of analysis.mechanism_experiment.run: every simulated view (the
bar axes u, M of eq. 2-3 seen by camera location alpha) is written as the edge points a detector would give,
two per edge, in the pixels of the distorted image (lens of recording.distortion), with the encoders' joint
values and the labels; the simulation's truth and in-memory result beside it.

In: `calibrate_mechanism_recording` fits each recorded edge (its points undistorted with the recorded
intrinsics), recovers each bar's axis (eq. 2-3, oriented by the points' order from A_j to B_j), groups the
views per location into step 1 (locked actuators) and the pose set, checks the plan (Section IV), and runs
steps 1-4 (analysis.mechanism_identification) from the built-in a-priori model of the mechanism.
"""
from __future__ import annotations

import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from legvision.analysis import leg_calibration as lc
from legvision.analysis.identifiability import I4_COUNTS, check_plan
from legvision.analysis.mechanism_experiment import hexaglide_parameters, planar_parameters
from legvision.analysis.mechanism_identification import LocationObservations, identify_i4, identify_spatial
from legvision.models.errors import RecordingError
from legvision.models.io import write_json_atomic
from legvision.models.lens import Lens
from legvision.models.lines import cylinder_edges, plucker_from_point_direction
from legvision.models.mechanism import hexaglide_like, in_intrinsic_frames
from legvision.models.mechanism_i4 import PARAMETER_NAMES, TABLE_II_A_PRIORI, i4_mechanism
from legvision.models.mechanism_measurement import bar_axis_from_edges, orient_edges
from legvision.models.mechanism_planar import in_planar_frames, planar_4prr
from legvision.models.mechanism_translational import linear_delta, orthoglide_like
from legvision.models.recording import Intrinsics, load_truth, paired_samples, truth_path
from legvision.models.recording_carriers import create_recording, open_recording
from legvision.models.so3 import unit

NS = 10**9
SPATIAL = {"hexaglide": hexaglide_like, "delta": linear_delta, "orthoglide": orthoglide_like}


# ---------------------------------------------------------------- edges <-> pixels

def edge_points(camera, lens: Lens, u_C: np.ndarray, M_C: np.ndarray, radius: float) -> list[np.ndarray]:
    """The two edges (eq. 15-16 of the 2006 paper) of the bar of axis (u, M) as two points each, in distorted
    pixels, ordered along u (from the actuator end): the ideal edge line clipped to the image, at a quarter and
    three quarters of its chord (points a detector would find; the lens model holds inside the image)."""
    u, h_dir, h = plucker_from_point_direction(M_C, u_C)
    K = camera.K
    out = []
    for e in cylinder_edges(u, h_dir, h, radius):
        a, b, c = e @ np.linalg.inv(K)  # the edge in ideal pixels: a col + b row + c = 0
        w, hgt = camera.width - 1.0, camera.height - 1.0
        cuts = [(x, -(a * x + c) / b) for x in (0.0, w) if abs(b) > 1e-12] + [(-(b * y + c) / a, y) for y in (0.0, hgt) if abs(a) > 1e-12]
        inside = np.array([p for p in cuts if -1e-9 <= p[0] <= w + 1e-9 and -1e-9 <= p[1] <= hgt + 1e-9])
        if len(inside) < 2:
            raise RecordingError("a bar edge leaves the image: it cannot be recorded")
        x = np.linalg.solve(K, [*inside[:2].mean(axis=0), 1.0])  # a visible point (in front of C) of the edge
        along = (u[:2] - x[:2] * u[2]) * [K[0, 0], K[1, 1]]  # d/dt of its projection moving along +u, in pixels
        p0, p1 = inside[np.argmin(inside @ along)], inside[np.argmax(inside @ along)]
        out.append(lens.distort(np.array([0.75 * p0 + 0.25 * p1, 0.25 * p0 + 0.75 * p1])))
    return out


def bar_axis(K: np.ndarray, lens: Lens, edges: list[np.ndarray], radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (2)-(3) from two recorded edges (points (k, 2) in distorted pixels, from the actuator end): each edge's
    plane through C fitted to its undistorted rays, oriented with the cylinder on its negative side (the
    points' centre lies between the edges), the axis u oriented from the first points to the last."""
    K_inv = np.linalg.inv(K)
    rays = [np.c_[lens.undistort(p), np.ones(len(p))] @ K_inv.T for p in edges]
    planes = np.array([np.linalg.svd(r)[2][-1] for r in rays])
    interior = np.concatenate(rays).mean(axis=0)
    planes = orient_edges(planes[None], interior[None])
    first, last = unit(np.mean([r[0] for r in rays], axis=0)), unit(np.mean([r[-1] for r in rays], axis=0))
    u, M = bar_axis_from_edges(planes, radius, (last - first)[None])
    return u[0], M[0]


# ---------------------------------------------------------------- the built-in models

def bar_radius(name: str) -> float:
    if name == "i4":
        return i4_mechanism(TABLE_II_A_PRIORI).bar_radius
    return (planar_4prr() if name == "planar" else SPATIAL[name]())[0].bar_radius


def actuator_count(name: str) -> int:
    return 4 if name in ("i4", "planar") else (6 if name == "hexaglide" else 3)


def plan_conditions(name: str, n: int) -> dict:
    """check_plan's mechanism-specific arguments, as analysis.mechanism_experiment's run_* pass them."""
    every = tuple(range(n))
    if name == "i4":
        return {"actuator_positions": 1, "needs_transforms": False, "reduced": I4_COUNTS}
    if name == "planar":
        return {"revolute_legs": every, "planar": True}
    if name in ("delta", "orthoglide"):
        return {"universal_legs": every, "universal_legs_B": every}
    return {}


# ---------------------------------------------------------------- out

class MechanismRecorder:
    """record(sim, alpha, kind, leg, group, q, u, M) of analysis.mechanism_experiment: each view a recorded view."""

    def __init__(self, cfg, path: str | Path, mechanism: str):
        self.cfg, self.path, self.names = cfg, Path(path), cfg.recording.joint_names[:actuator_count(mechanism)]
        self.mechanism, self.writer, self.count = mechanism, None, 0

    def __call__(self, sim, alpha: int, kind: str, leg: int, group: int, q, u, M) -> None:
        cam = sim.cameras[alpha]
        if self.writer is None:
            self.intrinsics = Intrinsics(cam.width, cam.height, cam.K, tuple(self.cfg.recording.distortion))
            self.writer = create_recording(self.path, self.cfg.recording, self.intrinsics, self.names, mechanism_views=True)
        if not np.allclose(cam.K, self.intrinsics.K):
            raise RecordingError("a recording holds one camera: the camera locations must share their intrinsics")
        lens = self.intrinsics.lens
        edges = {(j, b): edge_points(cam, lens, u[s, b], M[s, b], sim.mechanism.bar_radius)
                 for s, j in enumerate(sim.observed[alpha]) for b in range(u.shape[1])}
        t = self.count * NS
        self.writer.write_joint_state(t, q)
        self.writer.write_view(t, alpha, kind, leg, group, edges)
        self.count += 1

    def finish(self, result: dict) -> Path:
        """Close the recording; the truth (and the in-memory identification) beside it (models.recording.truth_path)."""
        self.writer.close()
        params = result["parameters"]
        return write_json_atomic(truth_path(self.path), {
            "kind": "mechanism", "mechanism": self.mechanism, "parameters": {k: p["truth"] for k, p in params.items()},
            "identified_in_memory": {k: p["identified"] for k, p in params.items()},
            "distortion": list(self.cfg.recording.distortion), "result": result})


# ---------------------------------------------------------------- in

def _observations(views: dict, n: int, weight_radius: float | None = None) -> list[LocationObservations]:
    """Per location (sorted): its legs (those of its pose views), their locked views per actuator position, the pose set."""
    out = []
    for alpha in sorted({a for a, _, _, _ in views}):
        poses = sorted((g, v) for (a, kind, _, g), v in views.items() if a == alpha and kind == "pose")
        if not poses:
            raise RecordingError(f"camera location {alpha + 1} has no pose-set view (kind 'pose', steps 2-4)")
        legs = tuple(sorted({j for j, _ in poses[0][1][1]}))
        for g, (q, axes) in poses:
            if tuple(sorted({j for j, _ in axes})) != legs:
                raise RecordingError(f"camera location {alpha + 1}: pose {g + 1} shows legs {sorted({j + 1 for j, _ in axes})}, "
                                     f"its first pose {[j + 1 for j in legs]}; every view of a location shows the same legs")
        locked = []
        for j in legs:
            positions = sorted((g, v) for (a, kind, leg, g), v in views.items() if a == alpha and kind == "locked" and leg == j)
            if not positions:
                raise RecordingError(f"camera location {alpha + 1}: leg {j + 1} has no step-1 view (kind 'locked', leg {j + 1})")
            locked.append(tuple(_locked_views(j, images, weight_radius) for _, images in positions))
        q = np.array([v[0] for _, v in poses])
        u = np.array([[unit(np.mean([ax[(j, b)][0] for b in _bars(ax, j)], axis=0)) for j in legs] for _, (_, ax) in poses])
        out.append(LocationObservations(legs, tuple(locked), lc.PoseSetViews(legs, q, u)))
    return out


def _bars(axes: dict, leg: int) -> list[int]:
    return sorted(b for j, b in axes if j == leg)


def _locked_views(leg: int, images: list, weight_radius: float | None = None) -> lc.LockedActuatorViews:
    """Step 1 data of `leg` locked at one position: q from the encoders, (u, M) of its bars in each image;
    weight_radius: the centres by leg_calibration.weighted_joint_centre."""
    bars = _bars(images[0][1], leg)
    if any(_bars(ax, leg) != bars for _, ax in images):
        raise RecordingError(f"leg {leg + 1}: its locked views show different bars")
    u = np.array([[ax[(leg, b)][0] for b in bars] for _, ax in images])
    M = np.array([[ax[(leg, b)][1] for b in bars] for _, ax in images])
    return lc.LockedActuatorViews(float(np.mean([q[leg] for q, _ in images])), u, M, weight_radius)


def calibrate_mechanism_recording(cfg, name: str, path: str | Path, progress=None, weighted_centres: bool = False) -> dict:
    """Steps 1-4 of Table I on a recorded mechanism calibration (models/mechanism_recording.py) of the built-in
    mechanism `name`, from its a-priori model; with a ground-truth side file, the errors against it.
    weighted_centres: step 1's centres by leg_calibration.weighted_joint_centre instead of eq. (4)."""
    t0 = time.perf_counter()
    n, radius = actuator_count(name), bar_radius(name)
    views = defaultdict(list)  # (alpha, kind, leg, group) -> [(q, {(leg, bar): (u, M)})]; a pose group: (q, axes)
    count = 0
    with open_recording(path, cfg.recording, cfg.recording.joint_names[:n], mechanism_views=True) as reader:
        K, lens = np.asarray(reader.intrinsics.K, float), reader.intrinsics.lens
        for view, joint in paired_samples(reader.views(), reader, cfg.recording.match_tolerance_s, True, "view"):
            if any(j >= n for j, _ in view.edges) or (view.kind == "locked" and view.leg >= n):
                raise RecordingError(f"{view.name()}: the {name} has legs 1..{n}")
            axes = {key: bar_axis(K, lens, pts, radius) for key, pts in view.edges.items()}
            key = (view.location, view.kind, view.leg, view.group)
            if view.kind == "pose":
                if key in views:
                    raise RecordingError(f"{view.name()}: pose {view.group + 1} of location {view.location + 1} is recorded twice")
                views[key] = (joint.q, axes)
            else:
                views[key].append((joint.q, axes))
            count += 1
            if progress:
                progress(count)
        intrinsics = reader.intrinsics.as_dict()
    if not views:
        raise RecordingError(f"{path}: no view in the recording")
    observations = _observations(views, n, radius if weighted_centres else None)
    check_plan(n, [o.legs for o in observations], images_per_locked_actuator=min(len(p.u_C) for o in observations for l in o.locked for p in l),
               pose_set_size=min(len(o.pose_set.q) for o in observations),
               **{"actuator_positions": min(len(l) for o in observations for l in o.locked), **plan_conditions(name, n)})
    if name == "i4":
        identified, residuals = identify_i4(observations, TABLE_II_A_PRIORI)
        params = {k: {"a_priori": getattr(TABLE_II_A_PRIORI, k), "identified": getattr(identified, k)} for k in PARAMETER_NAMES}
    else:
        planar = name == "planar"
        design, p_EB = planar_4prr() if planar else SPATIAL[name]()
        prior_B, prior_EB, _, _ = (in_planar_frames if planar else in_intrinsic_frames)(design, p_EB)
        ident = identify_spatial(observations, prior_B, prior_EB, planar=planar)
        naming = planar_parameters if planar else hexaglide_parameters
        params = naming(prior_B, prior_EB, "a_priori")
        for k, v in naming(ident.base, ident.p_EB, "identified").items():
            params[k].update(v)
        residuals = ident.residuals
    result = {"mechanism": name, "input": str(path), "views": count, "camera_locations": len(observations),
              "observed_legs": [[j + 1 for j in o.legs] for o in observations], "intrinsics": intrinsics,
              "parameters": params, "joint_centre_rms_mm": 1e3 * float(np.sqrt(np.mean(residuals**2)))}
    truth = load_truth(path)
    if truth is not None and truth.get("kind") == "mechanism":
        result.update(truth_errors(params, truth))
    result["wall_time_s"] = time.perf_counter() - t0
    return result


def _is_angle(name: str) -> bool:
    return name.startswith(("w_", "phi_"))


def truth_errors(params: dict, truth: dict) -> dict:
    """The identified parameters against a simulated recording's truth (positions in mm, axis components or angles
    in mrad) and against the in-memory identification of the same simulation."""
    for k, p in params.items():
        p["truth"] = truth["parameters"][k]
    pos = [abs(p["identified"] - p["truth"]) for k, p in params.items() if not _is_angle(k)]
    ang = [abs(p["identified"] - p["truth"]) for k, p in params.items() if _is_angle(k)]
    out = {"max_parameter_error_mm": 1e3 * max(pos)}
    if ang:
        out["max_axis_error_mrad"] = 1e3 * max(ang)
    if "identified_in_memory" in truth:
        out["max_difference_from_in_memory"] = max(abs(p["identified"] - truth["identified_in_memory"][k]) for k, p in params.items())
    return out
