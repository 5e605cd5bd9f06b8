"""The IBVS controller: its leg velocities move the platform so that the target's image points move by the least
squares of -lambda (s - s*) (checked by moving the platform and projecting again, not with the interaction matrix)."""
import numpy as np

from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec
from legvision.models.target import observe_target, target_points
from legvision.systems.pbvs_controller import IbvsController
from legvision.systems.sampled_controller import STATUS_OK
from tests.systems.conftest import near_goal_pose, set_vector_inputs


def _normalized(camera, X_CE, p_ET):
    p = X_CE.apply(p_ET)
    return p[:, :2] / p[:, 2:]


def test_ibvs_moves_the_image_points_along_the_least_squares_of_the_error(cfg):
    cam, g = cfg.camera, cfg.geometry
    p_ET = target_points(cfg.target.points)
    X_CE_goal = cam.X_CW @ cfg.goal_pose()
    pixels_goal, _ = observe_target(cam, cfg.goal_pose(), p_ET)
    gain = 2.0
    ctrl = IbvsController(cam, p_ET, cfg.p_CA_true, g.p_EB, X_CE_goal, pixels_goal, gain)
    context = ctrl.CreateDefaultContext()
    X_WE = near_goal_pose(cfg, 0.8)
    pixels, seen = observe_target(cam, X_WE, p_ET)
    assert seen.all()
    set_vector_inputs(ctrl, context, target_pixels=pixels, target_visibility=np.ones(len(p_ET)))
    context.SetDiscreteState(ctrl.EvalUniquePeriodicDiscreteUpdate(context))
    assert ctrl.GetOutputPort("servo_status").Eval(context)[0] == STATUS_OK
    q_dot = ctrl.GetOutputPort("leg_velocity_command").Eval(context)
    # The platform twist (v, omega) about C's origin, in C, that gives these leg velocities:
    # q_dot_i = u_i . (v + omega x B_i) (eq. 5 written about C's origin).
    X = cam.X_CW @ X_WE
    B = X.apply(g.p_EB)
    u = (B - cfg.p_CA_true) / np.linalg.norm(B - cfg.p_CA_true, axis=1, keepdims=True)
    twist = np.linalg.solve(np.hstack([u, np.cross(B, u)]), q_dot)
    dt = 1e-6
    moved = Pose(rotation_from_rotvec(twist[3:] * dt) @ X.R, rotation_from_rotvec(twist[3:] * dt) @ X.p + twist[:3] * dt)
    s, s_goal = _normalized(cam, X, p_ET), _normalized(cam, X_CE_goal, p_ET)
    s_dot = ((_normalized(cam, moved, p_ET) - s) / dt).reshape(-1)
    e = (s - s_goal).reshape(-1)
    residual = s_dot + gain * e
    # Least squares: the residual is orthogonal to the achieved image velocity, which reduces the error.
    assert abs(residual @ s_dot) < 1e-4 * (s_dot @ s_dot)
    assert s_dot @ e < -0.5 * gain * (e @ e)
