"""The compared controllers (legvision compare): PBVS twist and eq. (5) against finite differences, safe stops."""
import numpy as np
import pytest

from legvision.models.hexapod import inverse_kinematics
from legvision.models.pose import Pose
from legvision.models.pose_from_legs import joint_targets
from legvision.models.so3 import rotation_angle_between, rotation_from_rotvec
from legvision.models.target import observe_target, target_points
from legvision.systems.eye_in_hand_controller import EyeInHandController
from legvision.systems.joint_space_controller import JointSpaceController
from legvision.systems.pbvs_controller import PbvsController, pbvs_leg_velocities, pbvs_platform_twist
from legvision.systems.sampled_controller import STATUS_OK, STATUS_STOPPED
from tests.systems.conftest import near_goal_pose, set_vector_inputs


def _moved_in_C(X_CE: Pose, twist: np.ndarray, t: float) -> Pose:
    """X_CE after E's origin moves with v and the platform turns with omega (both in C) for t."""
    return Pose(rotation_from_rotvec(t * twist[3:]) @ X_CE.R, X_CE.p + t * twist[:3])


def _update(system, context, **inputs):
    set_vector_inputs(system, context, **inputs)
    context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))
    return {port: system.GetOutputPort(port).Eval(context).copy()
            for port in ("leg_velocity_command", "servo_status")}


def test_pbvs_twist_decays_position_and_angle_at_lambda(cfg):
    goal = cfg.camera.X_CW @ cfg.goal_pose()
    X = cfg.camera.X_CW @ near_goal_pose(cfg, 0.7)
    twist = pbvs_platform_twist(X, goal, 2.0)
    dt = 1e-5
    X_next = _moved_in_C(X, twist, dt)
    np.testing.assert_allclose(goal.p - X_next.p, (1 - 2.0 * dt) * (goal.p - X.p), rtol=1e-9)
    assert rotation_angle_between(X_next.R, goal.R) == pytest.approx((1 - 2.0 * dt) * rotation_angle_between(X.R, goal.R), rel=1e-6)


def test_pbvs_leg_velocities_are_eq5_at_the_pose(cfg, rng):
    X = cfg.camera.X_CW @ near_goal_pose(cfg, 0.5)
    twist = rng.normal(size=6) * np.array([0.05] * 3 + [0.3] * 3)
    q_dot = pbvs_leg_velocities(X, twist, cfg.p_CA_true, cfg.geometry.p_EB)
    h = 1e-6
    q = lambda Y: joint_targets(Y, cfg.p_CA_true, cfg.geometry.p_EB)
    np.testing.assert_allclose(q_dot, (q(_moved_in_C(X, twist, h)) - q(_moved_in_C(X, twist, -h))) / (2 * h), atol=1e-8)


def test_pbvs_stops_when_the_target_is_hidden(cfg):
    p_ET = target_points(cfg.target.points)
    X_WE = near_goal_pose(cfg)
    goal = cfg.camera.X_CW @ cfg.goal_pose()
    ctrl = PbvsController(cfg.camera, p_ET, cfg.p_CA_true, cfg.geometry.p_EB, goal)
    context = ctrl.CreateDefaultContext()
    pixels, _ = observe_target(cfg.camera, X_WE, p_ET)
    seen = _update(ctrl, context, target_pixels=pixels, target_visibility=np.ones(len(p_ET)))
    assert seen["servo_status"][0] == STATUS_OK and np.abs(seen["leg_velocity_command"]).max() > 1e-3
    hidden = _update(ctrl, context, target_pixels=pixels, target_visibility=[1, 1, 1, 0, 0, 0])
    assert hidden["servo_status"][0] == STATUS_STOPPED and not hidden["leg_velocity_command"].any()


def test_joint_space_servo_heads_for_the_targets_and_reports_the_pose(cfg):
    g = cfg.geometry
    X_WE = near_goal_pose(cfg, 0.5)
    q, u_W = inverse_kinematics(g, X_WE)
    q_target = inverse_kinematics(g, cfg.goal_pose())[0]
    ctrl = JointSpaceController(q_target, cfg.p_CA_true, g.p_EB, gain=3.0)
    context = ctrl.CreateDefaultContext()
    out = _update(ctrl, context, leg_lengths=q, leg_directions=cfg.camera.X_CW.rotate(u_W), leg_validity=np.ones(6))
    np.testing.assert_allclose(out["leg_velocity_command"], 3.0 * (q_target - q))
    pose = ctrl.GetOutputPort("estimated_pose").Eval(context)
    np.testing.assert_allclose(pose[:3], (cfg.camera.X_CW @ X_WE).p, atol=1e-12)


def test_eye_in_hand_stops_below_three_legs(cfg):
    g = cfg.geometry
    X_WE = near_goal_pose(cfg)
    q, u_W = inverse_kinematics(g, X_WE)
    R_EC = np.diag([1.0, -1.0, -1.0])
    u_C = X_WE.inverse().rotate(u_W) @ R_EC  # E -> C' (R_C'E = R_EC^T)
    u_d = cfg.goal_pose().inverse().rotate(inverse_kinematics(g, cfg.goal_pose())[1])
    ctrl = EyeInHandController(g.p_EB, R_EC, u_d)
    context = ctrl.CreateDefaultContext()
    out = _update(ctrl, context, leg_directions=u_C, leg_validity=np.ones(6), leg_lengths=q)
    assert out["servo_status"][0] == STATUS_OK and np.abs(out["leg_velocity_command"]).max() > 1e-4
    out = _update(ctrl, context, leg_directions=u_C, leg_validity=[1, 1, 0, 0, 0, 0], leg_lengths=q)
    assert out["servo_status"][0] == STATUS_STOPPED and not out["leg_velocity_command"].any()
