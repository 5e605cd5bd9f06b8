"""`MultiCameraLegFusion`: one leg direction u_i in the reference camera C0 from the edges of every camera.

A thin Drake shell over `models.multi_camera.fuse_leg_directions`: each camera's latched frame (from a
systems.frame_grabber.FrameGrabber) is used when it is fresh (at most `max_age_s` old at the time of
evaluation, the controller's update); a stale camera's legs count as unseen, never silently held. With
one camera it is `LegDirectionEstimator` (eq. 17).
"""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from legvision.models.multi_camera import edges_in_reference, fresh_cameras, fuse_leg_directions
from legvision.systems.leg_direction_estimator import valid_edge_pairs

# Edge uncertainties (rad) are floored at this before weighting: a tracker's fit can report ~0 on few points.
MIN_EDGE_SIGMA_RAD = float(np.deg2rad(0.002))


class MultiCameraLegFusion(LeafSystem):
    """Edges of K cameras -> `leg_directions` (18, u_i in C0, zeros where invalid), `leg_validity` (6),
    `legs_seen_per_camera` (K x 6: 1.0 where camera k's fresh frame holds both edges of leg i) and
    `camera_age` (K, s, at the time of evaluation; inf before a first frame).

    Args:
        R_C0C: (K, 3, 3) default rotation of each camera in C0 (identity first): the true one or a calibration's;
            a numeric parameter of the context (`set_camera_rotations`).
        up_C0: the base's up axis in C0 (the sign of every u_i: A_i -> B_i goes upwards).
        max_age_s: (K,) the oldest frame each camera may contribute.
        edge_sigma_rad: (K,) each camera's edge noise (1 sigma), for the weights 1/sigma^2 when it gives no
            per-edge uncertainty (its `leg_edge_uncertainty_k` input is zero).

    Inputs per camera k: `leg_edges_k` (36, in C_k), `leg_visibility_k` (6), `leg_edge_uncertainty_k` (12, rad;
    zeros: use edge_sigma_rad) and `sample_time_k` (1). Direct feedthrough.
    """

    def __init__(self, R_C0C, up_C0, max_age_s, edge_sigma_rad):
        super().__init__()
        R = np.asarray(R_C0C, float).reshape(-1, 3, 3)
        self.K = len(R)
        self._R_index = self.DeclareNumericParameter(BasicVector(R.ravel()))
        self._up = np.asarray(up_C0, float)
        self._max_age = np.asarray(max_age_s, float).reshape(self.K)
        self._sigma = np.maximum(np.asarray(edge_sigma_rad, float).reshape(self.K), MIN_EDGE_SIGMA_RAD)
        self._ports = []
        for k in range(self.K):
            self._ports.append({name: self.DeclareVectorInputPort(f"{name}_{k}", size) for name, size in
                                (("leg_edges", 36), ("leg_visibility", 6), ("leg_edge_uncertainty", 12), ("sample_time", 1))})
        self._cache = self.DeclareCacheEntry(
            "fused_leg_directions", ValueProducer(allocate=lambda: AbstractValue.Make(()), calc=self._calc),
            prerequisites_of_calc={self.all_input_ports_ticket(), self.time_ticket(), self.all_parameters_ticket()})
        cached = {self._cache.ticket()}
        self.DeclareVectorOutputPort("leg_directions", 18, lambda c, o: o.SetFromVector(self._cache.Eval(c)[0].ravel()), cached)
        self.DeclareVectorOutputPort("leg_validity", 6, lambda c, o: o.SetFromVector(self._cache.Eval(c)[1].astype(float)), cached)
        self.DeclareVectorOutputPort("legs_seen_per_camera", 6 * self.K,
                                     lambda c, o: o.SetFromVector(self._cache.Eval(c)[2].astype(float).ravel()), cached)
        self.DeclareVectorOutputPort("camera_age", self.K, lambda c, o: o.SetFromVector(self._cache.Eval(c)[3]), cached)

    def set_camera_rotations(self, context, R_C0C) -> None:
        """This run's camera rotations in C0 (K, 3, 3), e.g. from a calibration file."""
        context.get_mutable_numeric_parameter(self._R_index).SetFromVector(np.asarray(R_C0C, float).reshape(9 * self.K))

    def camera_rotations(self, context) -> np.ndarray:
        return context.get_numeric_parameter(self._R_index).get_value().reshape(self.K, 3, 3)

    def _calc(self, context, value):
        edges = np.stack([p["leg_edges"].Eval(context).reshape(6, 2, 3) for p in self._ports])
        visible = np.stack([p["leg_visibility"].Eval(context) > 0.5 for p in self._ports])
        sigma = np.stack([p["leg_edge_uncertainty"].Eval(context).reshape(6, 2) for p in self._ports])
        times = np.array([p["sample_time"].Eval(context)[0] for p in self._ports])
        now = context.get_time()
        fresh = fresh_cameras(times, now, self._max_age)
        seen = np.stack([valid_edge_pairs(edges[k, :, 0], edges[k, :, 1], visible[k]) for k in range(self.K)]) & fresh[:, None]
        sigma = np.where(sigma > 0, np.maximum(sigma, MIN_EDGE_SIGMA_RAD), self._sigma[:, None, None])
        u, valid, _ = fuse_leg_directions(edges_in_reference(edges, self.camera_rotations(context)), seen, self._up, 1.0 / sigma**2)
        value.set_value((u, valid, seen, now - times))
