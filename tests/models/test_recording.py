"""The recording format: lens model, both carriers' round trips, pairing in time and every defect of a real file."""
import dataclasses
import json

import cv2
import numpy as np
import pytest

from legvision.models.errors import RecordingError
from legvision.models.lens import Lens
from legvision.models.recording import Intrinsics, paired_frames
from legvision.models.recording_carriers import create_recording, open_recording

K = np.array([[60.0, 0.0, 31.7], [0.0, 62.0, 24.2], [0.0, 0.0, 1.0]])
D = (-0.21, 0.05, 0.002, -0.001, 0.01)
INTRINSICS = Intrinsics(64, 48, K, D)
MS = 10**6


def test_lens_matches_opencv_projection_and_inverts(rng):
    lens = Lens(K, D)
    ideal = rng.uniform([0, 0], [63, 47], size=(200, 2))
    normalized = np.column_stack([(ideal - K[:2, 2]) / np.diag(K)[:2], np.ones(200)])
    expected = cv2.projectPoints(normalized, np.zeros(3), np.zeros(3), K, np.array(D))[0].reshape(-1, 2)
    np.testing.assert_allclose(lens.distort(ideal), expected, atol=1e-9)
    np.testing.assert_allclose(lens.undistort(lens.distort(ideal)), ideal, atol=1e-8)


def test_distorted_image_shows_a_point_where_the_lens_puts_it():
    """A small bright square rendered at ideal pixel p (pinhole, at 2x resolution) is seen at distort(p)."""
    lens = Lens(K, D)
    p = np.array([10.3, 38.6])  # towards a corner: the lens moves it by about 1 px
    fine = np.zeros((96, 128, 3), np.uint8)
    c = 2 * p + 0.5  # pixel centres at 2x: c_2 = 2 c + 1/2
    fine[int(c[1]) - 2: int(c[1]) + 3, int(c[0]) - 2: int(c[0]) + 3] = 255
    centre_2x = np.array([int(c[0]), int(c[1])], float)  # the square's centre at 2x
    out = lens.distort_image(fine, (64, 48)).astype(float)[..., 0]
    rows, cols = np.nonzero(out > 0)
    seen = np.array([np.average(cols, weights=out[rows, cols]), np.average(rows, weights=out[rows, cols])])
    assert np.linalg.norm(lens.distort((centre_2x - 0.5) / 2) - seen) < 0.15
    assert np.linalg.norm(seen - p) > 0.8  # the test sees the distortion (7x its tolerance)


def _rec(cfg, **kw):
    return dataclasses.replace(cfg.recording, **kw)


def _write(path, rec, frames, joints):
    with create_recording(path, rec, INTRINSICS) as w:
        for t, q in joints:
            w.write_joint_state(t, q)
        for t, rgb in frames:
            w.write_image(t, rgb)


def _images(rng, n):
    return [rng.integers(0, 256, (48, 64, 3), dtype=np.uint8) for _ in range(n)]


@pytest.mark.parametrize("name", ["run.mcap", "run.db3", "run_folder"])
def test_round_trip_of_both_carriers(cfg, rng, tmp_path, name):
    images = _images(rng, 3)
    names = ("a", "b", "c", "d", "e", "f")
    rec = _rec(cfg, joint_names=names)
    q = rng.uniform(0.3, 0.5, (3, 6))
    _write(tmp_path / name, rec, [(k * 100 * MS, im) for k, im in enumerate(images)],
           [(k * 100 * MS + 2 * MS, q[k]) for k in range(3)])
    with open_recording(tmp_path / name, rec) as reader:
        assert reader.intrinsics.D == pytest.approx(D) and np.allclose(reader.intrinsics.K, K)
        frames = list(paired_frames(reader, 0.005, every_reading_needs_image=True))
    assert [f.time_ns for f in frames] == [0, 100 * MS, 200 * MS]
    assert [f.joint_time_ns for f in frames] == [2 * MS, 102 * MS, 202 * MS]
    for f in frames:
        np.testing.assert_array_equal(f.rgb, images[f.index])  # lossless (raw or PNG)
        np.testing.assert_array_equal(f.q, q[f.index])


def test_jpeg_recordings_are_lossy_but_close(cfg, tmp_path):
    smooth = np.tile(np.linspace(40, 200, 64, dtype=np.uint8)[None, :, None], (48, 1, 3))
    for name in ("j.mcap", "j_folder"):
        _write(tmp_path / name, _rec(cfg, jpeg_quality=90), [(0, smooth)], [(0, np.full(6, 0.4))])
        with open_recording(tmp_path / name, cfg.recording) as reader:
            (frame,) = paired_frames(reader, 0.005)
        assert 0 < np.abs(frame.rgb.astype(int) - smooth).max() < 12


def test_joint_names_are_mapped_by_name_not_position(cfg, rng, tmp_path):
    """A JointState listing the legs in another order still gives q in leg order 0..5."""
    writer_rec = _rec(cfg, joint_names=("l6", "l5", "l4", "l3", "l2", "l1"))
    q_written = np.arange(6) * 0.01 + 0.4
    _write(tmp_path / "r.mcap", writer_rec, [(0, _images(rng, 1)[0])], [(0, q_written)])
    reader_rec = _rec(cfg, joint_names=("l1", "l2", "l3", "l4", "l5", "l6"))
    with open_recording(tmp_path / "r.mcap", reader_rec) as reader:
        (frame,) = paired_frames(reader, 0.005)
    np.testing.assert_array_equal(frame.q, q_written[::-1])


