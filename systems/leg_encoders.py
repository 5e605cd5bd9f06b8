"""The joint sensors of the hexapod (2006 paper, eq. 2): the leg lengths read from the plant state."""
from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


class LegEncoders(LeafSystem):
    """The joint sensors: leg lengths q_i (eq. 2) read from the plant state.

    Ports: input `plant_state` (plant.num_multibody_states()); output `leg_lengths` (6, m).
    """

    def __init__(self, plant, prismatic_joints):
        super().__init__()
        self._rows = np.array([j.position_start() for j in prismatic_joints])
        self._state = self.DeclareVectorInputPort("plant_state", plant.num_multibody_states())
        self.DeclareVectorOutputPort(
            "leg_lengths", 6, self._calc, prerequisites_of_calc={self.input_port_ticket(self._state.get_index())}
        )

    def _calc(self, context, output: BasicVector):
        output.SetFromVector(self._state.Eval(context)[self._rows])
