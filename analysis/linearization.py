"""Local stability of the servo loop at the goal: eigenvalues of the platform-pose error dynamics.

The loop model is kinematic: the legs follow the commanded velocities of eq. (32) exactly (the
actuator modes, which are fast, are left out) and the platform moves as the true robot does,
tau_c = D^-1 q_dot (eq. 12-13 with the TRUE ^cA_i). The controller uses the estimated ^cA_hat_i
in D_hat and N_hat^T (eq. 27, 31, 32) and the exact leg directions (noise is not a state).

State: the platform pose X_WE = (exp([w]x) R_goal, p_goal + v), x = (v, w) in m and rad.
 - continuous time: x_dot = f(x); A = df/dx by central differences at the goal; eigenvalues in s^-1.
   With a perfect calibration they are exactly -lambda (six times).
 - sampled, period T (camera rate, zero-order hold on q_dot): x_{k+1} = F(x_k), the legs move by
   T q_dot and the pose follows by forward kinematics; eigenvalues z of dF/dx are converted with
   ln(z)/T, which for the ideal loop is ln(1 - lambda T)/T (not -lambda: -lambda - lambda^2 T/2 - ...).
At the goal the continuous eigenvalues equal -lambda times those of P34 (eq. 34) at the goal:
P34 > 0 (positive symmetric part) implies they all have negative real parts.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.camera import CameraModel
from models.hexapod import HexapodGeometry, forward_kinematics, inverse_kinematics
from models.pose import Pose
from models.so3 import rotation_from_rotvec
from models.vision_kinematics import (
    inverse_differential_kinematics,
    leg_errors,
    servo_twist,
    stack_rows,
    interaction_matrices_M,
    interaction_matrices_N,
)


@dataclass(frozen=True)
class ServoLoop:
    """The kinematic closed loop of eq. (31)-(32) towards `goal`.

    Args:
        geometry, camera: the true robot and camera.
        goal: X_WE of the goal.
        p_CA_hat: (6, 3) the controller's ^cA_hat_i (None: the true ones).
        gain: lambda of eq. (28) (1/s).
        legs: the servoed legs (eq. 20 and 29); all six legs are actuated.
        use_joint_sensors: q_i in eq. (27), else q_med.
    """

    geometry: HexapodGeometry
    camera: CameraModel
    goal: Pose
    p_CA_hat: np.ndarray | None = None
    gain: float = 1.0
    legs: tuple = (0, 1, 2, 3, 4, 5)
    use_joint_sensors: bool = True

    def _legs_C(self, X_WE: Pose):
        q, u_W = inverse_kinematics(self.geometry, X_WE)
        X_CW = self.camera.X_CW
        return q, X_CW.rotate(u_W), X_CW.apply(self.geometry.p_WA)

    def leg_velocity_command(self, X_WE: Pose) -> np.ndarray:
        """Eq. (32): q_dot = -lambda D_hat N_hat^T+ E at pose X_WE (6,)."""
        legs = list(self.legs)
        q, u_C, p_CA = self._legs_C(X_WE)
        _, u_d, _ = self._legs_C(self.goal)
        p_hat = p_CA if self.p_CA_hat is None else self.p_CA_hat
        q_hat = q if self.use_joint_sensors else np.full(6, self.geometry.q_median)
        M_T = interaction_matrices_M(u_C[legs], p_hat[legs], q_hat[legs])
        N_T = stack_rows(interaction_matrices_N(M_T, u_d[legs]))
        E = leg_errors(u_C[legs], u_d[legs]).reshape(-1)
        tau_c = servo_twist(N_T, E, self.gain)
        return inverse_differential_kinematics(u_C, p_hat) @ tau_c

    def platform_velocity(self, X_WE: Pose) -> np.ndarray:
        """(v_WE, omega_W) (6,): how the true robot moves under the command, tau_c = D^-1 q_dot."""
        q, u_C, p_CA = self._legs_C(X_WE)
        tau_c = np.linalg.solve(inverse_differential_kinematics(u_C, p_CA), self.leg_velocity_command(X_WE))
        V, Omega = tau_c[:3], tau_c[3:]
        p_CE = self.camera.X_CW.apply(X_WE.p)
        R_WC = self.camera.X_WC.R
        # The platform moves relative to the camera with -tau_c: dP/dt = -V - Omega x P.
        return np.concatenate([R_WC @ (-V - np.cross(Omega, p_CE)), R_WC @ (-Omega)])

    def pose(self, x: np.ndarray) -> Pose:
        """X_WE at chart coordinates x = (v, w) about the goal."""
        return Pose(rotation_from_rotvec(x[3:]) @ self.goal.R, self.goal.p + x[:3])

    def step(self, X_WE: Pose, period: float) -> Pose:
        """One sample of the sampled loop: q_dot held for `period`, then forward kinematics."""
        q = inverse_kinematics(self.geometry, X_WE)[0] + period * self.leg_velocity_command(X_WE)
        return forward_kinematics(self.geometry, q, seed=X_WE, check_stroke=False).X_WE

    def chart(self, X_WE: Pose) -> np.ndarray:
        """Inverse of `pose`: x = (p - p_goal, rotvec(R R_goal^T))."""
        from models.so3 import rotvec_from_rotation

        return np.concatenate([X_WE.p - self.goal.p, rotvec_from_rotation(X_WE.R @ self.goal.R.T)])


def _central_jacobian(fun, n: int, h: float) -> np.ndarray:
    cols = []
    for k in range(n):
        e = np.zeros(n)
        e[k] = h
        cols.append((fun(e) - fun(-e)) / (2.0 * h))
    return np.stack(cols, axis=1)


def continuous_jacobian(loop: ServoLoop, h: float = 1e-6) -> np.ndarray:
    """A = df/dx at the goal (6x6, 1/s) by central differences of the continuous vector field."""
    return _central_jacobian(lambda x: loop.platform_velocity(loop.pose(x)), 6, h)


def sampled_jacobian(loop: ServoLoop, period: float, h: float = 1e-6) -> np.ndarray:
    """dF/dx at the goal (6x6) of the sampled map x_k -> x_{k+1}, by central differences."""
    return _central_jacobian(lambda x: loop.chart(loop.step(loop.pose(x), period)), 6, h)


def continuous_eigenvalues(loop: ServoLoop) -> np.ndarray:
    """Eigenvalues (s^-1) of the linearized continuous-time error dynamics, sorted by real part."""
    ev = np.linalg.eigvals(continuous_jacobian(loop))
    return ev[np.argsort(-ev.real)]


def sampled_eigenvalues(loop: ServoLoop, period: float) -> tuple[np.ndarray, np.ndarray]:
    """(z, ln(z)/T): eigenvalues of the sampled map and their continuous-time rates (s^-1)."""
    z = np.linalg.eigvals(sampled_jacobian(loop, period))
    rates = np.log(z.astype(complex)) / period
    order = np.argsort(-rates.real)
    return z[order], rates[order]


def simulate(loop: ServoLoop, start: Pose, period: float, duration: float) -> list[Pose]:
    """Poses of the sampled kinematic loop from `start`, one per period (start included)."""
    poses = [start]
    for _ in range(int(round(duration / period))):
        poses.append(loop.step(poses[-1], period))
    return poses
