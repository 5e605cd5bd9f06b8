"""The grabber's phase lies in [0, one period): 0 and just under a period are accepted, a period and below 0 refused
(rate 64 Hz: the period 2^-6 s is exact in binary)."""
import math

import pytest

from legvision.models.errors import ConfigError
from legvision.systems.frame_grabber import FrameGrabber


def test_the_phase_lies_in_zero_to_one_period():
    period = 1.0 / 64.0
    for phase in (0.0, math.nextafter(period, 0.0)):
        assert FrameGrabber(rate_hz=64.0, phase_s=phase).period == period
    for phase in (period, -2.0 ** -30):
        with pytest.raises(ConfigError, match="camera phase must lie in"):
            FrameGrabber(rate_hz=64.0, phase_s=phase)
