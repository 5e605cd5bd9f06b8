"""The closed loop with several cameras: fused observation, faults, hand-off (short runs; figures in docs/multi_camera.md)."""
from pathlib import Path

import numpy as np
import pytest

from legvision.diagrams.closed_loop import simulate_closed_loop
from legvision.models.config import load_config, merge_and_validate
from legvision.systems.leg_servo_controller import STATUS_TOO_FEW_LEGS

TWO = Path(__file__).resolve().parents[2] / "examples" / "configs" / "two_cameras.toml"


@pytest.fixture(scope="module")
def two():
    return load_config(TWO, ["scenario.duration=0.6"])


def test_noise_free_two_cameras_servo_exactly_as_one(two):
    one = simulate_closed_loop(load_config(None, ["scenario.duration=0.6"]))
    both = simulate_closed_loop(two)
    np.testing.assert_allclose(both.signals["servo_error"], one.signals["servo_error"], atol=1e-10)
    np.testing.assert_allclose(both.leg_lengths, one.leg_lengths, atol=1e-10)
    s = both.summary
    assert s["cameras"] == 2 and s["camera_names"] == ["front", "side"]
    assert s["legs_seen_per_camera"] == {"front": {"mean": 6.0, "min": 6}, "side": {"mean": 6.0, "min": 6}}


def test_a_frozen_camera_is_dropped_and_the_other_servos(two):
    r = simulate_closed_loop(two.with_overrides(["camera.1.frozen_after_s=0.3", "noise.amplitude_deg=0.05"]))
    seen = r.signals["legs_seen_per_camera"].reshape(-1, 2, 6).sum(axis=2)
    age = r.signals["camera_age"]
    # The last frame is the one of 0.28 s; older than 1.5 periods (30 ms) from 0.31 s on, i.e. from the 0.32 s sample.
    late = r.times > 0.28 + 1.5 / 50
    assert np.all(seen[~late & (r.times > 0), 1] == 6) and np.all(seen[late, 1] == 0)  # stale: never silently held
    assert np.all(age[late, 1] > 1.5 / 50) and np.all(seen[:, 0] == 6)
    assert r.summary["safe_stop_samples"] == 0 and r.E_sq[-1] < 0.5 * r.E_sq[0]  # exp(-2 lambda t) = 0.30 at 0.6 s, plus noise


def test_every_camera_dark_stops_the_servo_with_a_clear_status(two):
    r = simulate_closed_loop(two.with_overrides(["camera.0.dark_after_s=0.2", "camera.1.dark_after_s=0.2"]))
    dark = r.times > 0.2 - 1e-9  # the frame of 0.2 s is the first dark one
    code = r.signals["servo_status"][:, 0]
    assert np.all(code[dark] == STATUS_TOO_FEW_LEGS) and np.all(code[~dark] == 0.0)
    assert np.all(r.leg_velocity_command[dark] == 0.0) and r.summary["min_valid_legs"] == 0


def test_hand_off_a_leg_hidden_in_camera_0_stays_in_the_servo():
    """model_occlusions on: camera 0 at the occluding view of test_closed_loop_occlusion.py loses leg 1 about 0.5 s
    into the run; the default camera still sees it, so the fused leg stays valid and servoed."""
    cfg = merge_and_validate({"camera": [{"model_occlusions": True, "position": [0.342, 0.940, 0.45]},
                                         {"model_occlusions": True}], "scenario": {"duration": 1.5}})
    r = simulate_closed_loop(cfg)
    seen = r.signals["legs_seen_per_camera"].reshape(-1, 2, 6)
    hidden0 = seen[:, 0, 1] == 0
    assert hidden0.sum() > 20 and np.all(seen[:, 1] == 1)
    assert np.all(r.signals["leg_validity"] == 1.0) and np.all(r.signals["servo_status"][:, 1] == 6)
    assert np.all(r.signals["leg_visibility"][hidden0, 1] == 0.0)  # camera 0's own frame misses it


def test_cameras_at_different_rates_deliver_every_frame(two):
    """A 25 Hz camera beside the 50 Hz one: its frame is never older than one of its periods at a controller tick."""
    r = simulate_closed_loop(two.with_overrides(["camera.1.rate_hz=25"]))
    age = r.signals["camera_age"][1:]
    assert np.all(age[:, 0] < 1.0 / 50) and np.all(age[:, 1] < 1.0 / 25) and age[:, 1].max() > 1.0 / 50
    assert np.all(r.signals["legs_seen_per_camera"] == 1.0)
