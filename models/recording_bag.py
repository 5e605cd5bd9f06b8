"""The ROS 2 bag carrier of a recording (models.recording), read and written with the pure-Python `rosbags`
library (no ROS installation): MCAP or sqlite3 storage.

Topics (recording.* of the configuration): images as sensor_msgs/Image (rgb8, bgr8, rgba8, bgra8, mono8) or
sensor_msgs/CompressedImage (JPEG, PNG); sensor_msgs/CameraInfo (K, plumb-bob D; the first message is used);
sensor_msgs/JointState whose `position` holds the leg lengths (m), found by `name` (recording.joint_names).
Times are the messages' header stamps. A bag here is one .mcap or .db3 file (rosbags and `ros2 bag` read
both), or a rosbag2 folder (metadata.yaml) for reading. A mechanism recording (models.mechanism_recording) has
legvision_msgs/msg/MechanismView messages on recording.mechanism_views_topic in place of the images.
"""
from __future__ import annotations

import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from legvision.models.errors import RecordingError
from legvision.models.mechanism_recording import VIEW_MSG, VIEW_TYPE, edge_rows, make_view
from legvision.models.recording import Carrier, ImageSample, Intrinsics, JointSample, seconds
from legvision.models.recording_folder import encode_image

TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)
TYPESTORE.register(get_types_from_msg(VIEW_MSG, VIEW_TYPE))  # a mechanism recording's views; the bag stores the definition
IMAGE, COMPRESSED = "sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage"
CAMERA_INFO, JOINT_STATE = "sensor_msgs/msg/CameraInfo", "sensor_msgs/msg/JointState"
FRAME_ID = "camera"
_T = TYPESTORE.types


