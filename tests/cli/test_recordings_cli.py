"""`track --input`, `calibrate --input`, `--record` and `intrinsics` on small generated recordings, in subprocesses:
every defect of a real file gives one line naming the topic, frame or time, exit 2, and the frames before it are kept."""
import dataclasses
import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from legvision.models.config import load_config
from legvision.models.lens import Lens
from legvision.models.recording import Intrinsics
from legvision.models.recording_bag import BagRecordingWriter

SMALL = ["--set", "camera.width=160", "--set", "camera.height=120", "--set", "camera.fx=160.0", "--set", "camera.fy=160.0"]
MS = 10**6


def _legvision(*argv, cwd):
    proc = subprocess.run([sys.executable, "-m", "legvision.cli.main", *argv], cwd=cwd, capture_output=True, text=True,
                          timeout=120)
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc


def _one_line_error(proc, command):
    lines = [line for line in proc.stderr.strip().splitlines() if not line.startswith(f"{command}: frame")]  # progress
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and lines[0].startswith(f"legvision {command}: error: "), proc.stderr
    return lines[0]


def _recording(path, image_times, joint_times, size=(160, 120)):
    """A recording folder written by hand, as a lab would: blank frames, the robot at home (legs at stroke_min)."""
    path.mkdir()
    (path / "images").mkdir()
    intr = Intrinsics(160, 120, np.array([[160.0, 0, 79.5], [0, 160.0, 59.5], [0, 0, 1]]))
    (path / "intrinsics.json").write_text(json.dumps(intr.as_dict()))
    rows = ["time_ns,file"]
    for k, t in enumerate(image_times):
        cv2.imwrite(str(path / "images" / f"{k:03d}.png"), np.full((size[1], size[0], 3), 200, np.uint8))
        rows.append(f"{t},images/{k:03d}.png")
    (path / "images.csv").write_text("\n".join(rows) + "\n")
    (path / "joint_states.csv").write_text("time_ns,leg_1,leg_2,leg_3,leg_4,leg_5,leg_6\n" +
                                           "".join(f"{t}" + ",0.345" * 6 + "\n" for t in joint_times))
    return path


TIMES = [0, 100 * MS, 200 * MS, 300 * MS]


def _damage(case, rec):
    if case == "missing":
        (rec / "images" / "002.png").unlink()
    elif case == "unreadable":
        (rec / "images" / "002.png").write_bytes(b"\x89PNG garbage")
    elif case == "size":
        cv2.imwrite(str(rec / "images" / "002.png"), np.zeros((100, 160, 3), np.uint8))


@pytest.mark.parametrize("case, images, joints, message", [
    ("missing", TIMES, TIMES, "frame 2 at 0.200000 s: image file missing"),
    ("unreadable", TIMES, TIMES, "frame 2 at 0.200000 s is unreadable"),
    ("size", TIMES, TIMES, "frame 2 at 0.200000 s is 160x100, the intrinsics say 160x120"),
    ("backwards", [0, 100 * MS, 300 * MS, 200 * MS], TIMES, "time goes backwards at message 3 (0.200000 s after 0.300000 s)"),
    ("no reading", TIMES, [0, 100 * MS, 300 * MS], "frame 2 at 0.200000 s has no encoder reading"),
])
def test_track_stops_at_a_defect_with_one_line_and_keeps_the_frames_before(tmp_path, case, images, joints, message):
    rec = _recording(tmp_path / "rec", images, joints)
    _damage(case, rec)
    proc = _legvision("track", "--input", str(rec), "--out", str(tmp_path / "out"), *SMALL, cwd=tmp_path)
    assert message in _one_line_error(proc, "track")
    kept = 3 if case == "backwards" else 2
    assert len((tmp_path / "out" / "tracks.csv").read_text().splitlines()) == 1 + 6 * kept
    summary = json.loads((tmp_path / "out" / "track_summary.json").read_text())
    assert summary["frames"] == kept and message in summary["recording_error"]


