"""Leg velocity actuation: the control law's q_dot (eq. 32, 2006 paper) turned into leg motion.

`LegVelocityActuation` models the legs' drive: it limits the commanded leg speed (`speed_limited`:
one scale factor for the six legs, so the commanded joint-space direction, hence the platform's
direction of motion, is kept), integrates it into a target leg length clamped to the stroke
[q_min, q_max] (no wind-up), and outputs the desired state [q_d, v_d] of the PD controllers that
SAP applies implicitly on each prismatic joint actuator (JointActuator.set_controller_gains,
see shared/DESIGN.md).

Why a speed limit: the discrete plant integrates each body's pose to first order over a step, so
the six loops open by a second-order drift ~ (v dt)^2 / q per step that SAP's ball constraints
then pull back; it grows with the square of the leg speed (3.4 um at the 0.18 m/s start of a
lambda = 2 run, 5 ms step). Limiting the leg speed to 0.08 m/s keeps it below 1 um in every
run of docs/plant.md; a limit on the acceleration instead does not (measured there).

SAP's implicit PD acts on the positions at the END of the step, q_{n+1}. The output therefore
looks one step ahead: q_d = clamp(q_target + dt v), v_d = (q_d - q_target)/dt with v the
speed-limited command, and the periodic update stores q_target <- q_d. The command feeds through
to the output (no extra step of delay); the integrator state only changes at the plant's step.
"""
from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import PdControllerGains
from pydrake.systems.framework import BasicVector, LeafSystem

from legvision.models.hexapod import HexapodGeometry

# PD gains of each prismatic joint actuator (N/m, N.s/m), applied implicitly by SAP.
# Measured in docs/plant.md (tracking error vs integrated target, 2 cm/s command).
DEFAULT_KP = 1.0e6
DEFAULT_KD = 2.0e3
# Largest leg speed (m/s) of the drive, a property of the actuators. In every run of docs/plant.md
# the drive keeps its ball constraints below 1 um; the default run (0.088 m/s peak) barely changes.
DEFAULT_MAX_LEG_SPEED = 0.08


def clamped_step(q_target: np.ndarray, q_dot: np.ndarray, dt: float, q_min: float, q_max: float):
    """One integration step of the target: (q_next clamped to [q_min, q_max], effective rate)."""
    q_next = np.clip(q_target + dt * q_dot, q_min, q_max)
    return q_next, (q_next - q_target) / dt


def speed_limited(q_dot: np.ndarray, max_speed: float) -> np.ndarray:
    """q_dot scaled by one factor so that max_i |q_dot_i| <= max_speed (its direction in joint space kept)."""
    q_dot = np.asarray(q_dot, dtype=float)
    largest = float(np.max(np.abs(q_dot)))
    return q_dot if largest <= max_speed else q_dot * (max_speed / largest)


class LegVelocityActuation(LeafSystem):
    """Limit the speed of q_dot (6, m/s), integrate it into the clamped target, output the PD desired state (12).

    Ports: input `leg_velocity_command` (6); output `desired_state` (12 = [q_d, v_d]).
    Discrete state: q_target (6), updated every `time_step` s. `max_speed` = inf: no limit.
    """

    def __init__(self, geometry: HexapodGeometry, time_step: float, max_speed: float = DEFAULT_MAX_LEG_SPEED):
        super().__init__()
        if not max_speed > 0:
            raise ValueError(f"max_speed must be positive, got {max_speed} m/s")
        self._dt, self.max_speed = float(time_step), float(max_speed)
        self._q_min, self._q_max = float(geometry.stroke_min), float(geometry.stroke_max)
        self._state = self.DeclareDiscreteState(np.full(6, self._q_min))
        self._command = self.DeclareVectorInputPort("leg_velocity_command", 6)
        self.DeclareVectorOutputPort("desired_state", 12, self._calc_desired_state)
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)

    def _step(self, context):
        q = context.get_discrete_state(self._state).get_value()
        q_dot = speed_limited(self._command.Eval(context), self.max_speed)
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
