"""`JointSpaceController`: "vision as a sensor" (2006 paper, Section I-1) - joint targets, then a joint servo.

The goal pose is measured by vision (models.pose_from_legs: the legs' directions and the encoders
through the model ^cA_i, ^eB_i), translated into joint targets by the model's inverse kinematics
(eq. 2), and the legs are servoed in joint space on the encoders: q_dot = lambda (q* - q). The pose
seen by vision at each sample is an output (`estimated_pose`), as the sensor's reading.
"""
from __future__ import annotations

import numpy as np

from legvision.models.errors import KinematicsError
from legvision.models.pose_from_legs import platform_pose_from_legs
from legvision.models.so3 import rotvec_from_rotation
from legvision.systems.sampled_controller import STATUS_OK, SampledController


class JointSpaceController(SampledController):
    """q_dot = lambda (q_target - q) at the camera rate.

    Args:
        q_target: (6,) joint targets (models.pose_from_legs.joint_targets of the goal seen by vision).
        p_CA, p_EB: the model used for the `estimated_pose` output.
        gain, rate_hz, latency_s: as `LegServoController`.

    Inputs `leg_lengths` (6), `leg_directions` (18), `leg_validity` (6). Outputs `leg_velocity_command`,
    `servo_status`, `estimated_pose` (6: position of E in C, m, and rotation vector of R_CE; zeros when
    fewer than three legs are valid).
    """

    def __init__(self, q_target, p_CA, p_EB, gain: float = 1.0, rate_hz: float = 50.0, latency_s: float = 1e-3):
        super().__init__(gain, rate_hz, latency_s, extra={"estimated_pose": 6})
        self._q_target = np.asarray(q_target, dtype=float).reshape(6)
        self._p_CA, self._p_EB = np.asarray(p_CA, dtype=float), np.asarray(p_EB, dtype=float)
        self._lengths = self.DeclareVectorInputPort("leg_lengths", 6)
        self._directions = self.DeclareVectorInputPort("leg_directions", 18)
        self._validity = self.DeclareVectorInputPort("leg_validity", 6)

    def step(self, context):
        q = self._lengths.Eval(context)
        valid = self._validity.Eval(context) > 0.5
        pose = np.zeros(6)
        if valid.sum() >= 3:
            try:
                X = platform_pose_from_legs(self._directions.Eval(context).reshape(6, 3), q, self._p_CA, self._p_EB, valid)
                pose = np.concatenate([X.p, rotvec_from_rotation(X.R)])
            except KinematicsError:
                pass
        return self.gain * (self._q_target - q), STATUS_OK, int(valid.sum()), {"estimated_pose": pose}
