"""The schedule through the extremal configurations: configuration k on [(k-1) T + d, k T + d), 0 before d."""
import numpy as np

from legvision.systems.extremal_leg_command import ExtremalLegCommand


def test_the_schedule_and_the_command_of_each_configuration():
    targets = np.array([[0, 0, 0, 0, 0, 0], [1, 0, 0, 0, 0, 0], [1, 1, 0, 0, 0, 1]], dtype=bool)
    T, d, v = 2.0, 0.5, 0.03
    cmd = ExtremalLegCommand(targets, T, d, v)
    expected = {0.0: 0, 0.49: 0, 0.5: 1, 2.49: 1, 2.5: 2, 4.49: 2, 4.5: 2, 100.0: 2}
    assert {t: cmd.configuration_at(t) for t in expected} == expected
    context = cmd.CreateDefaultContext()
    for t, k in ((0.2, 0), (1.0, 1), (3.0, 2)):
        context.SetTime(t)
        np.testing.assert_array_equal(cmd.get_output_port().Eval(context), np.where(targets[k], v, -v))
