"""A robot recording: camera images, the camera's intrinsics and the encoders' leg lengths, with timestamps.

Two carriers hold it (docs/recordings.md): a ROS 2 bag (models.recording_bag: sensor_msgs/Image or
CompressedImage, CameraInfo, JointState) and a plain folder (models.recording_folder: images, two CSV files,
intrinsics.json). Both readers give the same streams, read lazily (bounded memory):

- `reader.intrinsics`: Intrinsics (size, K, plumb-bob distortion);
- `reader.images()`: ImageSample(index, time_ns, decode) in recorded order, decoded on demand;
- `reader.joint_states()`: JointSample(index, time_ns, q) with q the six leg lengths (m) in leg order.

`paired_frames` pairs each image with the encoder reading nearest in time (within a tolerance), streaming
(`paired_samples` does the same for the views of a mechanism recording, models.mechanism_recording),
and turns every defect of a real file into a RecordingError naming the topic, frame or time: a missing or
unreadable image, an image of another size than the intrinsics, a time going backwards, an image without
an encoder reading (and, for a calibration set, an encoder reading without an image).
A simulated recording also has its ground truth beside it (`truth_path`): never read by the pipeline,
only to score it.
"""
from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from legvision.models.errors import RecordingError
from legvision.models.io import read_json
from legvision.models.lens import Lens

BAG_SUFFIXES = (".mcap", ".db3")


@dataclass(frozen=True)
class Intrinsics:
    """Image size, camera matrix K (3, 3) and plumb-bob coefficients D = (k1, k2, p1, p2, k3)."""

    width: int
    height: int
    K: np.ndarray
    D: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)

    @property
    def lens(self) -> Lens:
        return Lens(np.asarray(self.K, float), tuple(float(d) for d in self.D))

    def as_dict(self) -> dict:
        """The intrinsics file (ROS camera_info names): image_width, image_height, camera_matrix, distortion."""
        return {"image_width": int(self.width), "image_height": int(self.height),
                "camera_matrix": np.asarray(self.K, float).tolist(), "distortion_model": "plumb_bob",
                "distortion_coefficients": [float(d) for d in self.D]}

    @classmethod
    def from_dict(cls, data: dict, source: str) -> Intrinsics:
        try:
            K = np.array(data["camera_matrix"], dtype=float).reshape(3, 3)
            D = [float(d) for d in data.get("distortion_coefficients", [0.0] * 5)]
            width, height = int(data["image_width"]), int(data["image_height"])
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise RecordingError(f"{source}: not an intrinsics file ({type(exc).__name__}: {exc})") from None
        model = data.get("distortion_model", "plumb_bob")
        if model != "plumb_bob" or len(D) not in (4, 5, 8):
            raise RecordingError(f"{source}: distortion model {model!r} with {len(D)} coefficients; "
                                 "only plumb_bob (k1, k2, p1, p2[, k3]) is supported")
        if any(D[5:]):
            raise RecordingError(f"{source}: rational distortion coefficients k4..k6 are not supported")
        D = (D + [0.0])[:5]
        if not (np.all(np.isfinite(K)) and K[0, 0] > 0 and K[1, 1] > 0 and width > 0 and height > 0):
            raise RecordingError(f"{source}: invalid intrinsics (K = {K.tolist()}, size {width}x{height})")
        return cls(width, height, K, tuple(D))


def load_intrinsics(path: str | Path) -> Intrinsics:
    return Intrinsics.from_dict(read_json(path, "intrinsics file"), str(path))


class Carrier:
    """What the carriers' readers and writers share: close() (nothing to release by default) and `with`."""

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


@dataclass(frozen=True)
class ImageSample:
    """One recorded image: its position in the stream, its stamp and how to decode it (-> RGB uint8 (H, W, 3))."""

    index: int
    time_ns: int
    decode: Callable[[], np.ndarray]
    where: str  # the topic or file, for messages


@dataclass(frozen=True)
class JointSample:
    index: int
    time_ns: int
    q: np.ndarray  # (6,) leg lengths, m, legs 0..5


@dataclass(frozen=True)
class Frame:
    """An image paired with its encoder reading."""

    index: int
    time_ns: int
    rgb: np.ndarray
    q: np.ndarray
    joint_time_ns: int


def seconds(time_ns: int) -> str:
    return f"{time_ns * 1e-9:.6f} s"


