"""models/stick_slip.py on made-up leg histories with known stick intervals and reversals."""
import numpy as np

from legvision.models.stick_slip import STUCK_M, stick_slip

STROKE = (0.3, 0.5)


def test_counts_the_stick_intervals_of_a_leg_whose_setpoint_moves_on():
    t = np.arange(13) / 15.0
    set_ = 0.4 + 1e-4 * np.arange(13)  # the setpoint moves 0.1 mm per sample throughout
    # The leg moves, sticks 2 samples, moves, sticks 3 samples, moves back (a reversal) and forward again.
    steps = [1e-4, 0, 0, 1e-4, 1e-4, 0, 0, 0, 1e-4, -5e-5, 1e-4, 1e-4]
    q = np.column_stack([0.4 + np.r_[0.0, np.cumsum(steps)]] * 6)
    s = stick_slip(t, q, np.column_stack([set_] * 6), legs=[2], stroke=STROKE)
    assert s["stick_intervals"] == 2
    np.testing.assert_allclose(s["stuck_time_s"], 5 / 15.0)
    assert s["velocity_sign_changes"] == 2
    assert stick_slip(t, q, np.column_stack([set_] * 6), legs=[0, 2], stroke=STROKE)["stick_intervals"] == 4


def test_rest_at_the_goal_and_at_a_stop_are_not_sticking():
    t = np.arange(10) / 15.0
    q = np.full((10, 6), 0.42)
    # At rest with a still setpoint (converged): not stuck.
    assert stick_slip(t, q, q.copy(), legs=range(6), stroke=STROKE)["stick_intervals"] == 0
    # Held at q_min while the setpoint moves below it (clamped by the drive, or sagging): not stuck.
    q_min = np.full((10, 6), STROKE[0])
    setpoint = STROKE[0] + 1e-4 * np.sin(np.arange(10))[:, None] * np.ones(6)
    assert stick_slip(t, q_min, setpoint, legs=range(6), stroke=STROKE)["stick_intervals"] == 0
    # The same leg away from the stops is stuck: the setpoint moves, the leg does not.
    s = stick_slip(t, q, 0.42 + 10 * STUCK_M * np.arange(10)[:, None] * np.ones(6), legs=[1], stroke=STROKE)
    assert s["stick_intervals"] == 1 and s["stuck_time_s"] == 9 / 15.0


def test_a_setpoint_moving_exactly_moved_factor_times_the_threshold_counts():
    # "its position setpoint moves by MOVED_FACTOR x STUCK_M or more": the bound itself is included. Dyadic values,
    # so that the differences are exact: stuck_m = 2^-17 m, the setpoint steps MOVED_FACTOR x stuck_m (or just less).
    from legvision.models.stick_slip import MOVED_FACTOR

    stuck_m, t = 2.0**-17, np.arange(5) / 15.0
    q = np.full((5, 6), 0.375)
    for step, stuck in ((MOVED_FACTOR * stuck_m, 4), (MOVED_FACTOR * stuck_m - 2.0**-30, 0)):
        setpoint = 0.375 + step * np.arange(5)[:, None] * np.ones(6)
        s = stick_slip(t, q, setpoint, legs=[0], stroke=STROKE, stuck_m=stuck_m)
        assert (s["stick_intervals"], s["stuck_time_s"] * 15.0) == (min(stuck, 1), stuck)
