"""The leg velocity commands that drive the robot through the extremal configurations of Section VI-C (2006 paper)."""
from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


class ExtremalLegCommand(LeafSystem):
    """Output `leg_velocity_command` (6): +-v_max towards the stroke limits of the scheduled configuration.

    Configuration k (k >= 1) is commanded on [(k-1) T + d, k T + d), with T the dwell and d the read
    delay; configuration 0 before d. After the last one the command holds it.
    """

    def __init__(self, targets_at_max: np.ndarray, dwell_s: float, delay_s: float, v_max: float):
        super().__init__()
        self._signs = np.where(np.asarray(targets_at_max, dtype=bool), 1.0, -1.0)
        self._dwell, self._delay, self._v_max = float(dwell_s), float(delay_s), float(v_max)
        self.DeclareVectorOutputPort("leg_velocity_command", 6, self._calc)

    def configuration_at(self, t: float) -> int:
        if t < self._delay:
            return 0
        return min(int((t - self._delay) // self._dwell) + 1, len(self._signs) - 1)

    def _calc(self, context, output: BasicVector):
        output.SetFromVector(self._v_max * self._signs[self.configuration_at(context.get_time())])
