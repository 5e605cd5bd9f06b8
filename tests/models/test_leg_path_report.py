"""What check_path reports: where it sampled the path and how it names a pose."""
import numpy as np
import pytest
from pydrake.math import RollPitchYaw

from legvision.models.leg_path import check_path, describe_pose, path_from_offsets
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rpy


def test_describe_pose_gives_the_offset_in_mm_and_roll_pitch_yaw_in_the_start_frame(cfg):
    start = cfg.geometry.home_pose()
    rpy = np.deg2rad([1.5, -2.25, 3.0])
    X = start @ Pose(RollPitchYaw(rpy).ToRotationMatrix().matrix(), [0.0123, -0.0456, 0.0789])
    assert describe_pose(X, start) == "[12.3, -45.6, 78.9] mm, [1.50, -2.25, 3.00] deg"
    np.testing.assert_allclose(rotation_from_rpy(rpy), RollPitchYaw(rpy).ToRotationMatrix().matrix(), atol=1e-15)


def test_the_path_is_sampled_at_its_start_then_at_least_50_times_per_segment_ending_on_each_via_point(cfg):
    g = cfg.geometry
    start = g.home_pose()
    path = path_from_offsets(start, [[0, 0, 0.05, 0, 0, 0], [0, 0, 0.10, 15, 0, 0]], duration=3.0)
    seconds = np.diff(path.times)
    for rate in (10.0, 100.0):
        report = check_path(g, cfg.camera, path, range(6), cfg.p_CA_true, 1e-3, samples_per_second=rate)
        assert report.samples == 1 + sum(max(50, int(np.ceil(s * rate))) for s in seconds)
    assert report.samples > 1 + 2 * 50  # 3 s at 100 per second
    assert report.min_stroke_margin_m == pytest.approx(0.0, abs=1e-9)  # the start: every leg at q_min
