"""Both carriers (a ROS 2 .mcap bag, an image folder) give back what was written, into folders that do not exist yet
and beside other recordings."""
import numpy as np
import pytest

from legvision.models.config import load_config
from legvision.models.recording import Intrinsics
from legvision.models.recording_bag import BagRecordingReader, BagRecordingWriter
from legvision.models.recording_carriers import create_recording, open_recording
from legvision.models.recording_folder import FolderRecordingReader, FolderRecordingWriter

K = np.array([[60.0, 0.0, 31.5], [0.0, 62.0, 23.5], [0.0, 0.0, 1.0]])
INTRINSICS = Intrinsics(64, 48, K, (-0.2, 0.05, 0.001, -0.002, 0.01))


@pytest.mark.parametrize("name", ["run.mcap", "run"])
def test_images_and_joint_states_round_trip(tmp_path, name):
    rec = load_config().recording
    rng = np.random.default_rng(2)
    images = [rng.integers(0, 256, size=(48, 64, 3), dtype=np.uint8) for _ in range(2)]
    q = rng.uniform(0.35, 0.48, size=(3, 6))
    # Into a nested folder that does not exist yet, then into the same folder beside the first recording.
    for path in (tmp_path / "a" / "b" / name, tmp_path / "a" / "b" / f"second_{name}"):
        bag = name.endswith(".mcap")
        with create_recording(path, rec, INTRINSICS) as writer:
            assert isinstance(writer, BagRecordingWriter if bag else FolderRecordingWriter)
            for k, rgb in enumerate(images):
                writer.write_image(1000 * (k + 1), rgb)
            for k, row in enumerate(q):
                writer.write_joint_state(700 * k, row)
        with open_recording(path, rec) as reader:
            assert isinstance(reader, BagRecordingReader if bag else FolderRecordingReader)
            got = list(reader.images())
            assert [s.time_ns for s in got] == [1000, 2000] and [s.index for s in got] == [0, 1]
            for sample, rgb in zip(got, images):
                np.testing.assert_array_equal(sample.decode(), rgb)
            joints = list(reader.joint_states())
            assert [s.time_ns for s in joints] == [0, 700, 1400]
            np.testing.assert_array_equal(np.array([s.q for s in joints]), q)
            np.testing.assert_allclose(reader.intrinsics.K, K)
            assert tuple(reader.intrinsics.D) == INTRINSICS.D
