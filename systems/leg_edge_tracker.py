"""`LegEdgeTracker`: the leg-edge tracking of models.leg_edge_tracking as a Drake system, its memory in the context."""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue, Value
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from legvision.models.camera import CameraModel
from legvision.models.hexapod import HexapodGeometry
from legvision.models.leg_edge_tracking import LegEdgeTracking, TrackerMemory, TrackerSettings
from legvision.models.pose import Pose


class LegEdgeTracker(LeafSystem):
    """Colour image -> leg_edges (36), leg_visibility (6), leg_edge_uncertainty (12, rad), sampled at rate_hz.

    The image is read (hence rendered) only at the periodic update; outputs hold the last frame's
    result, so the system is a drop-in for LegCamera (docs/interfaces.md). Edges: eq. (15)-(16)
    of the 2006 paper, measured; uncertainty: 1-sigma rotation of each h^e from the fit residuals.

    Args:
        geometry, camera: the robot and camera models (A_i and the intrinsics are known).
        settings: TrackerSettings.
        rate_hz: frame rate of the camera.
        start_pose: X_WE at which tracking starts in the default context (`initialize` sets another).

    Context: abstract state `TrackerMemory` (`memory(context)`), discrete state holding the outputs.
    The `region_of_interest` output (col, row, width, height; from the memory only) is the part of the
    image the next frame needs (LegEdgeTracking.region_of_interest): connect it to a
    systems.region_of_interest_camera.RegionOfInterestCamera to render only that. A colour image of
    the full camera size is accepted as well (origin 0, 0).
    """

    def __init__(self, geometry: HexapodGeometry, camera: CameraModel, settings: TrackerSettings, rate_hz: float,
                 start_pose: Pose, phase_s: float = 0.0):
        super().__init__()
        self.tracking = LegEdgeTracking(geometry, camera, settings)
        memory = self.tracking.start(start_pose)
        self._image = self.DeclareAbstractInputPort("color_image", Value(ImageRgba8U(camera.width, camera.height)))
        self._memory_index = self.DeclareAbstractState(AbstractValue.Make(memory))
        self._edges_index = self.DeclareDiscreteState(memory.last.reshape(36))
        self._valid_index = self.DeclareDiscreteState(memory.known.astype(float))
        self._uncertainty_index = self.DeclareDiscreteState(12)
        self.DeclarePeriodicUnrestrictedUpdateEvent(1.0 / rate_hz, float(phase_s), self._on_frame)  # frames at k/rate + phase
        self.DeclareForcedUnrestrictedUpdateEvent(self._on_frame)  # CalcForcedUnrestrictedUpdate: one frame now
        self.DeclareStateOutputPort("leg_edges", self._edges_index)
        self.DeclareStateOutputPort("leg_visibility", self._valid_index)
        self.DeclareStateOutputPort("leg_edge_uncertainty", self._uncertainty_index)
        self._region_port = self.DeclareVectorOutputPort("region_of_interest", 4, self._calc_region,
                                                         {self.abstract_state_ticket(self._memory_index)})

    def memory(self, context) -> TrackerMemory:
        """The tracker memory of `context` (this system's own context)."""
        return context.get_abstract_state(self._memory_index).get_value()

    def initialize(self, context, X_WE: Pose) -> None:
        """Restart tracking in `context` from the exact edges at X_WE (the held outputs too; the
        acquisition cones of the legs not visible there: their directions at X_WE)."""
        memory = self.tracking.start(X_WE)
        context.SetAbstractState(self._memory_index, memory)
        context.SetDiscreteState(self._edges_index, memory.last.reshape(36))
        context.SetDiscreteState(self._valid_index, memory.known.astype(float))
        context.SetDiscreteState(self._uncertainty_index, np.zeros(12))

    def _calc_region(self, context, output):
        output.SetFromVector(np.array(self.tracking.region_of_interest(self.memory(context)), float))

    def _on_frame(self, context, state):
        image = self._image.Eval(context)
        cam = self.tracking.camera
        if (image.width(), image.height()) == (cam.width, cam.height):
            origin = (0, 0)
        else:
            c0, r0, w, h = np.round(self._region_port.Eval(context)).astype(int)  # cached
            if (image.width(), image.height()) != (w, h):
                raise RuntimeError(f"LegEdgeTracker: a {image.width()}x{image.height()} image is neither the full "
                                   f"image nor the requested region of interest {w}x{h}")
            origin = (c0, r0)
        memory, result = self.tracking.track(self.memory(context), image.data, origin)
        state.get_mutable_abstract_state(self._memory_index).set_value(memory)
        discrete = state.get_mutable_discrete_state()
        discrete.set_value(self._edges_index, result.edges.reshape(36))
        discrete.set_value(self._valid_index, result.valid.astype(float))
        discrete.set_value(self._uncertainty_index, result.uncertainty.reshape(12))
