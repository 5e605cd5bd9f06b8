"""Open or create a recording by its path: an .mcap/.db3 file or rosbag2 folder is a ROS 2 bag
(models.recording_bag), any other folder the plain folder carrier (models.recording_folder)."""
from __future__ import annotations

from pathlib import Path

from legvision.models.errors import RecordingError
from legvision.models.recording import BAG_SUFFIXES, Intrinsics, is_bag
from legvision.models.recording_bag import BagRecordingReader, BagRecordingWriter
from legvision.models.recording_folder import FolderRecordingReader, FolderRecordingWriter


def open_recording(path: str | Path, rec):
    """A reader of the recording at `path`; `rec` is the configuration's RecordingConfig (names, tolerance)."""
    path = Path(path)
    if not path.exists():
        raise RecordingError(f"{path}: no such recording (an .mcap/.db3 bag, a rosbag2 folder or a recording folder)")
    return BagRecordingReader(path, rec) if is_bag(path) else FolderRecordingReader(path, rec.joint_names)


def create_recording(path: str | Path, rec, intrinsics: Intrinsics):
    """A writer of a new recording at `path` (FILE.mcap, FILE.db3 or a folder), JPEG when rec.jpeg_quality > 0."""
    path = Path(path)
    if path.suffix in BAG_SUFFIXES:
        return BagRecordingWriter(path, intrinsics, rec, rec.jpeg_quality)
    return FolderRecordingWriter(path, intrinsics, rec.joint_names, rec.jpeg_quality)
