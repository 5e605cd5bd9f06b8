"""The camera carried by the platform, observing the legs: vision-based kinematics in E (2006 paper, eq. 6-9).

The camera frame C' is welded to the platform with a known X_EC'; leg directions measured in C' are
rotated into E. With tau_e = (V_e, Omega_e), the platform's twist relative to the base at E's origin,
expressed in E:

    eq. (7)-(9): q_dot = ^eD_e^inv tau_e, rows [^eu_i^T, (^eB_i x ^eu_i)^T];
    the leg direction moves as ^eu_i_dot = M_i tau_e, M_i = (1/q_i)(I - u_i u_i^T)[I, -[^eA_i]x]
    with ^eA_i = ^eB_i - q_i ^eu_i (the base point A_i is fixed in W, so in E it moves with -tau_e).

The servo is the leg-direction servo of Section IV written in E: e_i = u_i x u_di, e_i_dot = N_i tau_e
with N_i = -[u_di]x M_i, tau_e = -lambda N^+ E, q_dot = ^eD_e^inv tau_e. Only ^eB_i is needed (with the
encoders), the dual of the fixed camera's ^cA_i.
"""
from __future__ import annotations

import numpy as np

from legvision.models.camera import CameraModel
from legvision.models.pose import Pose
from legvision.models.so3 import skew
from legvision.models.vision_kinematics import servo_twist

# The platform camera looks along -z_E with image rows along x_E: R_EC' = diag(1, -1, -1).
R_E_PLATFORM_CAMERA = np.diag([1.0, -1.0, -1.0])


def platform_camera_pose(offset_E) -> Pose:
    """X_EC' of the camera welded at `offset_E` (in E), looking down along -z_E."""
    return Pose(R_E_PLATFORM_CAMERA, np.asarray(offset_E, dtype=float))


def platform_camera_model(camera: CameraModel, focal_px: float, X_WC: Pose) -> CameraModel:
    """The platform camera: the leg camera's image size, focal `focal_px`, centred, posed at X_WC (no occlusion model)."""
    return CameraModel(camera.width, camera.height, float(focal_px), float(focal_px),
                       (camera.width - 1) / 2.0, (camera.height - 1) / 2.0, X_WC)


def eye_in_hand_inverse_jacobian(u_E: np.ndarray, p_EB: np.ndarray) -> np.ndarray:
    """Eq. (8)-(9): ^eD_e^inv (n, 6), rows [u_i^T, (B_i x u_i)^T], q_dot = D tau_e."""
    return np.concatenate([u_E, np.cross(p_EB, u_E)], axis=-1)


def eye_in_hand_interaction(u_E: np.ndarray, p_EB: np.ndarray, q) -> np.ndarray:
    """M_i (n, 3, 6) with ^eu_i_dot = M_i tau_e; q: (n,) leg lengths (or q_med)."""
    u_E = np.asarray(u_E, dtype=float)
    q = np.broadcast_to(np.asarray(q, dtype=float), u_E.shape[:-1])
    P = np.eye(3) - u_E[:, :, None] * u_E[:, None, :]
    p_EA = p_EB - q[:, None] * u_E
    right = np.concatenate([np.broadcast_to(np.eye(3), P.shape), -skew(p_EA)], axis=-1)
    return (P @ right) / q[:, None, None]


def eye_in_hand_error_interaction(M: np.ndarray, u_desired_E: np.ndarray) -> np.ndarray:
    """N_i = -[u_di]x M_i (n, 3, 6): e_i_dot for e_i = u_i x u_di (eq. 20)."""
    return -skew(u_desired_E) @ M


def eye_in_hand_step(u_E, u_desired_E, q, p_EB, servoed, gain: float):
    """One servo evaluation in E: (q_dot (6), E (6, 3), tau_e (6)) over the `servoed` legs (at least three).

    Every leg's u_i enters ^eD_e^inv (eq. 8); raises KinematicsError when N is rank-deficient.
    """
    servoed = np.asarray(servoed, dtype=bool)
    E = np.zeros((6, 3))
    E[servoed] = np.cross(u_E[servoed], u_desired_E[servoed])
    N = eye_in_hand_error_interaction(eye_in_hand_interaction(u_E[servoed], p_EB[servoed], np.asarray(q)[servoed]),
                                      u_desired_E[servoed]).reshape(-1, 6)
    tau_e = servo_twist(N, E[servoed].reshape(-1), gain)
    return eye_in_hand_inverse_jacobian(u_E, p_EB) @ tau_e, E, tau_e
