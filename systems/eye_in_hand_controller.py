"""`EyeInHandController`: the leg-direction servo with the camera on the platform (2006 paper, eq. 6-9, 20-32).

The directions measured in the platform camera's frame C' are rotated into E (X_EC' known), the
error e_i = u_i x u_di and its interaction N_i = -[u_di]x M_i give tau_e = -lambda N^+ E, and
q_dot = ^eD_e^inv tau_e (models.eye_in_hand). The model is ^eB_i (the dual of the fixed camera's ^cA_i).
"""
from __future__ import annotations

import numpy as np

from legvision.models.errors import KinematicsError
from legvision.models.eye_in_hand import eye_in_hand_step
from legvision.systems.sampled_controller import STATUS_OK, STATUS_SINGULAR, STATUS_STOPPED, SampledController


class EyeInHandController(SampledController):
    """q_dot = -lambda ^eD_e^inv N^+ E from the legs seen by the platform camera.

    Args:
        p_EB: the model's platform attachment points (6, 3) in E; R_EC: rotation of the camera on the
        platform; u_desired_E: (6, 3) the directions seen at the goal, in E; gain, rate_hz, latency_s:
        as `LegServoController`.

    Inputs `leg_directions` (18, in C'), `leg_validity` (6), `leg_lengths` (6). Outputs
    `leg_velocity_command`, `servo_status`, `servo_error` (18, E in the platform frame) and
    `held_leg_directions` (18, the u_i in E last used). A leg whose
    measurement is invalid keeps its last valid direction in D (the desired one before any) and leaves E.
    """

    def __init__(self, p_EB, R_EC, u_desired_E, gain: float = 1.0, rate_hz: float = 50.0, latency_s: float = 1e-3):
        super().__init__(gain, rate_hz, latency_s, extra={"servo_error": 18, "held_leg_directions": 18})
        self._p_EB = np.asarray(p_EB, dtype=float).reshape(6, 3)
        self._R_EC = np.asarray(R_EC, dtype=float)
        self._u_d = np.asarray(u_desired_E, dtype=float).reshape(6, 3)
        self._directions = self.DeclareVectorInputPort("leg_directions", 18)
        self._validity = self.DeclareVectorInputPort("leg_validity", 6)
        self._lengths = self.DeclareVectorInputPort("leg_lengths", 6)

    def step(self, context):
        valid = self._validity.Eval(context) > 0.5
        u_E = self._directions.Eval(context).reshape(6, 3) @ self._R_EC.T
        last = context.get_discrete_state(self._indices["held_leg_directions"]).get_value().reshape(6, 3)
        known = np.where(np.any(last != 0.0, axis=1)[:, None], last, self._u_d)
        u_used = np.where(valid[:, None], u_E, known)
        q_dot, E, status = np.zeros(6), np.zeros((6, 3)), STATUS_OK
        if valid.sum() < 3:
            status = STATUS_STOPPED
        else:
            try:
                q_dot, E, _ = eye_in_hand_step(u_used, self._u_d, self._lengths.Eval(context), self._p_EB, valid, self.gain)
            except KinematicsError:
                status = STATUS_SINGULAR
        return q_dot, status, int(valid.sum()), {"servo_error": E, "held_leg_directions": u_used}
