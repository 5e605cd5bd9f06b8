"""The compared controllers' shell and the joint-space controller: status codes shared with the leg servo, the
refusals, the command held between updates, the pose estimated from exactly three legs."""
import numpy as np
import pytest

from legvision.models.errors import ConfigError
from legvision.models.hexapod import inverse_kinematics
from legvision.models.so3 import rotvec_from_rotation
from legvision.systems import leg_servo_controller as servo
from legvision.systems import sampled_controller as shell
from legvision.systems.joint_space_controller import JointSpaceController
from tests.systems.conftest import near_goal_pose, set_vector_inputs


def test_status_codes_mean_the_same_as_the_leg_servos():
    """One table of servo_status codes for every controller (docs/compare.md compares them side by side)."""
    assert (shell.STATUS_OK, shell.STATUS_STOPPED, shell.STATUS_SINGULAR) == \
        (servo.STATUS_OK, servo.STATUS_TOO_FEW_LEGS, servo.STATUS_SINGULAR)


class _Constant(shell.SampledController):
    def step(self, context):
        return np.arange(6.0), shell.STATUS_OK, 4, {}


def test_the_shell_without_extra_outputs_holds_the_command_and_refuses_bad_timing():
    ctrl = _Constant(2.0, 50.0, 1e-3)  # extra=None: only the two standard outputs
    assert {ctrl.get_output_port(k).get_name() for k in range(ctrl.num_output_ports())} == \
        {"leg_velocity_command", "servo_status"}
    context = ctrl.CreateDefaultContext()
    context.SetDiscreteState(ctrl.EvalUniquePeriodicDiscreteUpdate(context))
    np.testing.assert_array_equal(ctrl.GetOutputPort("leg_velocity_command").Eval(context), np.arange(6.0))
    np.testing.assert_array_equal(ctrl.GetOutputPort("servo_status").Eval(context), [shell.STATUS_OK, 4, 2.0])
    for gain, latency in ((0.0, 1e-3), (-1.0, 1e-3), (1.0, 0.0), (1.0, 0.02), (1.0, -1e-3)):
        with pytest.raises(ConfigError):
            _Constant(gain, 50.0, latency)


def test_joint_space_controller_estimates_the_pose_from_three_valid_legs(cfg):
    g = cfg.geometry
    X_WE = near_goal_pose(cfg)
    q, u_W = inverse_kinematics(g, X_WE)
    u_C = cfg.camera.X_CW.rotate(u_W)
    q_target = q + 0.01
    ctrl = JointSpaceController(q_target, cfg.p_CA_true, g.p_EB, gain=2.0)
    context = ctrl.CreateDefaultContext()
    X_CE = cfg.camera.X_CW @ X_WE
    for validity, estimated in (([1, 0, 1, 0, 1, 0], True), ([1, 0, 1, 0, 0, 0], False)):
        set_vector_inputs(ctrl, context, leg_lengths=q, leg_directions=u_C.reshape(-1), leg_validity=validity)
        context.SetDiscreteState(ctrl.EvalUniquePeriodicDiscreteUpdate(context))
        pose = ctrl.GetOutputPort("estimated_pose").Eval(context)
        np.testing.assert_allclose(ctrl.GetOutputPort("leg_velocity_command").Eval(context), 2.0 * 0.01, rtol=1e-12)
        assert ctrl.GetOutputPort("servo_status").Eval(context)[1] == sum(validity)
        if estimated:
            np.testing.assert_allclose(pose[:3], X_CE.p, atol=1e-9)
            np.testing.assert_allclose(pose[3:], rotvec_from_rotation(X_CE.R), atol=1e-9)
        else:
            np.testing.assert_array_equal(pose, np.zeros(6))
