"""Rendered images of a mechanism's observed bars (2005 paper, Section V-D): the hexapod's VTK engine, no plant.

`BarScene(camera, lens)` renders cylinders (the bars of models.mechanism.Mechanism.bars) with the same
RenderEngineVtk, lights, background and tube colour as the hexapod's rendered camera
(diagrams/rendered_camera.py, diagrams/plant.py). The pinhole image is rendered at twice the camera's
resolution and passed through the lens (models.lens.Lens.distort_image, OpenCV's plumb-bob model), as the
recordings of issue 18 are made. The bars are anchored visuals re-registered at every image: the
mechanism is posed kinematically, nothing is simulated.

Tessellation: the bars are a FACETS-sided mesh with smooth normals (silhouette within r (1 - cos(pi / FACETS)) of the
cylinder). Measured: neither this mesh (96 or 360 sides) nor Drake's own Cylinder removes the occasional kink of VTK's
silhouette (a 0.3-0.4 px offset with a step along one bar, 0.1 deg on that edge); 4x supersampling halves it
(docs/calibrate_mechanism.md).
"""
from __future__ import annotations

import numpy as np
from pydrake.common import MemoryFile
from pydrake.geometry import GeometryId, InMemoryMesh, MakeRenderEngineVtk, Mesh, PerceptionProperties, RenderLabel, Rgba
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.sensors import ImageRgba8U

from legvision.diagrams.plant import TUBE_COLOUR
from legvision.diagrams.rendered_camera import color_render_camera, render_engine_params
from legvision.models.camera import CameraModel
from legvision.models.lens import Lens

SUPERSAMPLE = 2  # pinhole render at 2x, then the lens (models.lens.Lens.distort_image)
BAR_LABEL = 100
FACETS = 96


def cylinder_obj(radius: float, facets: int = FACETS) -> str:
    """Wavefront OBJ text of a closed cylinder of `radius`, unit length along z, centred at the origin, smooth normals."""
    a = 2 * np.pi * np.arange(facets) / facets
    c, s = np.cos(a), np.sin(a)
    lines = [f"v {radius * x:.9f} {radius * y:.9f} {z}" for z in (-0.5, 0.5) for x, y in zip(c, s)]
    lines += ["v 0 0 -0.5", "v 0 0 0.5"]
    lines += [f"vn {x:.9f} {y:.9f} 0" for x, y in zip(c, s)] + ["vn 0 0 -1", "vn 0 0 1"]
    bottom, top, n = 2 * facets + 1, 2 * facets + 2, facets
    for k in range(facets):
        i, j = k + 1, (k + 1) % facets + 1
        lines.append(f"f {i}//{i} {j}//{j} {j + n}//{j} {i + n}//{i}")
        lines.append(f"f {bottom}//{n + 1} {j}//{n + 1} {i}//{n + 1}")
        lines.append(f"f {top}//{n + 2} {i + n}//{n + 2} {j + n}//{n + 2}")
    return "\n".join(lines) + "\n"


def scaled_camera(camera: CameraModel, factor: int) -> CameraModel:
    """The same camera at `factor` times the resolution (pixel centres c_f = f c + (f - 1) / 2, models.lens)."""
    f = int(factor)
    return CameraModel(camera.width * f, camera.height * f, camera.fx * f, camera.fy * f,
                       f * camera.cx + (f - 1) / 2, f * camera.cy + (f - 1) / 2, camera.X_WC)


class BarScene:
    """Cylinders of one radius seen by a camera through a lens; `render(start_W, end_W)` -> RGBA (H, W, 4) uint8."""

    def __init__(self, camera: CameraModel, lens: Lens | None = None, radius: float = 0.01, supersample: int = SUPERSAMPLE):
        """supersample: the pinhole render's resolution factor (1: no resampling; a pinhole lens only, or a
        ~0.1 px bend of the edges with their sub-pixel phase, models.lens.Lens.distort_image)."""
        self.camera, self.radius = camera, float(radius)
        self.lens = lens or Lens(camera.K, (0.0, 0.0, 0.0, 0.0, 0.0))
        self._fine = scaled_camera(camera, supersample)
        self._render_camera = color_render_camera(self._fine)
        self._engine = MakeRenderEngineVtk(render_engine_params())
        self._engine.UpdateViewpoint(camera.X_WC.to_drake())
        self._ids: list = []
        self._props = PerceptionProperties()
        self._props.AddProperty("phong", "diffuse", Rgba(*TUBE_COLOUR))
        self._props.AddProperty("label", "id", RenderLabel(BAR_LABEL))
        self._mesh = InMemoryMesh(mesh_file=MemoryFile(cylinder_obj(self.radius), ".obj", "bar.obj"))

    def render(self, start_W: np.ndarray, end_W: np.ndarray) -> np.ndarray:
        """The camera's image of the bars start_W[i] -> end_W[i] (m, 3), in the world frame of camera.X_WC."""
        for gid in self._ids:
            self._engine.RemoveGeometry(gid)
        self._ids = []
        for a, b in zip(np.asarray(start_W, float).reshape(-1, 3), np.asarray(end_W, float).reshape(-1, 3)):
            length = float(np.linalg.norm(b - a))
            gid = GeometryId.get_new_id()
            X_WG = RigidTransform(RotationMatrix.MakeFromOneVector((b - a) / length, 2), 0.5 * (a + b))
            self._engine.RegisterVisual(gid, Mesh(self._mesh, np.array([1.0, 1.0, length])), self._props, X_WG, False)
            self._ids.append(gid)
        image = ImageRgba8U(self._fine.width, self._fine.height)
        self._engine.RenderColorImage(self._render_camera, image)
        return self.lens.distort_image(np.array(image.data), (self.camera.width, self.camera.height))
