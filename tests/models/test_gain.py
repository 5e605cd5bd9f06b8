"""The servo gain schedule: constant lambda of eq. (28), or ViSP's adaptive lambda(||E||_inf)."""
import dataclasses
import itertools

import numpy as np
import pytest

from legvision.models.config import ControllerConfig
from legvision.models.gain import GainSchedule


def test_the_schedule_and_the_configuration_have_one_set_of_defaults():
    """GainSchedule() is what [controller] gives when nothing is set (two places must not drift apart)."""
    assert GainSchedule() == ControllerConfig().gain_schedule()
    fields = {f.name: f.default for f in dataclasses.fields(GainSchedule)}
    assert fields == {name: getattr(ControllerConfig(), name) for name in fields}


def test_constant_schedule_ignores_the_error():
    g = GainSchedule(gain=2.5)
    assert [g(e) for e in (0.0, 0.3, 1e6)] == [2.5, 2.5, 2.5]


def test_adaptive_schedule_has_its_value_at_zero_and_infinity_and_its_slope_at_zero():
    """ViSP's vpAdaptiveGain: lambda(0) = gain_zero, lambda(inf) = gain_inf, -lambda'(0) = slope_zero
    (the slope by a central difference of the even extension: (lambda(h) - lambda(0)) / h, h -> 0)."""
    g = GainSchedule(gain=9.0, adaptive=True, gain_zero=3.0, gain_inf=0.5, slope_zero=12.0)
    assert g(0.0) == pytest.approx(3.0, abs=1e-15)
    assert g(1e3) == pytest.approx(0.5, abs=1e-12)
    h = 1e-6
    assert -(g(h) - g(0.0)) / h == pytest.approx(12.0, rel=1e-5)
    e = np.linspace(0.0, 2.0, 50)
    values = [g(x) for x in e]
    assert all(a > b for a, b in itertools.pairwise(values))  # decreasing from lambda(0) to lambda(inf)
