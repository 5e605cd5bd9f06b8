"""Recordings in and out of the pipeline (docs/recordings.md).

Out: `RecordingSink` writes what the simulated camera and encoders produced (optionally through a lens,
recording.distortion, and JPEG, recording.jpeg_quality) to a bag or a folder (models.recording_carriers),
and the simulation's ground truth beside it. `CalibrationRecorder` is the on_frame callback of the rendered
calibration (one photograph per extremal configuration); `record_servo_run` re-renders a closed-loop run.

In: `calibrate_recording` runs eq. (39) / the refined bundle on the edges tracked in a recorded set of
configurations (each one started from the forward kinematics of its encoder lengths, as
analysis.rendered_calibration does for the simulated path); `track_recording` runs the leg-edge tracker
over a recorded run (started from the forward kinematics of the first frame's encoders), streaming its
per-frame results to CSV. Both undistort the edge points (never whole images) with the recorded intrinsics,
keep what they processed when the recording turns out to be defective, then re-raise the error.
"""
from __future__ import annotations

import csv
import dataclasses
import time
from pathlib import Path

import numpy as np

from legvision.analysis.rendered_calibration import estimate_from_tracked
from legvision.diagrams.posed_legs_scene import PosedLegsScene
from legvision.models.camera import observe_legs
from legvision.models.errors import KinematicsError, RecordingError
from legvision.models.hexapod import forward_kinematics, pose_with_equal_legs
from legvision.models.io import write_json_atomic
from legvision.models.lines import direction_from_edges
from legvision.models.occlusion import TUBE_LENGTH
from legvision.models.pose import Pose
from legvision.models.recording import Intrinsics, load_truth, paired_frames, seconds, truth_path
from legvision.models.recording_carriers import create_recording, open_recording
from legvision.models.leg_edge_tracking import LegEdgeTracking, TrackerSettings

NS = 10**9


def simulated_intrinsics(cfg) -> Intrinsics:
    """The intrinsics of the simulated camera, with the lens of recording.distortion."""
    cam = cfg.camera
    return Intrinsics(cam.width, cam.height, cam.K, tuple(cfg.recording.distortion))


def camera_from_intrinsics(cfg, intrinsics: Intrinsics):
    """The configuration's camera (its pose X_WC) with the recorded intrinsics (pinhole part; no skew)."""
    K = np.asarray(intrinsics.K, float)
    if abs(K[0, 1]) > 1e-9 * K[0, 0]:
        raise RecordingError(f"intrinsics with skew K[0][1] = {K[0, 1]:g} are not supported")
    return dataclasses.replace(cfg.camera, width=intrinsics.width, height=intrinsics.height,
                               fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2])


class RecordingTracker:
    """models.leg_edge_tracking.LegEdgeTracking with its memory held: reset(X_WE), then track(rgb) per frame."""

    def __init__(self, tracking: LegEdgeTracking):
        self.tracking, self.camera, self.memory = tracking, tracking.camera, None

    def reset(self, X_WE: Pose) -> None:
        self.memory = self.tracking.start(X_WE)

    def track(self, rgb: np.ndarray):
        self.memory, result = self.tracking.track(self.memory, rgb)
        return result


def make_tracker(cfg, intrinsics: Intrinsics) -> RecordingTracker:
    camera = camera_from_intrinsics(cfg, intrinsics)
    settings = TrackerSettings(observed_length=TUBE_LENGTH)
    lens = intrinsics.lens
    return RecordingTracker(LegEdgeTracking(cfg.geometry, camera, settings, lens=None if lens.is_identity else lens))


def _pose_dict(X: Pose) -> dict:
    return {"R": X.R, "p": X.p}


RENDER_SCALE = 2  # a lens is simulated from pinhole images rendered at twice the resolution (models.lens)


def finer_camera_config(cfg, factor: int):
    """The configuration with the camera's resolution (and focal lengths) `factor` times finer, same pixel centres."""
    c, cam = cfg.camera_settings, cfg.camera
    return cfg.with_overrides([("camera", "width", c.width * factor), ("camera", "height", c.height * factor),
                               ("camera", "fx", c.fx * factor), ("camera", "fy", c.fy * factor),
                               ("camera", "cx", cam.cx * factor + (factor - 1) / 2),
                               ("camera", "cy", cam.cy * factor + (factor - 1) / 2)])


