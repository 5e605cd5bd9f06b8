"""`SampledController`: the shell shared by the compared controllers (legvision compare, docs/compare.md).

Like `LegServoController`: updated at the camera rate, `latency_s` after each camera sample, the
command held in between. Subclasses declare their inputs and implement `step(context) ->
(q_dot (6), status, extra outputs dict)`. Outputs: `leg_velocity_command` (6, m/s), `servo_status`
(3: status code as in leg_servo_controller, measurements used, gain) and any extra held vectors.
"""
from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from legvision.models.errors import ConfigError

STATUS_OK = 0.0
STATUS_STOPPED = 1.0  # too few measurements (legs or target points): safe stop
STATUS_SINGULAR = 2.0  # singular interaction or failed pose estimate: safe stop


class SampledController(LeafSystem):
    """Periodic discrete update that holds `leg_velocity_command`, `servo_status` and the `extra` outputs (name -> size)."""

    def __init__(self, gain: float, rate_hz: float, latency_s: float, extra: dict | None = None):
        super().__init__()
        self.gain = float(gain)
        if not (np.isfinite(self.gain) and self.gain > 0):
            raise ConfigError(f"gain must be positive, got {gain}")
        self.period = 1.0 / float(rate_hz)
        if not 0.0 < latency_s < self.period:
            raise ConfigError(f"controller latency must lie in (0, {self.period}) s, got {latency_s}")
        self._indices = {"leg_velocity_command": self.DeclareDiscreteState(6), "servo_status": self.DeclareDiscreteState(3)}
        for name, size in (extra or {}).items():
            self._indices[name] = self.DeclareDiscreteState(size)
        for name, index in self._indices.items():
            self.DeclareStateOutputPort(name, index)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, latency_s, self._update)

    def step(self, context):  # pragma: no cover - abstract
        raise NotImplementedError

    def _update(self, context, discrete_state):
        q_dot, status, used, extra = self.step(context)
        discrete_state.set_value(self._indices["leg_velocity_command"], np.asarray(q_dot, dtype=float))
        discrete_state.set_value(self._indices["servo_status"], np.array([status, used, self.gain]))
        for name, value in extra.items():
            discrete_state.set_value(self._indices[name], np.asarray(value, dtype=float).reshape(-1))
