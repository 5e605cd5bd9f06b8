import math

import numpy as np
import pytest

from legvision.models.errors import VisibilityError
from legvision.models.lines import (
    axis_from_edges,
    closest_point_to_origin,
    cylinder_edges,
    direction_from_edges,
    plucker_from_point_direction,
)
from legvision.models.so3 import unit


def random_lines(rng, n):
    p = rng.normal(size=(n, 3)) * 0.3 + np.array([0, 0, 1.0])
    u = unit(rng.normal(size=(n, 3)))
    return p, u


def test_binormalized_plucker_is_independent_of_the_point(rng):
    """Eq. (4): A x u = B x u = h h_dir for any two points of the line."""
    p, u = random_lines(rng, 20)
    u1, h1, s1 = plucker_from_point_direction(p, u)
    u2, h2, s2 = plucker_from_point_direction(p + 0.37 * u, u)
    assert np.allclose(h1, h2) and np.allclose(s1, s2)
    assert np.allclose(np.linalg.norm(h1, axis=1), 1.0)
    assert np.allclose(np.sum(h1 * u1, axis=1), 0.0)
    # h is the distance of the line to the origin.
    closest = closest_point_to_origin(u1, h1, s1)
    assert np.allclose(np.linalg.norm(closest, axis=1), s1)
    assert np.allclose(np.cross(closest, u1), s1[:, None] * h1)


def test_image_line_contains_the_projection_of_every_point(rng):
    """Eq. (1): h_x x + h_y y + h_z = 0 for the normalized image (x, y) of any point of the line."""
    p, u = random_lines(rng, 10)
    _, h_dir, _ = plucker_from_point_direction(p, u)
    for t in (-0.2, 0.0, 0.3):
        P = p + t * u
        xy1 = P / P[:, 2:3]
        assert np.allclose(np.sum(h_dir * xy1, axis=1), 0.0, atol=1e-12)


def test_cylinder_edges_are_tangent_and_oriented_outwards(rng):
    """Eq. (37)-(38): h^e . A = -R for both edges and any point A of the axis."""
    p, u = random_lines(rng, 30)
    R = 0.02
    uu, hd, h = plucker_from_point_direction(p, u)
    e1, e2 = cylinder_edges(uu, hd, h, R)
    for e in (e1, e2):
        assert np.allclose(np.linalg.norm(e, axis=1), 1.0)
        for t in (-0.5, 0.0, 0.25):
            assert np.allclose(np.sum(e * (p + t * u), axis=1), -R, atol=1e-12)
    # The two interpretation planes are distinct and both contain the axis direction.
    assert np.allclose(np.sum(e1 * uu, axis=1), 0.0) and np.allclose(np.sum(e2 * uu, axis=1), 0.0)
    assert np.all(np.linalg.norm(e1 - e2, axis=1) > 1e-3)


def test_cylinder_edges_are_tangent_to_the_cylinder_surface(rng):
    """Independent check: the plane through the optical centre with normal h^e touches the cylinder."""
    p, u = random_lines(rng, 10)
    R = 0.03
    uu, hd, h = plucker_from_point_direction(p, u)
    e1, e2 = cylinder_edges(uu, hd, h, R)
    for e in (e1, e2):
        # Distance from the axis to the plane {x: e.x = 0} equals R (u lies in the plane).
        assert np.allclose(np.abs(np.sum(e * p, axis=1)), R)


def test_direction_and_axis_are_recovered_from_the_edges(rng):
    """Eq. (17) recovers u exactly without noise; the full axis line comes back too."""
    p, u = random_lines(rng, 30)
    R = 0.02
    uu, hd, h = plucker_from_point_direction(p, u)
    e1, e2 = cylinder_edges(uu, hd, h, R)
    assert np.allclose(direction_from_edges(e1, e2), uu, atol=1e-12)
    u2, hd2, h2 = axis_from_edges(e1, e2, R)
    assert np.allclose(u2, uu, atol=1e-12) and np.allclose(hd2, hd, atol=1e-12) and np.allclose(h2, h, atol=1e-12)


def test_sign_reference_makes_edge_order_irrelevant(rng):
    p, u = random_lines(rng, 10)
    uu, hd, h = plucker_from_point_direction(p, u)
    e1, e2 = cylinder_edges(uu, hd, h, 0.02)
    ref = uu + 0.3 * rng.normal(size=uu.shape) * 0.1
    assert np.allclose(direction_from_edges(e2, e1, ref), uu)
    assert np.allclose(direction_from_edges(-e1, e2, ref), uu)
    u2, hd2, h2 = axis_from_edges(e2, e1, 0.02, ref)
    # Swapping the edges reverses nothing physical: same oriented line as before.
    assert np.allclose(u2, uu) and np.allclose(np.cross(u2, h2[:, None] * hd2), np.cross(uu, h[:, None] * hd))


def test_degenerate_cylinder_is_refused():
    u, hd, h = plucker_from_point_direction(np.array([0.01, 0, 0.0]), np.array([0, 1.0, 0]))
    with pytest.raises(VisibilityError):
        cylinder_edges(u, hd, h, 0.02)


def test_plucker_coordinates_do_not_depend_on_the_length_of_the_direction(rng):
    # Eq. (4) takes the line's direction: u and 2.5 u (or a segment B - A, as the bar tracker passes) are the same line.
    p, u = random_lines(rng, 10)
    scale = rng.uniform(0.1, 3.0, size=(10, 1))
    u1, h1, s1 = plucker_from_point_direction(p, u)
    u2, h2, s2 = plucker_from_point_direction(p, scale * u)
    np.testing.assert_allclose(u2, u1, atol=1e-15)
    np.testing.assert_allclose(h2, h1, atol=1e-14)
    np.testing.assert_allclose(s2, s1, atol=1e-15)
    np.testing.assert_allclose(s1, np.linalg.norm(np.cross(p, u), axis=1), atol=1e-15)  # h = |p x u| for a unit u


def test_an_optical_centre_on_the_cylinder_surface_is_refused():
    """Eq. (15)-(16) need h > R: at h = R (the centre on the surface) cos(theta) = 0 and both edges coincide."""
    u, h_dir, h = plucker_from_point_direction(np.array([0.25, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]))
    assert h == 0.25  # exact: |(0.25, 0, 0) x (0, 0, 1)|
    with pytest.raises(VisibilityError, match="inside a leg cylinder"):
        cylinder_edges(u, h_dir, h, 0.25)
    e1, e2 = cylinder_edges(u, h_dir, h, math.nextafter(0.25, 0.0))  # just outside: two distinct edges
    assert np.all(np.isfinite(e1)) and not np.allclose(e1, e2)
