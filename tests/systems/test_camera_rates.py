"""Camera systems accept any positive rate (a slow camera too) and sample at k / rate + phase, phase 0 by default."""
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from legvision.models.errors import ConfigError
from legvision.systems.frame_grabber import GRAB_DELAY_S, FrameGrabber
from legvision.systems.leg_camera import LegCamera
from tests.systems.conftest import set_vector_inputs


@pytest.mark.parametrize("rate", [0.5, 2.0])
def test_the_grabber_samples_at_multiples_of_its_period_by_default(rate):
    grabber = FrameGrabber(rate_hz=rate)
    simulator = Simulator(grabber)
    context = simulator.get_mutable_context()
    set_vector_inputs(grabber, context, leg_edges=np.ones(36), leg_visibility=np.ones(6), leg_edge_uncertainty=np.zeros(12))
    simulator.Initialize()
    period = 1.0 / rate
    for k in (1, 2):
        simulator.AdvanceTo(k * period + 2 * GRAB_DELAY_S)
        assert grabber.GetOutputPort("sample_time").Eval(context)[0] == pytest.approx(k * period, abs=1e-9)


@pytest.mark.parametrize("rate", [0.0, -1.0, np.inf, np.nan])
def test_rates_that_are_not_positive_and_finite_are_refused(cfg, rate):
    with pytest.raises(ConfigError, match="camera rate must be positive"):
        FrameGrabber(rate_hz=rate)
    with pytest.raises(ConfigError, match="camera rate must be positive"):
        LegCamera(cfg.geometry, cfg.camera, 0.0, rate, 0, 1)


def test_a_slow_leg_camera_is_accepted(cfg):
    assert LegCamera(cfg.geometry, cfg.camera, 0.0, 0.5, 0, 1).period == 2.0