class RecordingSink:
    """A new recording at `path` fed with platform poses and encoder lengths; lens and JPEG from cfg.recording.

    Without a lens, the image is the rendered camera's (given, or rendered here); with one, the pose is
    rendered at RENDER_SCALE times the resolution and seen through the lens (models.lens.Lens.distort_image).
    """

    def __init__(self, cfg, path: str | Path):
        self.cfg, self.path = cfg, Path(path)
        self.intrinsics = simulated_intrinsics(cfg)
        self.lens = self.intrinsics.lens
        self.writer = create_recording(self.path, cfg.recording, self.intrinsics)
        self._scene = None

    def add(self, time_ns: int, X_WE: Pose, q: np.ndarray, rgba: np.ndarray | None = None) -> None:
        if self.lens.is_identity and rgba is not None:
            image = np.asarray(rgba)[..., :3]
        else:
            image = self.lens.distort_image(self.scene.render(X_WE)[..., :3], (self.intrinsics.width, self.intrinsics.height))
        self.writer.write_joint_state(time_ns, q)
        self.writer.write_image(time_ns, image)

    @property
    def scene(self):
        if self._scene is None:
            self._scene = PosedLegsScene(self.cfg if self.lens.is_identity else finer_camera_config(self.cfg, RENDER_SCALE))
        return self._scene

    def finish(self, truth: dict) -> Path:
        """Close the recording and write its ground truth beside it (models.recording.truth_path)."""
        self.writer.close()
        return write_json_atomic(truth_path(self.path), truth)


class CalibrationRecorder:
    """on_frame(k, rgba, result) of analysis.rendered_calibration: one photograph per configuration, 1 s apart."""

    def __init__(self, cfg, path, problem, then=None):
        self.sink, self.problem, self.cfg, self.then = RecordingSink(cfg, path), problem, cfg, then

    def __call__(self, k, rgba, result) -> None:
        self.sink.add(k * NS, self.problem.X_WE[k], self.problem.q[k], rgba)
        if self.then:
            self.then(k, rgba, result)

    def finish(self) -> Path:
        p = self.problem
        return self.sink.finish({"kind": "calibration", "p_CA": p.p_CA_true, "labels": list(p.labels),
                                 "times_ns": [k * NS for k in range(p.n)], "X_WE": [_pose_dict(X) for X in p.X_WE],
                                 "distortion": list(self.cfg.recording.distortion),
                                 "jpeg_quality": self.cfg.recording.jpeg_quality})


def record_poses(cfg, times_s, poses, q, path, kind: str = "servo", progress=None) -> Path:
    """Platform poses (rendered, through the lens of cfg.recording) with their encoder lengths q (n, 6) as a
    recording at times_s, the ground truth (poses, directions u_C of eq. 17, ^cA_i) beside it."""
    sink = RecordingSink(cfg, path)
    times_ns = np.round(np.asarray(times_s, float) * NS).astype(np.int64)
    u_C = []
    for k, X in enumerate(poses):
        sink.add(int(times_ns[k]), X, np.asarray(q[k], float))
        u_C.append(observe_legs(cfg.geometry, cfg.camera, X).u_C)
        if progress:
            progress(k + 1, len(poses))
    return sink.finish({"kind": kind, "p_CA": cfg.p_CA_true, "times_ns": times_ns.tolist(),
                        "X_WE": [_pose_dict(X) for X in poses], "u_C": np.array(u_C),
                        "distortion": list(cfg.recording.distortion), "jpeg_quality": cfg.recording.jpeg_quality})


def record_servo_run(cfg, result, path, progress=None) -> Path:
    """A closed-loop run (diagrams.closed_loop result) as a recording: each logged sample re-rendered at its
    platform pose (the rendered camera's image of that pose) with the encoder lengths logged with it."""
    return record_poses(cfg, result.times, result.platform_poses, np.asarray(result.signals["leg_lengths"]), path,
                        progress=progress)


def _reset_pose(geometry, q: np.ndarray, frame) -> Pose:
    """Forward kinematics of the encoder lengths (a real or simulated robot may read a few micrometres beyond
    the nominal stroke: the stroke is not checked here)."""
    last = None
    for seed in (geometry.home_pose(), pose_with_equal_legs(geometry, geometry.q_median),
                 pose_with_equal_legs(geometry, geometry.stroke_max)):
        try:
            X = forward_kinematics(geometry, q, seed=seed, check_stroke=False).X_WE
        except KinematicsError as exc:
            last = exc
            continue
        if X.p[2] > 0:  # the platform above the base
            return X
    raise RecordingError(f"frame {frame.index} at {seconds(frame.time_ns)}: the encoder lengths "
                         f"{np.round(q, 6).tolist()} cannot be assembled ({last})")


