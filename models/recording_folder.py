"""The folder carrier of a recording (models.recording): plain files any lab can write.

    DIR/intrinsics.json     image_width, image_height, camera_matrix (3x3), distortion_coefficients (plumb bob)
    DIR/images.csv          time_ns,file           one row per image, file relative to DIR (PNG or JPEG)
    DIR/joint_states.csv    time_ns,<joint names>  one row per encoder reading, leg lengths in m
    DIR/images/             the image files

The column names of joint_states.csv are recording.joint_names of the configuration (legs 0..5). Rows are
read and written one at a time (the writer flushes each row: an interrupted recording stays readable).
A mechanism recording (models.mechanism_recording) has views.csv and bar_edges.csv; its images.csv is empty.
"""
from __future__ import annotations

import csv
import json
from pathlib import Path

import cv2
import numpy as np

from legvision.models.errors import RecordingError
from legvision.models.mechanism_recording import FolderViewsWriter, read_folder_views
from legvision.models.recording import Carrier, ImageSample, Intrinsics, JointSample, load_intrinsics

INTRINSICS, IMAGES, JOINTS = "intrinsics.json", "images.csv", "joint_states.csv"


def encode_image(rgb: np.ndarray, jpeg_quality: int) -> tuple[bytes, str]:
    """PNG (lossless, jpeg_quality 0) or JPEG bytes of an RGB image, and the file suffix."""
    bgr = cv2.cvtColor(np.ascontiguousarray(rgb[..., :3]), cv2.COLOR_RGB2BGR)
    if jpeg_quality:
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
        suffix = ".jpg"
    else:
        ok, buf = cv2.imencode(".png", bgr)
        suffix = ".png"
    if not ok:
        raise RuntimeError("image encoding failed")
    return buf.tobytes(), suffix


class FolderRecordingWriter(Carrier):
    """Writes a recording folder (refuses an existing non-empty folder); use as a context manager."""

    def __init__(self, path: str | Path, intrinsics: Intrinsics, joint_names, jpeg_quality: int = 0, mechanism_views: bool = False):
        self.path = Path(path)
        if self.path.exists() and any(self.path.iterdir()):
            raise RecordingError(f"{self.path} exists and is not empty; a recording is written into a new folder")
        (self.path / "images").mkdir(parents=True, exist_ok=True)
        (self.path / INTRINSICS).write_text(json.dumps(intrinsics.as_dict(), indent=1) + "\n")
        self.jpeg_quality = jpeg_quality
        self._images = open(self.path / IMAGES, "w", newline="")
        self._joints = open(self.path / JOINTS, "w", newline="")
        self._image_rows, self._joint_rows = csv.writer(self._images), csv.writer(self._joints)
        self._image_rows.writerow(["time_ns", "file"])
        self._joint_rows.writerow(["time_ns", *joint_names])
        self.count = 0
        self._views = FolderViewsWriter(self.path) if mechanism_views else None
        self.write_view = self._views.write_view if mechanism_views else None

    def write_image(self, time_ns: int, rgb: np.ndarray) -> None:
        data, suffix = encode_image(rgb, self.jpeg_quality)
        name = f"images/{self.count:06d}{suffix}"
        (self.path / name).write_bytes(data)
        self._image_rows.writerow([int(time_ns), name])
        self._images.flush()
        self.count += 1

    def write_joint_state(self, time_ns: int, q: np.ndarray) -> None:
        self._joint_rows.writerow([int(time_ns), *(repr(float(v)) for v in q)])
        self._joints.flush()

    def close(self) -> None:
        self._images.close()
        self._joints.close()
        if self._views is not None:
            self._views.close()


def _rows(path: Path):
    """(line number, row) of a CSV file after its header; RecordingError if it cannot be opened."""
    try:
        f = open(path, newline="")
    except OSError as exc:
        raise RecordingError(f"cannot read {path}: {exc.strerror}") from None
    with f:
        yield from enumerate(csv.reader(f), start=1)


def _time(text: str, where: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise RecordingError(f"{where}: time_ns {text!r} is not an integer number of nanoseconds") from None


class FolderRecordingReader(Carrier):
    """Reads a recording folder; `joint_names` (recording.joint_names) are the CSV columns of legs 0..5."""

    def __init__(self, path: str | Path, joint_names):
        self.path = Path(path)
        if not self.path.is_dir():
            raise RecordingError(f"{self.path}: no such recording folder")
        self.joint_names = tuple(joint_names)
        self.intrinsics = load_intrinsics(self.path / INTRINSICS)
        self.images_name = str(self.path / IMAGES)
        self.joint_states_name = str(self.path / JOINTS)
        self.views_name = str(self.path / "views.csv")

    def views(self):
        """The views of a mechanism recording (models.mechanism_recording)."""
        return read_folder_views(self.path)

    def images(self):
        rows = _rows(self.path / IMAGES)
        header = next(rows, (1, []))[1]
        if header[:2] != ["time_ns", "file"]:
            raise RecordingError(f"{self.images_name}: expected the header time_ns,file, got {','.join(header)!r}")
        for k, (line, row) in enumerate(rows):
            if len(row) < 2:
                raise RecordingError(f"{self.images_name} line {line}: expected time_ns,file")
            file = self.path / row[1]
            yield ImageSample(k, _time(row[0], f"{self.images_name} line {line}"), lambda f=file: _read_image(f), str(file))

    def joint_states(self):
        rows = _rows(self.path / JOINTS)
        header = next(rows, (1, []))[1]
        missing = [n for n in ("time_ns", *self.joint_names) if n not in header]
        if missing:
            raise RecordingError(f"{self.joint_states_name}: no column {missing[0]!r} (columns: {','.join(header)}; "
                                 "the joint names are recording.joint_names)")
        cols = [header.index(n) for n in self.joint_names]
        t_col = header.index("time_ns")
        for k, (line, row) in enumerate(rows):
            where = f"{self.joint_states_name} line {line}"
            try:
                q = np.array([float(row[c]) for c in cols])
            except (ValueError, IndexError):
                raise RecordingError(f"{where}: expected {len(header)} numbers") from None
            if not np.all(np.isfinite(q)):
                raise RecordingError(f"{where}: leg lengths must be finite")
            yield JointSample(k, _time(row[t_col], where), q)


def _read_image(path: Path) -> np.ndarray:
    if not path.is_file():
        raise RecordingError("image file missing")
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    return None if bgr is None else cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
