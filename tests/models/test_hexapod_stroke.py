"""The stroke check at its ends: a leg exactly at q_min or q_max is inside; the error names the leg that is not."""
import numpy as np
import pytest

from legvision.models.errors import KinematicsError
from legvision.models.hexapod import forward_kinematics, within_stroke


def test_the_stroke_ends_are_inside_and_the_first_leg_outside_is_named(cfg):
    g = cfg.geometry
    q = np.array([g.stroke_min, g.stroke_max, g.stroke_min, g.stroke_max + 1e-6, g.stroke_min - 1e-6, g.stroke_min])
    assert within_stroke(g, q[[0, 1, 2, 5]].reshape(1, 4)).all()
    assert not within_stroke(g, q[None, :4]).any() and not within_stroke(g, q[None, 4:5]).any()
    with pytest.raises(KinematicsError, match=f"leg 3 length {g.stroke_max + 1e-6:.6f} m is outside the stroke"):
        forward_kinematics(g, q)
    q[3] = g.stroke_max
    with pytest.raises(KinematicsError, match="leg 4 length"):
        forward_kinematics(g, q)


def test_the_stroke_is_the_closed_interval_widened_by_tol(cfg):
    g = cfg.geometry
    for tol in (0.0, 1e-6):
        assert within_stroke(g, np.full(6, g.stroke_max + tol), tol=tol)  # both ends included
        assert within_stroke(g, np.full(6, g.stroke_min - tol), tol=tol)
        assert not within_stroke(g, np.full(6, g.stroke_max + tol + 1e-7), tol=tol)
        assert not within_stroke(g, np.full(6, g.stroke_min - tol - 1e-7), tol=tol)
