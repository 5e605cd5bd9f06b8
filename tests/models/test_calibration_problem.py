"""The extremal configurations of Section VI-C: all 2^6 corners of the stroke box, one leg moving at a time."""
import numpy as np

import pytest

from legvision.models.calibration_problem import assemble, check_leg_observability, extremal_leg_lengths
from legvision.models.errors import CalibrationError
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


def test_two_configurations_with_distinct_directions_are_enough_for_eq_39():
    # Eq. (39): the edge normals of a leg seen in configurations j satisfy h^e . A_i = -R; two configurations give four
    # normals, orthogonal to two distinct directions u_1, u_2, which span R^3. One configuration (two normals) does not.
    rng = np.random.default_rng(5)
    u = rng.normal(size=(2, 6, 3))
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    helper = np.cross(u, [0.0, 0.0, 1.0])
    t1 = helper / np.linalg.norm(helper, axis=-1, keepdims=True)
    t2 = np.cross(u, t1)
    edges = np.stack([0.6 * t1 + 0.8 * t2, 0.6 * t1 - 0.8 * t2], axis=2)  # (2, 6, 2, 3), both orthogonal to u
    check_leg_observability(edges, np.ones((2, 6), bool))
    with pytest.raises(CalibrationError, match="leg 0"):
        check_leg_observability(edges[:1], np.ones((1, 6), bool))
    seen = np.ones((2, 6), bool)
    seen[1, 3] = False  # leg 3 seen once
    with pytest.raises(CalibrationError, match="leg 3: seen in 1 configuration"):
        check_leg_observability(edges, seen)
    same = edges.copy()
    same[1] = edges[0]  # the same directions twice: rank 2
    with pytest.raises(CalibrationError, match="leg 0"):
        check_leg_observability(same, np.ones((2, 6), bool))
