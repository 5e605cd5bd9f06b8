"""The path's ends and refusals (models.leg_path): the minimum-jerk profile stops the platform at every knot, so the
path is exactly at its poses with zero velocity at the times given, including the last; a path needs two poses, times
from 0 strictly increasing, and poses that differ; check_path samples each segment at least 50 times."""
import math

import numpy as np
import pytest

from legvision.models.errors import ConfigError
from legvision.models.leg_path import PosePath, check_path, path_from_offsets, se3_log
from legvision.models.pose import Pose


def _path(cfg, times=(2.0, 5.0)):
    return path_from_offsets(cfg.geometry.home_pose(), [[0, 0, 0.05, 0, 0, 0], [0.01, 0, 0.08, 5, 0, 0]], times=times)


def test_the_path_is_at_its_poses_and_at_rest_at_every_knot_time(cfg):
    """s(a) = 10 a^3 - 15 a^4 + 6 a^5 has s(0) = 0, s(1) = 1, s'(0) = s'(1) = 0: at t_k the pose is X_k, at rest."""
    path = _path(cfg)
    for t, pose in zip(path.times, path.poses):
        X, omega, v = path.state(t)
        assert np.allclose(se3_log(pose.inverse() @ X), 0.0, atol=1e-12)
        assert np.allclose(omega, 0.0, atol=1e-12) and np.allclose(v, 0.0, atol=1e-12)
    # Just before the end: still moving towards the goal, not yet there.
    X, _, _ = path.state(math.nextafter(path.duration, 0.0) - 1e-3)
    assert np.linalg.norm(se3_log(path.poses[-1].inverse() @ X)) > 0


def test_before_the_start_and_after_the_end_the_path_holds_its_ends(cfg):
    path = _path(cfg)
    for t, pose in ((-1.0, path.poses[0]), (path.duration + 1.0, path.poses[-1])):
        X, omega, v = path.state(t)
        assert np.allclose(se3_log(pose.inverse() @ X), 0.0, atol=1e-12)
        assert not omega.any() and not v.any()


def test_a_path_needs_two_poses_and_one_time_each():
    X = Pose(np.eye(3), [0.0, 0.0, 0.4])
    Y = Pose(np.eye(3), [0.0, 0.0, 0.45])
    PosePath((X, Y), (0.0, 1.0))
    for poses, times in (((X,), (0.0,)), ((X, Y), (0.0,)), ((X, Y), (0.0, 1.0, 2.0))):
        with pytest.raises(ConfigError, match="at least two poses and one time per pose"):
            PosePath(poses, times)


@pytest.mark.parametrize("times", [(0.5, 1.0), (-0.5, 1.0), (0.0, 0.0), (0.0, 1.0, 1.0), (0.0, 2.0, 1.0)])
def test_path_times_start_at_zero_and_strictly_increase(times):
    poses = tuple(Pose(np.eye(3), [0.0, 0.0, 0.40 + 0.01 * k]) for k in range(len(times)))
    with pytest.raises(ConfigError, match="path times must start at 0 and increase"):
        PosePath(poses, times)


def test_a_path_of_equal_poses_has_no_length_to_split_the_duration_by(cfg):
    with pytest.raises(ConfigError, match="the path's poses are all equal"):
        path_from_offsets(cfg.geometry.home_pose(), [[0, 0, 0, 0, 0, 0]], duration=5.0)
    # Any motion at all has a length: the duration goes to it.
    assert path_from_offsets(cfg.geometry.home_pose(), [[0, 0, 1e-6, 0, 0, 0]], duration=5.0).duration == 5.0


def test_check_path_samples_every_segment_at_its_rate_and_at_least_50_times(cfg):
    """Each segment [a, b] gets max(50, ceil((b - a) * rate)) samples after its start, the path's start one more."""
    g = cfg.geometry
    short = path_from_offsets(g.home_pose(), [[0, 0, 0.05, 0, 0, 0]], times=[0.25])
    assert check_path(g, cfg.camera, short, range(6), cfg.p_CA_true, 1e-3).samples == 1 + 50
    long = path_from_offsets(g.home_pose(), [[0, 0, 0.05, 0, 0, 0], [0, 0, 0.06, 0, 0, 0]], times=[2.0, 2.25])
    assert check_path(g, cfg.camera, long, range(6), cfg.p_CA_true, 1e-3, samples_per_second=64.0).samples == \
        1 + 128 + 50


def test_check_path_checks_the_start_itself(cfg):
    """A start below the stroke (every leg shorter than q_min, the home pose being at q_min) is refused at t = 0."""
    from legvision.models.errors import KinematicsError

    g = cfg.geometry
    start = g.home_pose() @ Pose(np.eye(3), [0.0, 0.0, -0.01])
    path = path_from_offsets(start, [[0, 0, 0.06, 0, 0, 0]], times=[1.0])
    with pytest.raises(KinematicsError, match=r"leaves the workspace at t = 0\.00 s \(pose \[0\.0, 0\.0, 0\.0\] mm"):
        check_path(g, cfg.camera, path, range(6), cfg.p_CA_true, 1e-3)
