"""The configuration's cross-field checks driven exactly at their bounds: a strict bound refuses the bound itself and
accepts the next number inside it, a closed bound accepts it (dyadic values, so the comparisons are exact)."""
import math

import numpy as np
import pytest

from legvision.models.config import merge_and_validate
from legvision.models.errors import ConfigError

RATE_HZ = 64.0  # period 2^-6 s, exact in binary


def test_a_camera_phase_must_be_less_than_one_period():
    period = 1.0 / RATE_HZ
    merge_and_validate({"camera": {"rate_hz": RATE_HZ, "phase_s": math.nextafter(period, 0.0)}})
    with pytest.raises(ConfigError, match="must be less than one period"):
        merge_and_validate({"camera": {"rate_hz": RATE_HZ, "phase_s": period}})


def test_the_shortest_leg_must_be_shorter_than_the_longest():
    with pytest.raises(ConfigError, match="must be smaller than robot.stroke_max"):
        merge_and_validate({"robot": {"stroke_min": 0.485, "stroke_max": 0.485}})


def test_the_stroke_margin_must_leave_some_stroke():
    """Twice the margin must stay below q_max - q_min (docs: kept this far inside [q_min, q_max] on both sides)."""
    cfg = merge_and_validate({})
    stroke = cfg.robot.stroke_max - cfg.robot.stroke_min
    accepted = merge_and_validate({"controller": {"stroke_margin": math.nextafter(stroke / 2.0, 0.0)}})
    assert 2 * accepted.controller.stroke_margin < stroke
    with pytest.raises(ConfigError, match="leaves no stroke"):
        merge_and_validate({"controller": {"stroke_margin": stroke / 2.0}})  # 2 m == stroke exactly


@pytest.mark.parametrize("times", [[0.0, 5.0], [2.0, 2.0], [3.0, 2.0]])
def test_trajectory_times_must_be_positive_and_strictly_increasing(times):
    with pytest.raises(ConfigError, match="expected positive increasing times"):
        merge_and_validate({"trajectory": {"via_points": [[0, 0, 0.05, 0, 0, 0]], "times": times}})


def test_trajectory_times_just_positive_and_just_increasing_are_accepted():
    t0 = 2.0 ** -10
    cfg = merge_and_validate({"trajectory": {"via_points": [[0, 0, 0.05, 0, 0, 0]], "times": [t0, math.nextafter(t0, 1)]}})
    assert cfg.trajectory.times[0] > 0 and cfg.trajectory.times[1] > cfg.trajectory.times[0]


def test_a_camera_index_counts_from_zero():
    """`camera.K.key` addresses camera K of the list: with one camera only K = 0 exists."""
    assert merge_and_validate({"camera": {"0.fx": 512.0}}).camera.fx == 512.0
    with pytest.raises(ConfigError, match=r"camera.1.fx: there are 1 camera\(s\), numbered from 0"):
        merge_and_validate({"camera": {"1.fx": 512.0}})
    two = merge_and_validate({"camera": [{}, {"name": "b", "position": [0.0, 1.0, 0.35]}]})
    moved = two.with_overrides(["camera.1.fx=512"])
    assert moved.settings.camera[1].fx == 512.0
    with pytest.raises(ConfigError, match=r"there are 2 camera\(s\)"):
        two.with_overrides(["camera.2.fx=512"])


def test_a_closed_maximum_accepts_the_maximum():
    """min_visible_fraction lies in (0, 1]: 1 (the whole edge visible) is accepted, anything above refused."""
    cfg = merge_and_validate({"camera": {"min_visible_fraction": 1.0}})
    assert cfg.camera_settings.min_visible_fraction == 1.0
    with pytest.raises(ConfigError, match="must be at most 1.0"):
        merge_and_validate({"camera": {"min_visible_fraction": math.nextafter(1.0, 2.0)}})


def test_a_closed_minimum_accepts_the_minimum():
    """trajectory.min_rcond lies in [0, 1]: both ends accepted, just outside refused."""
    for value in (0.0, 1.0):
        assert merge_and_validate({"trajectory": {"min_rcond": value}}).trajectory.min_rcond == value
    with pytest.raises(ConfigError, match="must be non-negative"):
        merge_and_validate({"trajectory": {"min_rcond": -2.0 ** -30}})


def test_legs_overlap_only_when_the_radius_exceeds_the_joint_spacing():
    """robot.leg_radius is refused above the smallest distance between two base (or platform) joints, not at it."""
    geometry = merge_and_validate({}).geometry
    spacing = min(np.linalg.norm(points[i] - points[j]) for points in (geometry.p_WA, geometry.p_EB)
                  for i in range(6) for j in range(i + 1, 6))
    with pytest.raises(ConfigError, match="the leg cylinders would overlap"):
        merge_and_validate({"robot": {"leg_radius": math.nextafter(spacing, 1.0)}})
    try:
        merge_and_validate({"robot": {"leg_radius": float(spacing)}})
    except ConfigError as exc:  # a radius this large may fail other checks, but never the overlap one
        assert "overlap" not in str(exc)
