"""segment_on_line: the feet of two pixels on a line n . p + c = 0 (|n| = 1) and the unit tangent between them, on lines
whose feet are known by construction."""
import numpy as np

from legvision.models.image_line_fit import segment_on_line


def test_the_feet_on_a_vertical_line_are_the_points_moved_horizontally():
    l = np.array([1.0, 0.0, -5.0])  # x = 5
    f0, t, length = segment_on_line(l, np.array([2.0, 1.0]), np.array([7.0, 4.0]))
    np.testing.assert_allclose(f0, [5.0, 1.0])
    np.testing.assert_allclose(t, [0.0, 1.0])
    assert length == 3.0


def test_the_feet_on_an_oblique_line_lie_on_it_and_are_the_closest_points(rng):
    n = np.array([0.6, 0.8])
    l = np.r_[n, -2.0]  # 0.6 x + 0.8 y = 2
    for _ in range(3):
        p0, p1 = rng.uniform(-10, 10, size=(2, 2))
        f0, t, length = segment_on_line(l, p0, p1)
        f1 = f0 + length * t
        for p, f in ((p0, f0), (p1, f1)):
            assert abs(n @ f + l[2]) < 1e-12  # on the line
            assert abs((p - f) @ np.array([-0.8, 0.6])) < 1e-12  # p - f along the normal: the closest point
        assert abs(np.linalg.norm(t) - 1.0) < 1e-12 and (p1 - p0) @ t > 0  # from p0 towards p1
