"""The leg velocity actuation wired from Drake primitives (systems/leg_velocity_actuation.py has the model and its rules).

    command -> speed limit -> v ----+--> [I, dt I] [q_target; v] -> Saturation(q_min, q_max) -> q_d
    q_target (DiscreteTimeIntegrator) +    (q_d - q_target) / dt = v_d -> integrator input; [q_d, v_d] -> plant

so q_target <- q_target + dt v_d = clamp(q_target + dt v) (`clamped_step`), and the desired state looks one step
ahead as SAP's implicit PD needs.

The experiment's drive (`add_setpoint_actuation`, Section VI-E: an analog position loop that emulates velocity
control every ~20 ms) is the same clamped integrator updated every setpoint period h instead of every plant step:

    command -> speed limit -> v -> q_set <- clamp(q_set + h v) every h (held in between) -> [q_set, 0] -> plant

so the setpoint moves only at multiples of h, by the last control output held since the last camera sample. The systems go straight into the caller's builder and are all C++ (the speed
limit a SymbolicVectorSystem): a Python Diagram subclass, or any Python LeafSystem in the diagram even with a
cached output, costs ~5-10 % of a plant step in virtual-call overhead (measured, docs/performance.md).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.symbolic import Variable, if_then_else
from pydrake.symbolic import abs as symbolic_abs
from pydrake.symbolic import max as symbolic_max
from pydrake.systems.primitives import (
    DiscreteTimeIntegrator,
    Gain,
    MatrixGain,
    Multiplexer,
    Saturation,
    SymbolicVectorSystem,
)

from legvision.models.hexapod import HexapodGeometry
from legvision.systems.leg_velocity_actuation import DEFAULT_MAX_LEG_SPEED


@dataclass
class LegVelocityActuation:
    """Handles of the actuation in a diagram: `command_input` (6, m/s), `desired_state_output` (12 = [q_d, v_d])."""

    command_input: object
    desired_state_output: object
    integrator: object
    speed_limit: object
    max_speed: float

    def set_target(self, root_context, q: np.ndarray) -> None:
        """Set the integrated target q_target (e.g. to the initial leg lengths from IK)."""
        self.integrator.set_integral_value(self.integrator.GetMyMutableContextFromRoot(root_context), np.asarray(q, dtype=float))

    def target(self, root_context) -> np.ndarray:
        """The integrated, clamped target q_target (6, m)."""
        return self.integrator.GetMyContextFromRoot(root_context).get_discrete_state_vector().CopyToVector()


def speed_limit_system(max_speed: float) -> SymbolicVectorSystem:
    """`speed_limited` (systems/leg_velocity_actuation.py) as a C++ SymbolicVectorSystem: v scaled by one factor so that
    max_i |v_i| <= max_speed (the factor is computed as max_speed / max_i |v_i|; equal to speed_limited to 1 ulp)."""
    v = [Variable(f"leg_velocity_command_{i}") for i in range(6)]
    if not np.isfinite(max_speed):
        return SymbolicVectorSystem(input=v, output=v)
    largest = symbolic_abs(v[0])
    for x in v[1:]:
        largest = symbolic_max(largest, symbolic_abs(x))
    factor = max_speed / largest
    return SymbolicVectorSystem(input=v, output=[if_then_else(largest > max_speed, x * factor, x) for x in v])


def add_leg_velocity_actuation(builder, geometry: HexapodGeometry, time_step: float,
                               max_speed: float = DEFAULT_MAX_LEG_SPEED, name: str = "leg_velocity_actuation") -> LegVelocityActuation:
    """Add the actuation's systems to `builder` (names prefixed by `name`); max_speed = inf: no limit."""
    if not max_speed > 0:
        raise ValueError(f"max_speed must be positive, got {max_speed} m/s")
    dt, eye = float(time_step), np.eye(6)

    def add(label, system):
        return builder.AddNamedSystem(f"{name}/{label}", system)

    limit = add("speed_limit", speed_limit_system(max_speed))
    integrator = add("target", DiscreteTimeIntegrator(6, dt))
    stack = add("target_and_speed", Multiplexer([6, 6]))
    ahead = add("one_step_ahead", MatrixGain(np.hstack([eye, dt * eye])))
    clamp = add("stroke", Saturation(np.full(6, float(geometry.stroke_min)), np.full(6, float(geometry.stroke_max))))
    step = add("step_and_target", Multiplexer([6, 6]))
    change = add("target_change", MatrixGain(np.hstack([eye, -eye])))  # q_d - q_target, exactly
    rate = add("effective_rate", Gain(1.0 / dt, 6))
    desired = add("desired_state", Multiplexer([6, 6]))
    for source, sink in ((limit.get_output_port(), stack.get_input_port(1)), (integrator.get_output_port(), stack.get_input_port(0)),
                         (stack.get_output_port(), ahead.get_input_port()), (ahead.get_output_port(), clamp.get_input_port()),
                         (clamp.get_output_port(), step.get_input_port(0)), (integrator.get_output_port(), step.get_input_port(1)),
                         (step.get_output_port(), change.get_input_port()), (change.get_output_port(), rate.get_input_port()),
                         (rate.get_output_port(), integrator.get_input_port()), (clamp.get_output_port(), desired.get_input_port(0)),
                         (rate.get_output_port(), desired.get_input_port(1))):
        builder.Connect(source, sink)
    return LegVelocityActuation(limit.get_input_port(), desired.get_output_port(), integrator, limit, float(max_speed))


