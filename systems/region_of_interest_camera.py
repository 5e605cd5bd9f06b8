"""A camera read out in a region of interest chosen at each frame (the colour image of the 2006 paper's camera).

Software rendering (VTK, llvmpipe) costs about 40 ns per pixel even for an empty scene (measured,
docs/image_loop.md), and the leg-edge tracker only looks at bands around the legs it predicts. Like
the ROI read-out of industrial cameras, this system renders only the requested rectangle of the
full image: a render camera with the same focal lengths and the principal point shifted by the
rectangle's origin (models.camera.CameraModel.region) gives exactly the full image's pixels there.
"""
from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.geometry import QueryObject
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from legvision.models.camera import CameraModel


class RegionOfInterestCamera(LeafSystem):
    """query_object + region (col, row, width, height) -> color_image (ImageRgba8U of the region's size).

    Args:
        camera: the full camera (intrinsics, X_WC).
        render_camera: callable CameraModel -> ColorRenderCamera (renderer name, pixel convention).
        parent_frame_id: the SceneGraph frame X_WC is given in (the world).
    """

    def __init__(self, camera: CameraModel, render_camera, parent_frame_id):
        super().__init__()
        self._camera, self._render_camera, self._frame = camera, render_camera, parent_frame_id
        self._X_PC = camera.X_WC.to_drake()
        self._query = self.DeclareAbstractInputPort("query_object", Value(QueryObject()))
        self._region = self.DeclareVectorInputPort("region", 4)
        self.DeclareAbstractOutputPort("color_image", lambda: Value(ImageRgba8U(camera.width, camera.height)),
                                       self._render, {self.all_input_ports_ticket()})

    def _render(self, context, output):
        region = np.round(self._region.Eval(context)).astype(int)
        query = self._query.Eval(context)
        output.set_value(query.RenderColorImage(self._render_camera(self._camera.region(region)), self._frame, self._X_PC))
