"""`FrameGrabber`: latches each frame of one camera with its time stamp, as a frame grabber does.

Several cameras run at their own rates and phases; the fusion (systems/multi_camera_fusion.py) needs each
camera's latest frame and its age. The grabber copies the camera's held outputs just after each of its
samples and records when that sample was taken. Fault injection for the fault runs: from `dark_after_s`
on the frames arrive but show no leg (a covered lens); from `frozen_after_s` on no frame arrives (a dead
camera or cable): the held frame ages, and the fusion's age limit must drop it.
"""
from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from legvision.models.errors import ConfigError

# The grabber reads this long after the camera's sample (the camera's own sample lies at most 1e-5 s after
# k / rate + phase, systems/leg_camera.py); much less than the controller latency, so a frame grabbed at a
# tick is used at that tick.
GRAB_DELAY_S = 5e-5


class FrameGrabber(LeafSystem):
    """Inputs `leg_edges` (36), `leg_visibility` (6), `leg_edge_uncertainty` (12, optional: leave unconnected for
    a geometric camera); outputs the latched `leg_edges`, `leg_visibility`, `leg_edge_uncertainty` and
    `sample_time` (1: when the latched frame was taken; -inf before the first).

    Args:
        rate_hz, phase_s: the camera's sampling (frames at k / rate_hz + phase_s; the first at initialization).
        dark_after_s, frozen_after_s: fault injection (None: healthy).
        delay_s: how long after the camera's sample the frame is grabbed (give each camera its own: periodic
            events of two rates that fall on the same instant up to rounding can make Drake skip one).
    """

    def __init__(self, rate_hz: float, phase_s: float = 0.0, dark_after_s: float | None = None,
                 frozen_after_s: float | None = None, delay_s: float = GRAB_DELAY_S):
        super().__init__()
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise ConfigError(f"camera rate must be positive, got {rate_hz} Hz")
        self.period = 1.0 / float(rate_hz)
        if not 0.0 <= phase_s < self.period:
            raise ConfigError(f"camera phase must lie in [0, {self.period}) s, got {phase_s}")
        self._phase, self._delay = float(phase_s), float(delay_s)
        self._dark = np.inf if dark_after_s is None else float(dark_after_s)
        self._frozen = np.inf if frozen_after_s is None else float(frozen_after_s)
        self._edges_port = self.DeclareVectorInputPort("leg_edges", 36)
        self._visibility_port = self.DeclareVectorInputPort("leg_visibility", 6)
        self._uncertainty_port = self.DeclareVectorInputPort("leg_edge_uncertainty", 12)
        self._edges = self.DeclareDiscreteState(36)
        self._visibility = self.DeclareDiscreteState(6)
        self._uncertainty = self.DeclareDiscreteState(12)
        self._time = self.DeclareDiscreteState(BasicVector([-np.inf]))
        for name, index in (("leg_edges", self._edges), ("leg_visibility", self._visibility),
                            ("leg_edge_uncertainty", self._uncertainty), ("sample_time", self._time)):
            self.DeclareStateOutputPort(name, index)
        self.DeclareInitializationDiscreteUpdateEvent(self._grab)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, self.period + self._phase + self._delay, self._grab)

    def _grab(self, context, discrete_state):
        t = context.get_time()
        if t >= self._frozen:
            return  # nothing arrives: the held frame ages
        sampled = t - self._delay if t > 0 else 0.0
        visibility = self._visibility_port.Eval(context)
        if t >= self._dark:
            visibility = np.zeros(6)
        uncertainty = self._uncertainty_port.Eval(context) if self._uncertainty_port.HasValue(context) else np.zeros(12)
        discrete_state.set_value(self._edges, np.where(np.repeat(visibility > 0.5, 6), self._edges_port.Eval(context), 0.0))
        discrete_state.set_value(self._visibility, visibility)
        discrete_state.set_value(self._uncertainty, uncertainty)
        discrete_state.set_value(self._time, [sampled])