def add_setpoint_actuation(builder, geometry: HexapodGeometry, setpoint_period: float,
                           max_speed: float = DEFAULT_MAX_LEG_SPEED, name: str = "leg_setpoints") -> LegVelocityActuation:
    """Add the experiment's two-rate drive: every `setpoint_period` h the position setpoint becomes
    clamp(q_set + h v) with v the (speed-limited) velocity command held since the controller's last update; the
    desired state is [q_set, 0] (an analog position loop sees a position only). max_speed = inf: no limit."""
    if not max_speed > 0:
        raise ValueError(f"max_speed must be positive, got {max_speed} m/s")
    h, eye = float(setpoint_period), np.eye(6)

    def add(label, system):
        return builder.AddNamedSystem(f"{name}/{label}", system)

    limit = add("speed_limit", speed_limit_system(max_speed))
    integrator = add("setpoint", DiscreteTimeIntegrator(6, h))  # updated every h only
    stack = add("setpoint_and_speed", Multiplexer([6, 6]))
    ahead = add("next_setpoint", MatrixGain(np.hstack([eye, h * eye])))
    clamp = add("stroke", Saturation(np.full(6, float(geometry.stroke_min)), np.full(6, float(geometry.stroke_max))))
    step = add("next_and_setpoint", Multiplexer([6, 6]))
    change = add("setpoint_change", MatrixGain(np.hstack([eye, -eye]) / h))  # (clamp(q_set + h v) - q_set) / h
    desired = add("desired_state", MatrixGain(np.vstack([eye, np.zeros((6, 6))])))  # [q_set, 0]
    for source, sink in ((limit.get_output_port(), stack.get_input_port(1)), (integrator.get_output_port(), stack.get_input_port(0)),
                         (stack.get_output_port(), ahead.get_input_port()), (ahead.get_output_port(), clamp.get_input_port()),
                         (clamp.get_output_port(), step.get_input_port(0)), (integrator.get_output_port(), step.get_input_port(1)),
                         (step.get_output_port(), change.get_input_port()), (change.get_output_port(), integrator.get_input_port()),
                         (integrator.get_output_port(), desired.get_input_port())):
        builder.Connect(source, sink)
    return LegVelocityActuation(limit.get_input_port(), desired.get_output_port(), integrator, limit, float(max_speed))