def _folder(tmp_path, cfg, rng, n=3, image_times=None, joint_times=None):
    path = tmp_path / "rec"
    image_times = image_times or [k * 100 * MS for k in range(n)]
    joint_times = joint_times or image_times
    _write(path, cfg.recording, list(zip(image_times, _images(rng, len(image_times)))),
           [(t, np.full(6, 0.4)) for t in joint_times])
    return path


def _read_all(path, cfg, strict=False):
    got = []
    with pytest.raises(RecordingError) as err, open_recording(path, cfg.recording) as reader:
        for f in paired_frames(reader, 0.005, every_reading_needs_image=strict):
            got.append(f.index)
    return str(err.value), got


def test_missing_and_unreadable_frames_name_the_frame_and_keep_the_ones_before(cfg, rng, tmp_path):
    path = _folder(tmp_path, cfg, rng)
    (path / "images" / "000001.png").unlink()
    msg, got = _read_all(path, cfg)
    assert got == [0] and "frame 1 at 0.100000 s" in msg and "missing" in msg
    (path / "images" / "000001.png").write_bytes(b"not a png")
    msg, got = _read_all(path, cfg)
    assert got == [0] and "frame 1" in msg and "unreadable" in msg


def test_image_size_other_than_the_intrinsics(cfg, rng, tmp_path):
    path = _folder(tmp_path, cfg, rng)
    cv2.imwrite(str(path / "images" / "000002.png"), np.zeros((40, 64, 3), np.uint8))
    msg, got = _read_all(path, cfg)
    assert got == [0, 1] and "frame 2" in msg and "64x40" in msg and "64x48" in msg


def test_time_going_backwards(cfg, rng, tmp_path):
    path = _folder(tmp_path, cfg, rng, image_times=[0, 200 * MS, 100 * MS], joint_times=[0, 100 * MS, 200 * MS])
    msg, got = _read_all(path, cfg)
    assert got == [0, 1] and "backwards at message 2" in msg and "0.100000 s" in msg


def test_images_and_readings_without_a_partner_within_the_tolerance(cfg, rng, tmp_path):
    # image 1 has no reading within 5 ms (the reading is 20 ms away)
    path = _folder(tmp_path, cfg, rng, image_times=[0, 100 * MS, 200 * MS], joint_times=[0, 120 * MS, 200 * MS])
    msg, got = _read_all(path, cfg)
    assert got == [0] and "frame 1 at 0.100000 s has no encoder reading" in msg
    # a calibration set: an extra reading at 150 ms has no image
    path2 = tmp_path / "two"
    path2.mkdir()
    path = _folder(path2, cfg, rng, image_times=[0, 100 * MS, 200 * MS], joint_times=[0, 100 * MS, 150 * MS, 200 * MS])
    with open_recording(path, cfg.recording) as reader:
        assert len(list(paired_frames(reader, 0.005))) == 3  # a run: surplus readings are normal
    msg, got = _read_all(path, cfg, strict=True)
    assert got == [0, 1] and "encoder reading 2 at 0.150000 s has no image" in msg


def test_bag_without_the_expected_topics_names_them(cfg, rng, tmp_path):
    _write(tmp_path / "r.mcap", _rec(cfg, image_topic="/other/image"), [(0, _images(rng, 1)[0])], [(0, np.full(6, 0.4))])
    with pytest.raises(RecordingError, match="no topic /camera/image_raw .*/other/image"):
        open_recording(tmp_path / "r.mcap", cfg.recording)


def test_folder_without_a_joint_column_or_intrinsics(cfg, rng, tmp_path):
    path = _folder(tmp_path, cfg, rng)
    with pytest.raises(RecordingError, match="no column 'x1'"):
        with open_recording(path, _rec(cfg, joint_names=("x1", "x2", "x3", "x4", "x5", "x6"))) as reader:
            list(reader.joint_states())
    data = json.loads((path / "intrinsics.json").read_text())
    del data["camera_matrix"]
    (path / "intrinsics.json").write_text(json.dumps(data))
    with pytest.raises(RecordingError, match="intrinsics.json: not an intrinsics file"):
        open_recording(path, cfg.recording)


@pytest.mark.parametrize("field, value", [("fx", 0.0), ("fy", 0.0), ("fx", -500.0), ("width", 0), ("height", 0)])
def test_intrinsics_with_a_zero_or_negative_focal_or_size_are_refused(field, value):
    data = INTRINSICS.as_dict()
    Intrinsics.from_dict(data, "camera.json")  # the valid file loads
    if field in ("fx", "fy"):
        data["camera_matrix"][0 if field == "fx" else 1][0 if field == "fx" else 1] = value
    else:
        data[f"image_{field}"] = value
    with pytest.raises(RecordingError, match="camera.json: invalid intrinsics"):
        Intrinsics.from_dict(data, "camera.json")