def _header(time_ns: int):
    return _T["std_msgs/msg/Header"](stamp=_T["builtin_interfaces/msg/Time"](sec=int(time_ns // 10**9),
                                                                          nanosec=int(time_ns % 10**9)), frame_id=FRAME_ID)


def _stamp_ns(msg) -> int:
    return int(msg.header.stamp.sec) * 10**9 + int(msg.header.stamp.nanosec)


class BagRecordingWriter(Carrier):
    """Writes one .mcap or .db3 bag file (refuses an existing one): images (or a mechanism recording's views),
    camera info, joint states named `joint_names` (default recording.joint_names)."""

    def __init__(self, path: str | Path, intrinsics: Intrinsics, rec, jpeg_quality: int = 0, joint_names=None,
                 mechanism_views: bool = False):
        self.path = Path(path)
        if self.path.exists():
            raise RecordingError(f"{self.path} exists; a recording is written to a new file")
        plugin = StoragePlugin.MCAP if self.path.suffix == ".mcap" else StoragePlugin.SQLITE3
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = Path(tempfile.mkdtemp(dir=self.path.parent, prefix=f".{self.path.name}."))
        self._bag = self._tmp / "bag"
        self._writer = Writer(self._bag, version=Writer.VERSION_LATEST, storage_plugin=plugin)
        self._writer.open()
        self.intrinsics, self.rec, self.jpeg_quality = intrinsics, rec, jpeg_quality
        self.joint_names = list(rec.joint_names if joint_names is None else joint_names)
        if mechanism_views:
            self._views = self._writer.add_connection(rec.mechanism_views_topic, VIEW_TYPE, typestore=TYPESTORE)
        else:
            image_type = COMPRESSED if jpeg_quality else IMAGE
            self._image = self._writer.add_connection(rec.image_topic, image_type, typestore=TYPESTORE)
        self._info = self._writer.add_connection(rec.camera_info_topic, CAMERA_INFO, typestore=TYPESTORE)
        self._joints = self._writer.add_connection(rec.joint_states_topic, JOINT_STATE, typestore=TYPESTORE)
        self.count = 0

    def _write(self, conn, time_ns, msg):
        self._writer.write(conn, int(time_ns), TYPESTORE.serialize_cdr(msg, conn.msgtype))

    def _first(self, time_ns: int) -> None:
        """The camera info, once, with the first image or view."""
        if self.count == 0:
            self._write(self._info, time_ns, self._camera_info(time_ns))
        self.count += 1

    def write_view(self, time_ns: int, location: int, kind: str, leg: int, group: int, view_edges: dict) -> None:
        """One view of a mechanism recording (labels 0-based, leg -1 for a pose; written 1-based)."""
        self._first(time_ns)
        rows = np.array(edge_rows(view_edges), float).reshape(-1, 5)
        ints = rows[:, :3].astype(np.uint32)
        self._write(self._views, time_ns, _T[VIEW_TYPE](header=_header(time_ns), location=location + 1, kind=kind, leg=leg + 1,
                                                       group=group + 1, point_leg=ints[:, 0].copy(), point_bar=ints[:, 1].copy(),
                                                       point_edge=ints[:, 2].copy(), x=rows[:, 3].copy(), y=rows[:, 4].copy()))

    def write_image(self, time_ns: int, rgb: np.ndarray) -> None:
        rgb = np.ascontiguousarray(rgb[..., :3])
        self._first(time_ns)
        if self.jpeg_quality:
            data, _ = encode_image(rgb, self.jpeg_quality)
            msg = _T[COMPRESSED](header=_header(time_ns), format="jpeg", data=np.frombuffer(data, np.uint8))
        else:
            h, w = rgb.shape[:2]
            msg = _T[IMAGE](header=_header(time_ns), height=h, width=w, encoding="rgb8", is_bigendian=0, step=3 * w,
                            data=rgb.reshape(-1))
        self._write(self._image, time_ns, msg)

    def write_joint_state(self, time_ns: int, q: np.ndarray) -> None:
        msg = _T[JOINT_STATE](header=_header(time_ns), name=self.joint_names,
                              position=np.asarray(q, float), velocity=np.zeros(0), effort=np.zeros(0))
        self._write(self._joints, time_ns, msg)

    def _camera_info(self, time_ns: int):
        i = self.intrinsics
        K = np.asarray(i.K, float)
        P = np.hstack([K, np.zeros((3, 1))])
        roi = _T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
        return _T[CAMERA_INFO](header=_header(time_ns), height=i.height, width=i.width, distortion_model="plumb_bob",
                               d=np.asarray(i.D, float), k=K.reshape(-1), r=np.eye(3).reshape(-1), p=P.reshape(-1),
                               binning_x=0, binning_y=0, roi=roi)

    def close(self) -> None:
        """Finish the bag and move its storage file to `path` (the rosbag2 metadata.yaml is not kept: the
        .mcap/.db3 file holds everything a reader needs)."""
        if self._writer is None:
            return
        self._writer.close()
        self._writer = None
        (storage,) = [p for p in self._bag.iterdir() if p.suffix in (".mcap", ".db3")]
        storage.replace(self.path)
        shutil.rmtree(self._tmp, ignore_errors=True)


class BagRecordingReader(Carrier):
    """Reads a bag (an .mcap/.db3 file or a rosbag2 folder); `rec` gives the topic and joint names (`joint_names`
    overrides recording.joint_names); mechanism_views: a mechanism recording (views, not images)."""

    def __init__(self, path: str | Path, rec, joint_names=None, mechanism_views: bool = False):
        self.path, self.rec = Path(path), rec
        self.joint_names = list(rec.joint_names if joint_names is None else joint_names)
        if not self.path.exists():
            raise RecordingError(f"{self.path}: no such bag")
        self.images_name, self.joint_states_name = rec.image_topic, rec.joint_states_topic
        self.views_name = rec.mechanism_views_topic
        with self._open() as reader:
            topics = {c.topic: c.msgtype for c in reader.connections}
        first = {rec.mechanism_views_topic: (VIEW_TYPE,)} if mechanism_views else {rec.image_topic: (IMAGE, COMPRESSED)}
        wanted = {**first, rec.camera_info_topic: (CAMERA_INFO,), rec.joint_states_topic: (JOINT_STATE,)}
        for topic, types in wanted.items():
            if topic not in topics:
                raise RecordingError(f"{self.path}: no topic {topic} (topics: {', '.join(sorted(topics)) or 'none'}; "
                                     "set recording.image_topic, camera_info_topic, joint_states_topic, mechanism_views_topic)")
            if topics[topic] not in types:
                raise RecordingError(f"{self.path}: topic {topic} is {topics[topic]}, expected {' or '.join(types)}")
        self.intrinsics = self._read_intrinsics()

    @contextmanager
    def _open(self):
        try:
            reader = Reader(self.path)
            reader.open()
        except Exception as exc:  # noqa: BLE001 - rosbags raises several types for unreadable files
            raise RecordingError(f"{self.path}: not a readable ROS 2 bag ({type(exc).__name__}: {exc})") from None
        try:
            yield reader
        finally:
            reader.close()

    def _messages(self, topic: str):
        """(index, deserialized message) of one topic, in the bag's order, read lazily."""
        with self._open() as reader:
            conns = [c for c in reader.connections if c.topic == topic]
            for k, (conn, _, raw) in enumerate(reader.messages(connections=conns)):
                try:
                    msg = TYPESTORE.deserialize_cdr(raw, conn.msgtype)
                except Exception as exc:  # noqa: BLE001
                    raise RecordingError(f"{topic}: message {k} cannot be deserialized ({type(exc).__name__})") from None
                yield k, conn.msgtype, msg

    def _read_intrinsics(self) -> Intrinsics:
        topic = self.rec.camera_info_topic
        for _, _, msg in self._messages(topic):
            K = np.asarray(msg.k, float).reshape(3, 3)
            D = list(np.asarray(msg.d, float))
            if msg.distortion_model not in ("plumb_bob", "") or len(D) not in (0, 4, 5):
                raise RecordingError(f"{topic}: distortion model {msg.distortion_model!r} with {len(D)} coefficients; "
                                     "only plumb_bob is supported")
            return Intrinsics.from_dict({"image_width": msg.width, "image_height": msg.height, "camera_matrix": K.tolist(),
                                         "distortion_coefficients": (D + [0.0] * 5)[:5]}, topic)
        raise RecordingError(f"{topic}: no CameraInfo message in {self.path}")

    def images(self):
        topic = self.rec.image_topic
        for k, msgtype, msg in self._messages(topic):
            yield ImageSample(k, _stamp_ns(msg), lambda m=msg, t=msgtype: _decode(m, t), topic)

    def views(self):
        """The views of a mechanism recording (models.mechanism_recording.MechanismView), in the bag's order."""
        topic = self.rec.mechanism_views_topic
        for k, _, m in self._messages(topic):
            points = zip(np.asarray(m.point_leg, int), np.asarray(m.point_bar, int), np.asarray(m.point_edge, int),
                         np.asarray(m.x, float), np.asarray(m.y, float))
            if not len(m.point_leg) == len(m.point_bar) == len(m.point_edge) == len(m.x) == len(m.y):
                raise RecordingError(f"{topic}: message {k} at {seconds(_stamp_ns(m))}: point_leg, point_bar, point_edge, x and y "
                                     "differ in length")
            yield make_view(k, _stamp_ns(m), int(m.location), m.kind, int(m.leg), int(m.group), points, topic)

    def joint_states(self):
        topic, names = self.rec.joint_states_topic, self.joint_names
        for k, _, msg in self._messages(topic):
            t = _stamp_ns(msg)
            have = list(msg.name)
            missing = [n for n in names if n not in have]
            if missing or len(msg.position) < len(have):
                raise RecordingError(f"{topic}: message {k} at {seconds(t)} has no position for joint {missing[0] if missing else have[-1]!r} "
                                     f"(names: {', '.join(have)}; set recording.joint_names)")
            pos = np.asarray(msg.position, float)
            yield JointSample(k, t, np.array([pos[have.index(n)] for n in names]))


def _decode(msg, msgtype: str) -> np.ndarray | None:
    """RGB uint8 (H, W, 3) of an Image or CompressedImage message; None when it cannot be decoded."""
    if msgtype == COMPRESSED:
        bgr = cv2.imdecode(np.asarray(msg.data, np.uint8), cv2.IMREAD_COLOR)
        return None if bgr is None else cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    channels = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1}.get(msg.encoding)
    if channels is None:
        raise RecordingError(f"encoding {msg.encoding!r} is not supported (rgb8, bgr8, rgba8, bgra8, mono8)")
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.asarray(msg.data, np.uint8)
    if step < w * channels or data.size < h * step:
        return None
    img = data[: h * step].reshape(h, step)[:, : w * channels].reshape(h, w, channels)
    code = {"bgr8": cv2.COLOR_BGR2RGB, "rgba8": cv2.COLOR_RGBA2RGB, "bgra8": cv2.COLOR_BGRA2RGB, "mono8": cv2.COLOR_GRAY2RGB}
    return np.ascontiguousarray(img) if msg.encoding == "rgb8" else cv2.cvtColor(img, code[msg.encoding])
