"""`PbvsController`: position-based visual servoing of the platform (2006 paper, Section I-2, [22]-[24]).

Each sample: the target's pose X_CE by PnP (models.target.target_pose, the model's target points),
the pose-based error to the goal X*_CE (the goal seen the same way), the platform twist that removes
it exponentially (translation of E's origin and rotation theta u about it, both at rate lambda), and
the leg velocities through the robot's inverse Jacobian (eq. 5) evaluated at the *estimated* pose with
the model ^cA_i, ^eB_i. `IbvsController`: the image-based variant on the same target.
"""
from __future__ import annotations

import numpy as np

from legvision.models.camera import CameraModel
from legvision.models.errors import KinematicsError
from legvision.models.hexapod import inverse_jacobian_about
from legvision.models.image_points import normalized_points, point_interaction
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec, rotvec_from_rotation
from legvision.models.target import MIN_TARGET_POINTS, target_pose
from legvision.systems.sampled_controller import STATUS_OK, STATUS_SINGULAR, STATUS_STOPPED, SampledController


def pbvs_platform_twist(X_CE: Pose, X_CE_goal: Pose, gain: float) -> np.ndarray:
    """(v, omega) in C: v = lambda (t* - t) for E's origin, omega = lambda theta u of R* R^T."""
    return gain * np.concatenate([X_CE_goal.p - X_CE.p, rotvec_from_rotation(X_CE_goal.R @ X_CE.R.T)])


def pbvs_leg_velocities(X_CE: Pose, twist: np.ndarray, p_CA: np.ndarray, p_EB: np.ndarray) -> np.ndarray:
    """Eq. (5) at the pose X_CE: q_dot_i = u_i . (v + omega x (B_i - E)), u_i = unit(B_i - A_i) of the model."""
    p_CB = X_CE.apply(p_EB)
    d = p_CB - p_CA
    u = d / np.linalg.norm(d, axis=1, keepdims=True)
    return inverse_jacobian_about(u, p_CB, X_CE.p) @ twist


class PbvsController(SampledController):
    """PnP + pose-based servo + inverse Jacobian at the estimated pose.

    Args:
        camera: intrinsics (K) of the fixed camera; p_ET: the model's target points (n, 3) in E;
        p_CA, p_EB: the model's attachment points (for eq. 5); X_CE_goal: the goal pose as PnP sees it;
        gain, rate_hz, latency_s: as `LegServoController`.

    Inputs `target_pixels` (2n), `target_visibility` (n). Outputs `leg_velocity_command`, `servo_status`
    and `estimated_pose` (6: E's origin in C and rotation vector of R_CE; PnP starts from it at the next
    sample, zeros = none yet). Fewer than four visible points, or a failed PnP, stop the robot.
    """

    def __init__(self, camera: CameraModel, p_ET, p_CA, p_EB, X_CE_goal: Pose, gain: float = 1.0,
                 rate_hz: float = 50.0, latency_s: float = 1e-3):
        super().__init__(gain, rate_hz, latency_s, extra={"estimated_pose": 6})
        self._camera = camera
        self._p_ET = np.asarray(p_ET, dtype=float).reshape(-1, 3)
        self._p_CA, self._p_EB = np.asarray(p_CA, dtype=float), np.asarray(p_EB, dtype=float)
        self._goal = X_CE_goal
        n = len(self._p_ET)
        self._pixels = self.DeclareVectorInputPort("target_pixels", 2 * n)
        self._visibility = self.DeclareVectorInputPort("target_visibility", n)

    def step(self, context):
        visible = self._visibility.Eval(context) > 0.5
        used = int(visible.sum())
        zero = np.zeros(6)
        if used < MIN_TARGET_POINTS:
            return zero, STATUS_STOPPED, used, {"estimated_pose": zero}
        pixels = self._pixels.Eval(context).reshape(-1, 2)
        last = context.get_discrete_state(self._indices["estimated_pose"]).get_value()
        guess = Pose(rotation_from_rotvec(last[3:]), last[:3]) if last.any() else None
        try:
            X = target_pose(pixels[visible], self._p_ET[visible], self._camera, guess)
        except KinematicsError:
            return zero, STATUS_SINGULAR, used, {"estimated_pose": zero}
        q_dot = pbvs_leg_velocities(X, pbvs_platform_twist(X, self._goal, self.gain), self._p_CA, self._p_EB)
        return q_dot, STATUS_OK, used, {"estimated_pose": np.concatenate([X.p, rotvec_from_rotation(X.R)])}


class IbvsController(PbvsController):
    """Image-based variant: tau_c = -lambda L^+ (s - s*) on the target points' normalized coordinates.

    L (models.image_points.point_interaction) at the current points with depths from the current PnP
    pose; the platform moves with the opposite twist (about C's origin), turned into leg velocities by
    eq. (5) at that pose. `pixels_goal` (n, 2): the target seen at the goal, s*. Same ports as
    `PbvsController`.
    """

    def __init__(self, camera: CameraModel, p_ET, p_CA, p_EB, X_CE_goal: Pose, pixels_goal, gain: float = 1.0,
                 rate_hz: float = 50.0, latency_s: float = 1e-3):
        super().__init__(camera, p_ET, p_CA, p_EB, X_CE_goal, gain, rate_hz, latency_s)
        self._s_goal = normalized_points(np.asarray(pixels_goal, dtype=float).reshape(-1, 2), camera.K)

    def step(self, context):
        q_dot, status, used, extra = super().step(context)
        if status != STATUS_OK:
            return q_dot, status, used, extra
        visible = self._visibility.Eval(context) > 0.5
        X = Pose(rotation_from_rotvec(extra["estimated_pose"][3:]), extra["estimated_pose"][:3])
        s = normalized_points(self._pixels.Eval(context).reshape(-1, 2)[visible], self._camera.K)
        s_goal = self._s_goal[visible]
        depth = X.apply(self._p_ET[visible])[:, 2]
        tau_c = -self.gain * np.linalg.pinv(point_interaction(s, depth)) @ (s - s_goal).reshape(-1)
        p_CB = X.apply(self._p_EB)
        d = p_CB - self._p_CA
        u = d / np.linalg.norm(d, axis=1, keepdims=True)
        return inverse_jacobian_about(u, p_CB, np.zeros(3)) @ -tau_c, STATUS_OK, used, extra
