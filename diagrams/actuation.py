"""Leg velocity actuation: the control law's q_dot (eq. 32, 2006 paper) turned into leg motion.

`LegVelocityActuation` integrates the commanded leg velocities into a target leg length, clamped
to the stroke [q_min, q_max] (no wind-up), and outputs the desired state [q_d, v_d] of the PD
controllers that SAP applies implicitly on each prismatic joint actuator
(JointActuator.set_controller_gains, see shared/DESIGN.md).

SAP's implicit PD acts on the positions at the END of the step, q_{n+1}. The output therefore
looks one step ahead: q_d = clamp(q_target + dt q_dot_cmd), v_d = (q_d - q_target)/dt, and the
periodic update stores q_target <- q_d. The command feeds through to the output (no extra step
of delay); the integrator state itself only changes at the plant's time step.
"""
from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import PdControllerGains
from pydrake.systems.framework import BasicVector, LeafSystem

from models.hexapod import HexapodGeometry

# PD gains of each prismatic joint actuator (N/m, N.s/m), applied implicitly by SAP.
# Measured in docs/plant.md (tracking error vs integrated target, 2 cm/s command).
DEFAULT_KP = 1.0e6
DEFAULT_KD = 2.0e3


def clamped_step(q_target: np.ndarray, q_dot: np.ndarray, dt: float, q_min: float, q_max: float):
    """One integration step of the target: (q_next clamped to [q_min, q_max], effective rate)."""
    q_next = np.clip(q_target + dt * q_dot, q_min, q_max)
    return q_next, (q_next - q_target) / dt


class LegVelocityActuation(LeafSystem):
    """Integrate q_dot (6, m/s) into the clamped target; output the PD desired state (12).

    Ports: input `leg_velocity_command` (6); output `desired_state` (12 = [q_d, v_d]).
    Discrete state: q_target (6), updated every `time_step` s.
    """

    def __init__(self, geometry: HexapodGeometry, time_step: float):
        super().__init__()
        self._dt = float(time_step)
        self._q_min, self._q_max = float(geometry.stroke_min), float(geometry.stroke_max)
        self._state = self.DeclareDiscreteState(np.full(6, self._q_min))
        self._command = self.DeclareVectorInputPort("leg_velocity_command", 6)
        self.DeclareVectorOutputPort("desired_state", 12, self._calc_desired_state)
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)

    def _step(self, context):
        q = context.get_discrete_state(self._state).get_value()
        q_dot = self._command.Eval(context)
        return clamped_step(q, q_dot, self._dt, self._q_min, self._q_max)

    def _calc_desired_state(self, context, output: BasicVector):
        q_d, v_d = self._step(context)
        output.SetFromVector(np.concatenate([q_d, v_d]))

    def _update(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._state).SetFromVector(self._step(context)[0])

    def set_target(self, context, q: np.ndarray) -> None:
        """Set the integrated target (e.g. to the initial leg lengths from IK)."""
        context.get_mutable_discrete_state(self._state).SetFromVector(np.asarray(q, dtype=float))

    def target(self, context) -> np.ndarray:
        """The integrated, clamped target q_target (6, m)."""
        return context.get_discrete_state(self._state).get_value().copy()


def set_pd_gains(actuators, kp: float = DEFAULT_KP, kd: float = DEFAULT_KD) -> None:
    """PD gains (applied implicitly by SAP) on each prismatic joint actuator."""
    for actuator in actuators:
        actuator.set_controller_gains(PdControllerGains(p=kp, d=kd))
