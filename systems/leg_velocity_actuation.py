"""Leg velocity actuation: the control law's q_dot (eq. 32, 2006 paper) turned into leg motion.

The legs' drive (wired from Drake primitives by diagrams/actuation.py): it limits the commanded leg speed (`speed_limited`:
one scale factor for the six legs, so the commanded joint-space direction, hence the platform's
direction of motion, is kept), integrates it into a target leg length clamped to the stroke
[q_min, q_max] (no wind-up), and outputs the desired state [q_d, v_d] of the PD controllers that
SAP applies implicitly on each prismatic joint actuator (JointActuator.set_controller_gains,
see shared/DESIGN.md).

Why a speed limit: the discrete plant integrates each body's pose to first order over a step, so
the six loops open by a second-order drift ~ (v dt)^2 / q per step that SAP's ball constraints
then pull back; it grows with the square of the leg speed (3.4 um at the 0.18 m/s start of a
lambda = 2 run, 5 ms step). Limiting the leg speed to 0.08 m/s keeps it below 1 um in every
run of docs/plant.md; a limit on the acceleration instead does not (measured there).

SAP's implicit PD acts on the positions at the END of the step, q_{n+1}. The output therefore
looks one step ahead: q_d = clamp(q_target + dt v), v_d = (q_d - q_target)/dt with v the
speed-limited command, and the periodic update stores q_target <- q_d. The command feeds through
to the output (no extra step of delay); the integrator state only changes at the plant's step.
"""
from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import PdControllerGains

# PD gains of each prismatic joint actuator (N/m, N.s/m), applied implicitly by SAP.
# Measured in docs/plant.md (tracking error vs integrated target, 2 cm/s command).
DEFAULT_KP = 1.0e6
DEFAULT_KD = 2.0e3
# Largest leg speed (m/s) of the drive, a property of the actuators. In every run of docs/plant.md
# the drive keeps its ball constraints below 1 um; the default run (0.088 m/s peak) barely changes.
DEFAULT_MAX_LEG_SPEED = 0.08


def clamped_step(q_target: np.ndarray, q_dot: np.ndarray, dt: float, q_min: float, q_max: float):
    """One integration step of the target: (q_next clamped to [q_min, q_max], effective rate)."""
    q_next = np.clip(q_target + dt * q_dot, q_min, q_max)
    return q_next, (q_next - q_target) / dt


def speed_limited(q_dot: np.ndarray, max_speed: float) -> np.ndarray:
    """q_dot scaled by one factor so that max_i |q_dot_i| <= max_speed (its direction in joint space kept)."""
    q_dot = np.asarray(q_dot, dtype=float)
    largest = float(np.max(np.abs(q_dot)))
    return q_dot if largest <= max_speed else q_dot * (max_speed / largest)


def set_pd_gains(actuators, kp: float = DEFAULT_KP, kd: float = DEFAULT_KD) -> None:
    """PD gains (applied implicitly by SAP) on each prismatic joint actuator."""
    for actuator in actuators:
        actuator.set_controller_gains(PdControllerGains(p=kp, d=kd))
