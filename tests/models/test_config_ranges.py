"""Ranges of the configuration: what must be positive is refused at zero, what may be zero is not; the plant step
must resolve every camera period (a step longer than a period would skip camera samples)."""
import pytest

from legvision.models.config import merge_and_validate
from legvision.models.errors import ConfigError


@pytest.mark.parametrize("section, key", [
    ("scenario", "converged_position_mm"), ("scenario", "converged_orientation_deg"), ("scenario", "duration"),
    ("robot", "leg_radius"), ("robot", "max_leg_speed"), ("controller", "gain"), ("controller", "slope_zero"),
    ("simulation", "time_step"), ("camera", "max_sample_age_s"),
])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_a_quantity_that_must_be_positive_is_refused_at_zero_and_below(section, key, value):
    with pytest.raises(ConfigError, match=f"{section}.{key}: must be positive"):
        merge_and_validate({section: {key: value}})


@pytest.mark.parametrize("section, key, value", [
    ("noise", "amplitude_deg", 0.0), ("controller", "stroke_margin", 0.0), ("controller", "min_singularity", 0.0),
    ("robot", "base_half_angle_deg", -4.25), ("scenario", "goal_translation", [0.0, 0.0, -0.02]),
])
def test_a_quantity_that_may_be_zero_or_negative_is_accepted(section, key, value):
    cfg = merge_and_validate({section: {key: value}})
    assert getattr(getattr(cfg.settings, section), key) == (tuple(value) if isinstance(value, list) else value)


def test_the_plant_step_must_not_exceed_the_camera_period():
    rate = 50.0
    merge_and_validate({"camera": {"rate_hz": rate}, "simulation": {"time_step": 1.0 / rate}})  # one step per period
    for step in (1.5 / rate, 1.01 / rate):
        with pytest.raises(ConfigError, match="exceeds the camera period"):
            merge_and_validate({"camera": {"rate_hz": rate}, "simulation": {"time_step": step}})


def test_the_run_must_last_one_camera_period():
    merge_and_validate({"camera": {"rate_hz": 50.0}, "scenario": {"duration": 0.02}})
    with pytest.raises(ConfigError, match="shorter than one camera period"):
        merge_and_validate({"camera": {"rate_hz": 50.0}, "scenario": {"duration": 0.019}})
