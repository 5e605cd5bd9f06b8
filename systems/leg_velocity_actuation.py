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
from pydrake.systems.framework import BasicVector, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import DiscreteTimeIntegrator, Gain, MatrixGain, Multiplexer, Saturation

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


class LegSpeedLimit(LeafSystem):
    """`speed_limited` of the command as an output: input `leg_velocity_command` (6), output `limited_command` (6).

    Drake caches the output until the input changes, so it is computed once per command (the controller's
    update), not at every plant step.
    """

    def __init__(self, max_speed: float):
        super().__init__()
        self.max_speed = float(max_speed)
        self._command = self.DeclareVectorInputPort("leg_velocity_command", 6)
        self.DeclareVectorOutputPort("limited_command", 6, self._calc, prerequisites_of_calc={self._command.ticket()})

    def _calc(self, context, output: BasicVector):
        output.SetFromVector(speed_limited(self._command.Eval(context), self.max_speed))


class LegVelocityActuation(Diagram):
    """Limit the speed of q_dot (6, m/s), integrate it into the clamped target, output the PD desired state (12).

    Ports: input `leg_velocity_command` (6); output `desired_state` (12 = [q_d, v_d]). State: q_target (6), a
    DiscreteTimeIntegrator updated every `time_step` s. `max_speed` = inf: no limit. Everything that runs at the
    plant's step is a Drake primitive (C++):

        command -> LegSpeedLimit -> v --+--> [I, dt I] [q_target; v] -> Saturation(q_min, q_max) -> q_d
        q_target (integrator) ----------+    (q_d - q_target) / dt = v_d -> integrator input, and [q_d, v_d] out

    so q_target <- q_target + dt v_d = clamp(q_target + dt v), as in `clamped_step`.
    """

    def __init__(self, geometry: HexapodGeometry, time_step: float, max_speed: float = DEFAULT_MAX_LEG_SPEED):
        super().__init__()
        if not max_speed > 0:
            raise ValueError(f"max_speed must be positive, got {max_speed} m/s")
        dt = float(time_step)
        self._dt, self.max_speed = dt, float(max_speed)
        eye = np.eye(6)
        builder = DiagramBuilder()
        limit = builder.AddNamedSystem("speed_limit", LegSpeedLimit(max_speed))
        self._integrator = builder.AddNamedSystem("target", DiscreteTimeIntegrator(6, dt))
        stack = builder.AddNamedSystem("target_and_speed", Multiplexer([6, 6]))
        ahead = builder.AddNamedSystem("one_step_ahead", MatrixGain(np.hstack([eye, dt * eye])))
        clamp = builder.AddNamedSystem("stroke", Saturation(np.full(6, float(geometry.stroke_min)),
                                                            np.full(6, float(geometry.stroke_max))))
        step = builder.AddNamedSystem("step_and_target", Multiplexer([6, 6]))
        change = builder.AddNamedSystem("target_change", MatrixGain(np.hstack([eye, -eye])))  # q_d - q_target, exact
        rate = builder.AddNamedSystem("effective_rate", Gain(1.0 / dt, 6))
        desired = builder.AddNamedSystem("desired_state", Multiplexer([6, 6]))
        builder.Connect(limit.get_output_port(), stack.get_input_port(1))
        builder.Connect(self._integrator.get_output_port(), stack.get_input_port(0))
        builder.Connect(stack.get_output_port(), ahead.get_input_port())
        builder.Connect(ahead.get_output_port(), clamp.get_input_port())
        builder.Connect(clamp.get_output_port(), step.get_input_port(0))
        builder.Connect(self._integrator.get_output_port(), step.get_input_port(1))
        builder.Connect(step.get_output_port(), change.get_input_port())
        builder.Connect(change.get_output_port(), rate.get_input_port())
        builder.Connect(rate.get_output_port(), self._integrator.get_input_port())
        builder.Connect(clamp.get_output_port(), desired.get_input_port(0))
        builder.Connect(rate.get_output_port(), desired.get_input_port(1))
        builder.ExportInput(limit.get_input_port(), "leg_velocity_command")
        builder.ExportOutput(desired.get_output_port(), "desired_state")
        builder.BuildInto(self)
        self.set_target(self.CreateDefaultContext(), np.full(6, float(geometry.stroke_min)))  # checks the wiring

    def set_target(self, context, q: np.ndarray) -> None:
        """Set the integrated target (e.g. to the initial leg lengths from IK); context: this diagram's."""
        self._integrator.set_integral_value(self.GetMutableSubsystemContext(self._integrator, context), np.asarray(q, dtype=float))

    def target(self, context) -> np.ndarray:
        """The integrated, clamped target q_target (6, m); context: this diagram's."""
        return self.GetSubsystemContext(self._integrator, context).get_discrete_state_vector().CopyToVector()


def set_pd_gains(actuators, kp: float = DEFAULT_KP, kd: float = DEFAULT_KD) -> None:
    """PD gains (applied implicitly by SAP) on each prismatic joint actuator."""
    for actuator in actuators:
        actuator.set_controller_gains(PdControllerGains(p=kp, d=kd))
