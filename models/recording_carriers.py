"""Open or create a recording by its path: an .mcap/.db3 file or rosbag2 folder is a ROS 2 bag
(models.recording_bag), any other folder the plain folder carrier (models.recording_folder)."""
from __future__ import annotations

from pathlib import Path

from legvision.models.errors import RecordingError
from legvision.models.recording import BAG_SUFFIXES, Intrinsics, is_bag
from legvision.models.recording_bag import BagRecordingReader, BagRecordingWriter
from legvision.models.recording_folder import FolderRecordingReader, FolderRecordingWriter


def open_recording(path: str | Path, rec, joint_names=None, mechanism_views: bool = False):
    """A reader of the recording at `path`; `rec` is the configuration's RecordingConfig (names, tolerance),
    `joint_names` the encoders' names if not recording.joint_names; mechanism_views: a mechanism recording."""
    path = Path(path)
    if not path.exists():
        raise RecordingError(f"{path}: no such recording (an .mcap/.db3 bag, a rosbag2 folder or a recording folder)")
    names = rec.joint_names if joint_names is None else joint_names
    if is_bag(path):
        return BagRecordingReader(path, rec, names, mechanism_views)
    return FolderRecordingReader(path, names)


def create_recording(path: str | Path, rec, intrinsics: Intrinsics, joint_names=None, mechanism_views: bool = False):
    """A writer of a new recording at `path` (FILE.mcap, FILE.db3 or a folder), JPEG when rec.jpeg_quality > 0;
    mechanism_views: a mechanism recording (write_view, not write_image)."""
    path = Path(path)
    names = rec.joint_names if joint_names is None else joint_names
    if path.suffix in BAG_SUFFIXES:
        return BagRecordingWriter(path, intrinsics, rec, rec.jpeg_quality, names, mechanism_views)
    return FolderRecordingWriter(path, intrinsics, names, rec.jpeg_quality, mechanism_views)
