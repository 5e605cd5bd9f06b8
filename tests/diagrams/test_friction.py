"""Joint friction (diagrams/plant.add_leg_friction) against its definition, on one prismatic joint in SAP.

Friction force: clamp(-kd v, -F_c, F_c) - c v (Coulomb regularized with kd = F_c / v_s, viscous c). A body of mass m
pushed by a constant force F from rest: below F_c it sticks (creeps at the regularized speed); above, it slips with
m dv/dt = F - F_c - c v, so v(t) = (F - F_c) / c (1 - exp(-c t / m)) and x(t) = 0.5 (F - F_c) t^2 / m when c = 0.
"""
import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import PdControllerGains, PrismaticJoint, SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from legvision.diagrams.plant import add_leg_friction
from legvision.models.config import FrictionConfig

MASS, STEP = 1.5, 0.005


def push(force: float, friction: FrictionConfig, duration: float, motor_limit: float | None = None,
         setpoint: float = 0.0, kp: float = 0.0):
    """(x, v) at `duration` of a mass on a prismatic joint with `friction`, pushed by `force` from rest; with
    motor_limit, also a PD motor (kp, no damping) towards `setpoint` whose force saturates at motor_limit."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, STEP)
    plant.set_discrete_contact_approximation(plant.get_discrete_contact_approximation().kSap)
    body = plant.AddRigidBody("slider", SpatialInertia.SolidSphereWithMass(MASS, 0.05))
    joint = plant.AddJoint(PrismaticJoint("leg", plant.world_frame(), body.body_frame(), [1.0, 0.0, 0.0], -100, 100, 0.0))
    n = 0
    if motor_limit is not None:
        plant.AddJointActuator("motor", joint, motor_limit).set_controller_gains(PdControllerGains(p=kp, d=0.0))
        n += 1
    n += add_leg_friction(plant, joint, friction) is not None
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    if n:
        desired = builder.AddSystem(ConstantVectorSource(np.r_[setpoint, np.zeros(2 * n - 1)]))
        builder.Connect(desired.get_output_port(), plant.get_desired_state_input_port(joint.model_instance()))
    applied = builder.AddSystem(ConstantVectorSource(np.array([force])))
    builder.Connect(applied.get_output_port(), plant.get_applied_generalized_force_input_port())
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(duration)
    context = plant.GetMyContextFromRoot(simulator.get_context())
    return joint.get_translation(context), joint.get_translation_rate(context)


COULOMB = FrictionConfig(coulomb_n=20.0)


@pytest.mark.parametrize("fraction", [0.25, 0.9])
def test_a_leg_pushed_below_the_coulomb_force_sticks(fraction):
    x, v = push(fraction * COULOMB.coulomb_n, COULOMB, 1.0)
    # Free, the push would move it 0.5 F t^2 / m = 1.7-6 m in 1 s; stuck, it creeps at the regularized speed.
    assert abs(v) < 10 * COULOMB.stiction_speed_m_s
    assert abs(x) < 10 * COULOMB.stiction_speed_m_s * 1.0


@pytest.mark.parametrize("excess", [2.0, 10.0])
def test_a_leg_pushed_above_the_coulomb_force_slips_against_it(excess):
    duration = 0.5
    x, v = push(COULOMB.coulomb_n + excess, COULOMB, duration)
    np.testing.assert_allclose(v, excess / MASS * duration, rtol=1e-2)
    np.testing.assert_allclose(x, 0.5 * excess / MASS * duration**2, rtol=2e-2)


@pytest.mark.parametrize("viscous", [5.0, 20.0])
def test_viscous_friction_is_proportional_to_speed(viscous):
    """Coulomb + viscous: after many time constants m / c the speed settles where F = F_c + c v."""
    friction = FrictionConfig(coulomb_n=20.0, viscous_ns_per_m=viscous)
    force, duration = 50.0, 10 * MASS / viscous
    x, v = push(force, friction, duration)
    np.testing.assert_allclose(v, (force - 20.0) / viscous, rtol=1e-3)
    # The same force without Coulomb friction: the speed c v = F alone.
    _, v_free = push(force, FrictionConfig(viscous_ns_per_m=viscous), duration)
    np.testing.assert_allclose(v_free, force / viscous, rtol=1e-3)


def test_no_friction_adds_no_actuator_and_no_damping():
    x, v = push(3.0, FrictionConfig(), 0.4)
    np.testing.assert_allclose(v, 3.0 / MASS * 0.4, rtol=1e-9)


def test_the_motor_force_saturates_at_its_limit():
    """The analog position loop's force limit (a JointActuator effort limit): far from its setpoint the motor
    accelerates the mass at limit / m, not kp * error / m."""
    limit, duration = 30.0, 0.2
    x, v = push(0.0, FrictionConfig(), duration, motor_limit=limit, setpoint=1.0, kp=2e4)
    np.testing.assert_allclose(v, limit / MASS * duration, rtol=1e-2)
    # With friction the motor's limit must first overcome it: (limit - F_c) / m.
    x, v = push(0.0, COULOMB, duration, motor_limit=limit, setpoint=1.0, kp=2e4)
    np.testing.assert_allclose(v, (limit - COULOMB.coulomb_n) / MASS * duration, rtol=1e-2)
