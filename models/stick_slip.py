"""Stick-slip of the legs in a sampled run (docs/experiment.md): when a leg stops and starts again.

A leg is stuck over a sample period when its position setpoint moves by MOVED_FACTOR x STUCK_M or more but its
length by less than STUCK_M, away from its stops (a leg at rest at the goal, or held against a stop, is not stuck); a stick
interval is a run of stuck periods. Velocity
sign changes count reversals between consecutive moving periods (overshoot, or slip past the setpoint).
"""
from __future__ import annotations

import numpy as np

# A leg moving less than this over one sample period is stuck (m), if its setpoint moved MOVED_FACTOR times more:
# SAP's regularized stiction creeps at up to ~2 friction.stiction_speed_m_s (1e-5 m/s: 1.3 um per 1/15 s period).
STUCK_M = 5e-6
MOVED_FACTOR = 4.0
# A leg this close to a stop (q_min, q_max) is held by it, not by friction (m).
AT_STOP_M = 1e-4


def stick_slip(times: np.ndarray, q: np.ndarray, q_set: np.ndarray, legs, stroke: tuple[float, float],
               stuck_m: float = STUCK_M) -> dict:
    """Stick intervals, time stuck (summed over legs) and velocity sign changes of the legs `legs`, from their lengths
    q (n, 6) and position setpoints q_set (n, 6) sampled at `times`; stroke = (q_min, q_max)."""
    legs = list(legs)
    q = np.asarray(q, dtype=float)[:, legs]
    dq = np.diff(q, axis=0)  # (n-1, k)
    dset = np.diff(np.asarray(q_set, dtype=float)[:, legs], axis=0)
    free = np.minimum(q - stroke[0], stroke[1] - q) > AT_STOP_M
    stuck = (np.abs(dq) < stuck_m) & (np.abs(dset) >= MOVED_FACTOR * stuck_m) & free[:-1] & free[1:]
    starts = stuck.copy()
    starts[1:] &= ~stuck[:-1]
    period = float(times[1] - times[0]) if len(times) > 1 else 0.0
    reversals = 0
    for j in range(dq.shape[1]):
        moving = dq[np.abs(dq[:, j]) >= stuck_m, j]
        reversals += int(np.count_nonzero(np.sign(moving[1:]) != np.sign(moving[:-1])))
    return {"stick_intervals": int(starts.sum()), "stuck_time_s": period * int(stuck.sum()),
            "velocity_sign_changes": reversals}
