"""`LegDirectionEstimator`: leg directions u_i and axis lines from the measured edges (eq. 17)."""
from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from models.camera import CameraModel
from models.hexapod import HexapodGeometry
from models.lines import axis_from_edges

# Edges closer to parallel than this (|h^e1 x h^e2|) give no usable vanishing point.
MIN_EDGE_CROSS = 1e-6


def estimate_leg_directions(e1: np.ndarray, e2: np.ndarray, visible: np.ndarray, up_C: np.ndarray, radius: float):
    """Eq. (17) and the inverse of eq. (15)-(16) for six legs.

    e1, e2: (6, 3) edges; visible: (6,) bool; up_C: the base's up axis in C, the sign reference
    (every leg of this robot goes upwards from A_i to B_i). Returns u (6, 3), the axis lines
    (6, 7) = (u, h_dir, h) and the validity (6,) bool; invalid legs get zeros.
    """
    cross = np.linalg.norm(np.cross(e1, e2), axis=1)
    valid = visible & np.all(np.isfinite(e1) & np.isfinite(e2), axis=1) & (cross > MIN_EDGE_CROSS)
    u = np.zeros((6, 3))
    axes = np.zeros((6, 7))
    if valid.any():
        uu, h_dir, h = axis_from_edges(e1[valid], e2[valid], radius, up_C)
        u[valid] = uu
        axes[valid] = np.concatenate([uu, h_dir, np.reshape(h, (-1, 1))], axis=1)
    return u, axes, valid


class LegDirectionEstimator(LeafSystem):
    """From the edges of each leg, u_i (eq. 17) with the sign of A_i -> B_i, the axis line and validity.

    Args:
        geometry: the hexapod (leg radius, for the axis distance h).
        camera: its pose X_WC gives the sign reference, the base's up axis in C.

    Inputs `leg_edges` (36) and `leg_visibility` (6), as output by `LegCamera` or a rendered camera.
    Outputs `leg_directions` (18, u_i in C; zeros where invalid), `leg_axes` (42: per leg u, h_dir,
    h of the axis line) and `leg_validity` (6: 1.0 valid). A leg is valid when it is visible, its
    edges are finite and not parallel. Direct feedthrough, recomputed only when the inputs change.
    """

    def __init__(self, geometry: HexapodGeometry, camera: CameraModel):
        super().__init__()
        self._radius = geometry.leg_radius
        self._up_C = camera.X_CW.rotate(np.array([0.0, 0.0, 1.0]))
        self._edges_port = self.DeclareVectorInputPort("leg_edges", 36)
        self._visibility_port = self.DeclareVectorInputPort("leg_visibility", 6)
        inputs = {self._edges_port.ticket(), self._visibility_port.ticket()}
        self._last = (None, None)  # (inputs, result): the three outputs share one computation
        self.DeclareVectorOutputPort("leg_directions", 18, self._calc_directions, prerequisites_of_calc=inputs)
        self.DeclareVectorOutputPort("leg_axes", 42, self._calc_axes, prerequisites_of_calc=inputs)
        self.DeclareVectorOutputPort("leg_validity", 6, self._calc_validity, prerequisites_of_calc=inputs)

    def _estimate(self, context):
        key = np.concatenate([self._edges_port.Eval(context), self._visibility_port.Eval(context)])
        if self._last[0] is None or not np.array_equal(key, self._last[0]):
            edges = key[:36].reshape(6, 2, 3)
            result = estimate_leg_directions(edges[:, 0], edges[:, 1], key[36:] > 0.5, self._up_C, self._radius)
            self._last = (key, result)
        return self._last[1]

    def _calc_directions(self, context, output):
        output.SetFromVector(self._estimate(context)[0].reshape(18))

    def _calc_axes(self, context, output):
        output.SetFromVector(self._estimate(context)[1].reshape(42))

    def _calc_validity(self, context, output):
        output.SetFromVector(self._estimate(context)[2].astype(float))
