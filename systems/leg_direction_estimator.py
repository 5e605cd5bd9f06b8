"""`LegDirectionEstimator`: leg directions u_i and axis lines from the measured edges (eq. 17)."""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from legvision.models.camera import CameraModel
from legvision.models.hexapod import HexapodGeometry
from legvision.models.lines import axis_from_edges

# Edges closer to parallel than this (|h^e1 x h^e2|) give no usable vanishing point.
MIN_EDGE_CROSS = 1e-6


def valid_edge_pairs(e1: np.ndarray, e2: np.ndarray, visible: np.ndarray) -> np.ndarray:
    """(6,) bool: visible, finite, and not parallel (|e1 x e2|^2 = |e1|^2 |e2|^2 - (e1.e2)^2, no cross product needed)."""
    with np.errstate(invalid="ignore"):
        cross_sq = np.sum(e1 * e1, axis=1) * np.sum(e2 * e2, axis=1) - np.sum(e1 * e2, axis=1) ** 2
        return visible & np.isfinite(cross_sq) & (cross_sq > MIN_EDGE_CROSS**2)


def estimate_leg_directions(e1: np.ndarray, e2: np.ndarray, visible: np.ndarray, up_C: np.ndarray):
    """Eq. (17) for six legs: u (6, 3), zeros where invalid, and the validity (6,) bool.

    up_C: the base's up axis in C, the sign reference (every leg of this robot goes upwards from
    A_i to B_i), so the result does not depend on the order or orientation of the edges.
    The arithmetic of valid_edge_pairs and models.lines.direction_from_edges (the same bits), on the
    six legs at once with the vectors as the columns of (3, 6) arrays (the per-sample path).
    """
    a, b = e1.T, e2.T
    with np.errstate(invalid="ignore", divide="ignore"):
        cross_sq = _sum3(a * a) * _sum3(b * b) - _sum3(a * b) ** 2
        valid = visible & np.isfinite(cross_sq) & (cross_sq > MIN_EDGE_CROSS**2)
        c = a[_P1] * b[_P2] - a[_P2] * b[_P1]
        n = np.sqrt(_sum3(c * c))
        u = c / np.where(n > 0, n, 1.0)
        s = np.sign(_sum3(u * up_C[:, None]))
        u = (u * np.where(s == 0, 1.0, s)).T
    return np.where(valid[:, None], u, 0.0), valid


# Row permutations of (3, n) arrays: a x b = a[_P1] * b[_P2] - a[_P2] * b[_P1] (models.so3.cross's products).
_P1, _P2 = np.array([1, 2, 0]), np.array([2, 0, 1])


def _sum3(v: np.ndarray) -> np.ndarray:
    """Column sums of v (3, n), in the order np.sum(axis=-1) adds a (6, 3) array's rows: (x + y) + z."""
    return (v[0] + v[1]) + v[2]


def estimate_leg_axes(e1: np.ndarray, e2: np.ndarray, valid: np.ndarray, up_C: np.ndarray, radius: float) -> np.ndarray:
    """The axis lines (6, 7) = (u, h_dir, h) by inverting eq. (15)-(16); zeros where invalid."""
    axes = np.zeros((6, 7))
    if valid.any():
        u, h_dir, h = axis_from_edges(e1[valid], e2[valid], radius, up_C)
        axes[valid] = np.concatenate([u, h_dir, np.reshape(h, (-1, 1))], axis=1)
    return axes


class LegDirectionEstimator(LeafSystem):
    """From the edges of each leg, u_i (eq. 17) with the sign of A_i -> B_i, the axis line and validity.

    Args:
        geometry: the hexapod (leg radius, for the axis distance h).
        camera: its pose X_WC gives the sign reference, the base's up axis in C.

    Inputs `leg_edges` (36) and `leg_visibility` (6), as output by `LegCamera` or a rendered camera.
    Outputs `leg_directions` (18, u_i in C; zeros where invalid), `leg_validity` (6: 1.0 valid) and
    `leg_axes` (42: per leg u, h_dir, h of the axis line; computed only when asked for). A leg is
    valid when it is visible and its edges are finite and not parallel. Direct feedthrough.
    """

    def __init__(self, geometry: HexapodGeometry, camera: CameraModel):
        super().__init__()
        self._radius = geometry.leg_radius
        self._up_C = camera.X_CW.rotate(np.array([0.0, 0.0, 1.0]))
        self._edges_port = self.DeclareVectorInputPort("leg_edges", 36)
        self._visibility_port = self.DeclareVectorInputPort("leg_visibility", 6)
        inputs = {self._edges_port.ticket(), self._visibility_port.ticket()}
        # The outputs share one computation, cached in the context: (e1, e2, u, valid).
        self._estimate_cache = self.DeclareCacheEntry(
            "leg_direction_estimate", ValueProducer(allocate=lambda: AbstractValue.Make(()), calc=self._calc_estimate),
            prerequisites_of_calc=inputs)
        cached = {self._estimate_cache.ticket()}
        self.DeclareVectorOutputPort("leg_directions", 18, self._calc_directions, prerequisites_of_calc=cached)
        self.DeclareVectorOutputPort("leg_validity", 6, self._calc_validity, prerequisites_of_calc=cached)
        self.DeclareVectorOutputPort("leg_axes", 42, self._calc_axes, prerequisites_of_calc=cached)

    def _calc_estimate(self, context, value):
        edges = self._edges_port.Eval(context).reshape(6, 2, 3)
        e1, e2 = edges[:, 0], edges[:, 1]
        visible = self._visibility_port.Eval(context) > 0.5
        value.set_value((e1, e2, *estimate_leg_directions(e1, e2, visible, self._up_C)))

    def _estimate(self, context):
        return self._estimate_cache.Eval(context)

    def _calc_directions(self, context, output):
        output.SetFromVector(self._estimate(context)[2].reshape(18))

    def _calc_validity(self, context, output):
        output.SetFromVector(self._estimate(context)[3].astype(float))

    def _calc_axes(self, context, output):
        e1, e2, _, valid = self._estimate(context)
        output.SetFromVector(estimate_leg_axes(e1, e2, valid, self._up_C, self._radius).reshape(42))