def test_calibrate_input_names_an_encoder_reading_without_image(tmp_path):
    rec = _recording(tmp_path / "rec", [0, 100 * MS], [0, 50 * MS, 100 * MS])
    proc = _legvision("calibrate", "--input", str(rec), "--out", str(tmp_path / "out"), *SMALL, cwd=tmp_path)
    assert "encoder reading 1 at 0.050000 s has no image within 0.005 s" in _one_line_error(proc, "calibrate")


def test_bag_without_the_expected_topics(tmp_path):
    rec = load_config().recording
    intr = Intrinsics(160, 120, np.array([[160.0, 0, 79.5], [0, 160.0, 59.5], [0, 0, 1]]))
    with BagRecordingWriter(tmp_path / "r.mcap", intr, dataclasses.replace(rec, joint_states_topic="/robot/joints")) as w:
        w.write_joint_state(0, np.full(6, 0.345))
        w.write_image(0, np.zeros((120, 160, 3), np.uint8))
    proc = _legvision("track", "--input", "r.mcap", "--out", "out", *SMALL, cwd=tmp_path)
    line = _one_line_error(proc, "track")
    assert "no topic /joint_states" in line and "/robot/joints" in line
    proc = _legvision("track", "--input", "r.mcap", "--out", "out", *SMALL, "--set", "recording.joint_states_topic=/robot/joints",
                      cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr  # the topic mapped in the configuration


@pytest.mark.parametrize("argv, message", [
    (["calibrate", "--input", "nowhere.mcap"], "nowhere.mcap: no such recording"),
    (["calibrate", "--record", "r.mcap"], "--record writes the rendered images: use it with --camera rendered"),
    (["simulate", "--record", "r.mcap", "--no-html"], "--record writes the rendered camera's images"),
    (["intrinsics", "--images", "none", "--checkerboard", "9by6", "--square", "0.03"], "--checkerboard: expected COLSxROWS"),
    (["intrinsics", "--images", "none", "--checkerboard", "9x6", "--square", "0.03"], "--images none: no such folder"),
])
def test_recording_flags_refuse_bad_input(tmp_path, argv, message):
    proc = _legvision(*argv, "--out", str(tmp_path / ("out.json" if argv[0] == "intrinsics" else "out")), cwd=tmp_path)
    assert message in _one_line_error(proc, argv[0])
    assert not (tmp_path / "out").exists() and not (tmp_path / "r.mcap").exists()


def test_intrinsics_recovers_a_rendered_camera(tmp_path):
    """18 rendered views of a 9x6 board through a wide lens: K within 0.5 px, k1 and k2 within 5 %, and the whole
    distortion field within 5 % of its largest displacement."""
    K = np.array([[260.0, 0.0, 161.3], [0.0, 262.0, 118.7], [0.0, 0.0, 1.0]])
    D = (-0.28, 0.09, 0.002, -0.0015, 0.0)
    camera = ["--set", "camera.width=320", "--set", "camera.height=240", "--set", "camera.fx=260.0", "--set",
              "camera.fy=262.0", "--set", "camera.cx=161.3", "--set", "camera.cy=118.7", "--set",
              f"recording.distortion=[{', '.join(map(str, D))}]"]
    proc = _legvision("intrinsics", "--images", "views", "--checkerboard", "9x6", "--square", "0.03", "--render", "18",
                      "--seed", "1", "--out", "intrinsics.json", *camera, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    got = json.loads((tmp_path / "intrinsics.json").read_text())
    Ke, De = np.array(got["camera_matrix"]), np.array(got["distortion_coefficients"])
    assert len(got["views_used"]) >= 15
    np.testing.assert_allclose(Ke[[0, 1, 0, 1], [0, 1, 2, 2]], K[[0, 1, 0, 1], [0, 1, 2, 2]], atol=0.5)
    np.testing.assert_allclose(De[:2], D[:2], rtol=0.05)
    grid = np.stack(np.meshgrid(np.linspace(0, 319, 17), np.linspace(0, 239, 13)), -1).reshape(-1, 2)
    true_shift = Lens(K, D).distort(grid) - grid
    error = Lens(Ke, tuple(De)).distort(grid) - Lens(K, D).distort(grid)
    assert np.abs(error).max() < 0.05 * np.abs(true_shift).max()
