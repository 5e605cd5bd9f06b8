"""Recorded calibration and tracking: the recorded path reproduces the in-memory one, the lens is undone on edge points."""
import json
import shutil

import numpy as np
import pytest

from legvision.analysis.calibration import extremal_configurations
from legvision.analysis.recordings import (
    CalibrationRecorder,
    calibrate_recording,
    make_tracker,
    record_poses,
    track_recording,
)
from legvision.analysis.rendered_calibration import estimate_from_tracked, rendered_extremal_edges
from legvision.diagrams.posed_legs_scene import PosedLegsScene
from legvision.models.camera import observe_legs
from legvision.models.config import load_config
from legvision.models.hexapod import pose_with_equal_legs
from legvision.models.recording import Intrinsics, paired_frames
from legvision.models.recording_carriers import open_recording
from legvision.models.recording_folder import INTRINSICS

SMALL = [("camera", "width", 512), ("camera", "height", 384), ("camera", "fx", 512.0), ("camera", "fy", 512.0)]
LENS = ("recording", "distortion", (-0.12, 0.03, 0.0005, -0.0005, 0.0))


@pytest.fixture(scope="module")
def small():
    return load_config(overrides=SMALL)


def test_recorded_calibration_equals_the_in_memory_rendered_one(small, tmp_path):
    """12 extremal configurations rendered once, recorded to a bag and to a folder while the in-memory path tracks
    them; calibrate_recording on each gives the same ^cA_i (same images, same tracker start: FK of the encoders)."""
    problem = extremal_configurations(small.geometry, small.camera).subset(slice(0, 12))
    bag = CalibrationRecorder(small, tmp_path / "cal.mcap", problem)
    folder = CalibrationRecorder(small, tmp_path / "cal", problem, then=bag)
    edges, tracked = rendered_extremal_edges(small, problem, PosedLegsScene(small), on_frame=folder)
    folder.finish()
    bag.finish()
    expected = estimate_from_tracked(edges, tracked, problem.q, "linear", small.geometry.leg_radius, 0.0)[0].p_CA
    for path in (tmp_path / "cal.mcap", tmp_path / "cal"):
        summary, est, error = calibrate_recording(small, path, "linear", 0.0)
        assert error is None
        np.testing.assert_allclose(est.p_CA, expected, atol=1e-9)
        assert summary["configurations_tracked_per_leg"] == tracked.sum(0).tolist()
        np.testing.assert_allclose(summary["point_error_mm"], 1e3 * np.linalg.norm(expected - problem.p_CA_true, axis=1))


def _edge_errors(cfg, path, poses):
    """Angles (deg) between the tracked and the exact edges h^e (eq. 15-16) of each frame, tracked from its pose."""
    errors = []
    with open_recording(path, cfg.recording) as reader:
        core = make_tracker(cfg, reader.intrinsics)
        for frame, X in zip(paired_frames(reader, 0.005), poses):
            core.reset(X)
            res = core.track(frame.rgb)
            obs = observe_legs(cfg.geometry, cfg.camera, X)
            for i in np.flatnonzero(res.valid & obs.visible):
                errors += [np.degrees(np.arccos(np.clip(abs(res.edges[i, s] @ obs.edges[i, s]), 0, 1))) for s in range(2)]
    return np.array(errors)


def test_lens_is_undone_on_the_edge_points(small, tmp_path):
    """Distorted frames (rendered at 2x, through the lens) tracked with the recorded plumb-bob coefficients give edges
    as accurate as pinhole frames; the same frames read as if the lens were a pinhole do not."""
    g = small.geometry
    poses = [pose_with_equal_legs(g, q) for q in (g.stroke_min, g.q_median, g.stroke_max)]
    q = [np.full(6, v) for v in (g.stroke_min, g.q_median, g.stroke_max)]
    record_poses(small, [0.0, 0.1, 0.2], poses, q, tmp_path / "pin")
    record_poses(small.with_overrides([LENS]), [0.0, 0.1, 0.2], poses, q, tmp_path / "lens")
    shutil.copytree(tmp_path / "lens", tmp_path / "ignored")
    pinhole = Intrinsics(small.camera.width, small.camera.height, small.camera.K)
    (tmp_path / "ignored" / INTRINSICS).write_text(json.dumps(pinhole.as_dict()))
    e_pin, e_lens = _edge_errors(small, tmp_path / "pin", poses), _edge_errors(small, tmp_path / "lens", poses)
    e_ignored = _edge_errors(small, tmp_path / "ignored", poses)
    assert len(e_lens) >= 0.8 * len(e_pin) > 0
    assert np.sqrt(np.mean(e_lens**2)) < 2.0 * np.sqrt(np.mean(e_pin**2)) + 0.005
    assert len(e_ignored) < 0.5 * len(e_pin) or np.sqrt(np.mean(e_ignored**2)) > 4 * np.sqrt(np.mean(e_lens**2))


def test_track_recording_writes_every_frame_and_scores_it(small, tmp_path):
    g = small.geometry
    start = g.home_pose()
    poses = [pose_with_equal_legs(g, g.stroke_min + 0.004 * k) for k in range(4)]
    q = [np.full(6, g.stroke_min + 0.004 * k) for k in range(4)]
    assert np.allclose(poses[0].p, start.p)
    record_poses(small, np.arange(4) / 15.0, poses, q, tmp_path / "run.mcap")
    s = track_recording(small, tmp_path / "run.mcap", tmp_path / "out")
    rows = (tmp_path / "out" / "tracks.csv").read_text().splitlines()
    assert len(rows) == 1 + 4 * 6 and s["frames"] == 4
    assert s["direction_errors_scored"] == sum(s["valid_frames_per_leg"]) > 12
    assert s["direction_error_deg_mean"] < 1.0 and s["frames_per_second"] > 0