def calibrate_recording(cfg, path, method: str, noise_deg: float, progress=None):
    """^cA_i from a recorded set of configurations (one image + one encoder reading each; eq. 39 or the refined
    bundle, analysis.rendered_calibration.estimate_from_tracked). Returns (summary, CalibrationEstimate, tracked).

    A defect of the recording (models.recording.paired_frames) stops the reading: the configurations read
    before it are calibrated when they suffice (summary["recording_error"] says what stopped), else the error is raised.
    """
    t0 = time.perf_counter()
    edges, tracked, q, times, error = [], [], [], [], None
    with open_recording(path, cfg.recording) as reader:
        core = make_tracker(cfg, reader.intrinsics)
        try:
            for frame in paired_frames(reader, cfg.recording.match_tolerance_s, every_reading_needs_image=True):
                core.reset(_reset_pose(cfg.geometry, frame.q, frame))
                res = core.track(frame.rgb)
                edges.append(res.edges)
                tracked.append(res.valid)
                q.append(frame.q)
                times.append(frame.time_ns)
                if progress:
                    progress(len(times))
        except RecordingError as exc:
            error = exc
    if error is not None and len(times) < 2:
        raise error
    edges, tracked, q = np.array(edges).reshape(-1, 6, 2, 3), np.array(tracked, bool).reshape(-1, 6), np.array(q)
    est, bundle = estimate_from_tracked(edges, tracked, q, method, cfg.geometry.leg_radius, float(np.deg2rad(noise_deg)),
                                        p_WA_design=cfg.geometry.p_WA)
    wall = time.perf_counter() - t0
    summary = {"input": str(path), "method": method, "noise_deg": float(noise_deg),
               "configurations_used": len(times), "configurations_tracked_per_leg": tracked.sum(0).tolist(),
               "configurations_with_all_legs_tracked": int(tracked.all(axis=1).sum()),
               "refined_bundle_configurations": None if bundle is None else len(bundle),
               "intrinsics": reader.intrinsics.as_dict(), "p_CA": est.p_CA, "p_CA_std": est.p_CA_std,
               "wall_time_s": wall, "recording_error": None if error is None else str(error)}
    truth = load_truth(path)
    if truth is not None and "p_CA" in truth:
        err = 1e3 * np.linalg.norm(est.p_CA - np.asarray(truth["p_CA"], float), axis=1)
        summary.update({"point_error_mm": err.tolist(), "rms_point_error_mm": float(np.sqrt(np.mean(err**2))),
                        "max_point_error_mm": float(err.max())})
    return summary, est, error


TRACK_COLUMNS = ["frame", "time_ns", "leg", "valid", "u_x", "u_y", "u_z", "h1_x", "h1_y", "h1_z", "h2_x", "h2_y", "h2_z",
                 "sigma1_rad", "sigma2_rad", "support1", "support2"]


def track_recording(cfg, path, out_dir, progress=None) -> dict:
    """The leg-edge tracker over a recorded run: DIR/tracks.csv (one row per frame and leg: validity, the direction
    u of eq. 17 in the camera frame, the edges h^e of eq. 15-16, their 1-sigma uncertainty and support), streamed,
    and DIR/track_summary.json; with a ground-truth side file, the direction errors against it (mean, p95).

    A defect of the recording stops the reading: the frames before it stay in tracks.csv and the summary, whose
    "recording_error" says what stopped; the caller reports it.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    truth = load_truth(path)
    true_u = None
    if truth is not None and "u_C" in truth:
        true_u = dict(zip(truth["times_ns"], np.asarray(truth["u_C"], float)))
    frames, valid_count, errors_deg, error = 0, np.zeros(6, int), [], None
    t0 = time.perf_counter()
    track_time = 0.0
    with open_recording(path, cfg.recording) as reader, open(out_dir / "tracks.csv", "w", newline="") as f:
        rows = csv.writer(f)
        rows.writerow(TRACK_COLUMNS)
        core = make_tracker(cfg, reader.intrinsics)
        up_C = core.camera.X_CW.rotate(np.array([0.0, 0.0, 1.0]))
        try:
            for frame in paired_frames(reader, cfg.recording.match_tolerance_s):
                if frames == 0:
                    core.reset(_reset_pose(cfg.geometry, frame.q, frame))
                t1 = time.perf_counter()
                res = core.track(frame.rgb)
                track_time += time.perf_counter() - t1
                for i in range(6):
                    u = direction_from_edges(res.edges[i, 0], res.edges[i, 1], up_C) if res.valid[i] else np.zeros(3)
                    rows.writerow([frame.index, frame.time_ns, i, int(res.valid[i]), *u, *res.edges[i].ravel(),
                                   *res.uncertainty[i], *res.support[i]])
                    if res.valid[i] and true_u is not None and frame.time_ns in true_u:
                        cos = np.clip(u @ true_u[frame.time_ns][i], -1.0, 1.0)
                        errors_deg.append(float(np.degrees(np.arccos(cos))))
                f.flush()
                valid_count += res.valid
                frames += 1
                if progress:
                    progress(frames)
        except RecordingError as exc:
            error = exc
    if frames == 0 and error is None:
        error = RecordingError(f"{path}: no image in the recording")
    wall = time.perf_counter() - t0
    summary = {"input": str(path), "frames": frames, "valid_frames_per_leg": valid_count.tolist(),
               "intrinsics": reader.intrinsics.as_dict(), "wall_time_s": wall,
               "frames_per_second": frames / wall if wall > 0 else None,
               "tracker_frames_per_second": frames / track_time if track_time > 0 else None,
               "recording_error": None if error is None else str(error)}
    if errors_deg:
        e = np.array(errors_deg)
        summary.update({"direction_error_deg_mean": float(e.mean()), "direction_error_deg_p95": float(np.percentile(e, 95)),
                        "direction_error_deg_max": float(e.max()), "direction_errors_scored": int(e.size)})
    write_json_atomic(out_dir / "track_summary.json", summary)
    if error is not None:
        raise error
    return summary
