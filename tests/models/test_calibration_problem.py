"""The extremal configurations of Section VI-C: all 2^6 corners of the stroke box, one leg moving at a time."""
import numpy as np

from legvision.models.calibration_problem import assemble, extremal_leg_lengths
from legvision.models.hexapod import inverse_kinematics


def test_the_64_corners_in_gray_code_order_labelled_by_the_legs_at_stroke_max(cfg):
    g = cfg.geometry
    corners = extremal_leg_lengths(g)
    labels = [label for label, _ in corners]
    q = np.array([q for _, q in corners])
    assert len(set(labels)) == 64 and all(len(label) == 6 and set(label) <= {"0", "1"} for label in labels)
    assert len({tuple(row) for row in q}) == 64 and set(np.unique(q)) == {g.stroke_min, g.stroke_max}
    for label, row in corners:
        np.testing.assert_array_equal(row == g.stroke_max, [c == "1" for c in label])
    assert np.all(np.sum(q[1:] != q[:-1], axis=1) == 1)  # consecutive corners differ by one leg
    assert labels[0] == "000000"


def test_assembled_corners_have_their_leg_lengths_with_the_platform_above_the_base(cfg):
    g = cfg.geometry
    for label, q in extremal_leg_lengths(g)[::9]:
        X = assemble(g, q)
        np.testing.assert_allclose(inverse_kinematics(g, X)[0], q, atol=1e-9)
        assert X.p[2] > 0.2, label
