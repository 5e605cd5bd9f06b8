"""The compared controllers take gain, rate_hz and latency_s "as LegServoController" (their docstring): the same
defaults, and the gain's default is the configuration's lambda of eq. (28)."""
import inspect

from legvision.models.config import ControllerConfig
from legvision.systems.leg_servo_controller import LegServoController
from legvision.systems.pbvs_controller import IbvsController, PbvsController


def _defaults(cls):
    return {name: p.default for name, p in inspect.signature(cls.__init__).parameters.items()
            if name in ("gain", "rate_hz", "latency_s")}


def test_the_compared_controllers_default_as_the_leg_servo():
    servo = _defaults(LegServoController)
    assert servo["gain"] == ControllerConfig().gain
    for cls in (PbvsController, IbvsController):
        assert _defaults(cls) == servo, cls.__name__