def _checked_times(samples, what: str):
    """The stream, refusing a stamp earlier than the previous one (non-monotonic time)."""
    last = None
    for s in samples:
        if last is not None and s.time_ns < last.time_ns:
            raise RecordingError(f"{what}: time goes backwards at message {s.index} ({seconds(s.time_ns)} after "
                                 f"{seconds(last.time_ns)})")
        last = s
        yield s


def decode_frame(sample: ImageSample, intrinsics: Intrinsics) -> np.ndarray:
    """The RGB image of `sample`, checked against the intrinsics' size; RecordingError naming it otherwise."""
    name = f"{sample.where}: frame {sample.index} at {seconds(sample.time_ns)}"
    try:
        rgb = sample.decode()
    except RecordingError as exc:
        raise RecordingError(f"{name}: {exc}") from None
    except Exception as exc:  # noqa: BLE001 - any decoder failure is an unreadable frame
        raise RecordingError(f"{name} is unreadable ({type(exc).__name__}: {exc})") from None
    if rgb is None:
        raise RecordingError(f"{name} is unreadable (cannot be decoded)")
    if rgb.shape[:2] != (intrinsics.height, intrinsics.width):
        raise RecordingError(f"{name} is {rgb.shape[1]}x{rgb.shape[0]}, the intrinsics say "
                             f"{intrinsics.width}x{intrinsics.height}")
    return rgb


def paired_samples(samples, reader, tolerance_s: float, every_reading_needs_sample: bool = False,
                   what: str = "frame") -> Iterator[tuple]:
    """(sample, JointSample): each sample of the stream `samples` (index, time_ns, where: images, or a mechanism
    recording's views) with the encoder reading nearest in time within `tolerance_s`, streamed in time order.

    every_reading_needs_sample: a calibration set (one photograph per configuration): an encoder reading
    with no sample within the tolerance is an error too. Pairs yielded before an error stay valid:
    a caller keeps what it processed, then reports the error.
    """
    tol = int(round(tolerance_s * 1e9))
    joints = _checked_times(reader.joint_states(), reader.joint_states_name)
    window: deque = deque()  # [JointSample, matched]
    pending = next(joints, None)
    noun = "image" if what == "frame" else what

    def drop(reading, matched):
        if every_reading_needs_sample and not matched:
            raise RecordingError(f"{reader.joint_states_name}: encoder reading {reading.index} at {seconds(reading.time_ns)} "
                                 f"has no {noun} within {tolerance_s:g} s")

    for s in _checked_times(samples, reader.images_name if what == "frame" else reader.views_name):
        while pending is not None and pending.time_ns <= s.time_ns + tol:
            window.append([pending, False])
            pending = next(joints, None)
        while window and window[0][0].time_ns < s.time_ns - tol:
            drop(*window.popleft())
        if not window:
            raise RecordingError(f"{s.where}: {what} {s.index} at {seconds(s.time_ns)} has no encoder reading "
                                 f"({reader.joint_states_name}) within {tolerance_s:g} s")
        best = min(window, key=lambda w: abs(w[0].time_ns - s.time_ns))
        best[1] = True
        yield s, best[0]
    for reading, matched in window:
        drop(reading, matched)
    while pending is not None:
        drop(pending, False)
        pending = next(joints, None)


def paired_frames(reader, tolerance_s: float, every_reading_needs_image: bool = False) -> Iterator[Frame]:
    """Each image (decoded, its size checked) with the encoder reading nearest in time: paired_samples."""
    for img, joint in paired_samples(reader.images(), reader, tolerance_s, every_reading_needs_image):
        yield Frame(img.index, img.time_ns, decode_frame(img, reader.intrinsics), joint.q, joint.time_ns)


def is_bag(path: str | Path) -> bool:
    """A ROS 2 bag: an .mcap or .db3 file, or a rosbag2 folder (metadata.yaml)."""
    path = Path(path)
    return path.suffix in BAG_SUFFIXES or (path / "metadata.yaml").is_file()


def truth_path(path: str | Path) -> Path:
    """The ground-truth side file of a simulated recording: DIR/truth.json, or FILE.truth.json beside a bag file."""
    path = Path(path)
    if path.suffix in BAG_SUFFIXES:
        return path.with_suffix(".truth.json")
    return path / "truth.json" if not (path / "metadata.yaml").is_file() else path.with_name(path.name + ".truth.json")


def load_truth(path: str | Path) -> dict | None:
    """The ground truth of a simulated recording, or None (a real one)."""
    p = truth_path(path)
    return read_json(p, "ground truth") if p.is_file() else None
