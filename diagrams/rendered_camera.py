"""The rendered leg camera: Drake RgbdSensor + RenderEngineVtk at the configured camera, and the edge tracker.

`add_rendered_leg_camera(builder, hexapod, cfg)` is a drop-in for `LegCamera` (docs/interfaces.md):
its `leg_edges` (36, h^e in C oriented outwards as models.lines.cylinder_edges, zeros where
invalid) and `leg_visibility` (6) come from real pixels through `systems.leg_edge_tracker` (the
algorithm: models.leg_edge_tracking).

Lighting (measured, ../shared/DESIGN.md): VTK's default headlight darkens cylinder rims and shifts the
visible edge inwards, so the renderer uses a light background and two directional world lights.
Pixel convention (measured): models.camera puts pixel centres at integers, as Drake's CameraInfo
documents, but the VTK image comes out shifted by half a pixel: edges fitted in it matched a
model camera at (cx - 0.5, cy - 0.5) (mean edge error 0.007 deg instead of 0.026 deg). The
sensor is therefore given (cx + 0.5, cy + 0.5) so that its pixels follow models.camera.

Speed (measured, docs/image_loop.md): VTK's software render costs ~40 ns per pixel even for an empty
scene, so by default the tracker is fed by a systems.region_of_interest_camera.RegionOfInterestCamera
that renders, at each frame, only the rectangle around the legs the tracker predicts (the same pixels,
about half the render time). The full-image RgbdSensor stays in the diagram for its colour and label
images (rendered only when someone evaluates them).
"""
from __future__ import annotations

from dataclasses import dataclass

from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    LightParameter,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
)
from pydrake.math import RigidTransform
from pydrake.systems.sensors import CameraInfo, RgbdSensor

from legvision.models.camera import CameraModel
from legvision.models.leg_edge_tracking import TrackerSettings
from legvision.models.pose import Pose
from legvision.systems.leg_edge_tracker import LegEdgeTracker
from legvision.systems.region_of_interest_camera import RegionOfInterestCamera

RENDERER_NAME = "legvision_vtk"
BACKGROUND_RGB = (0.92, 0.92, 0.92)
LEG_RGBA = (0.15, 0.15, 0.18, 1.0)       # dark legs on a light scene: sharp silhouettes
VTK_PIXEL_SHIFT = 0.5  # see the module docstring
LIGHTS = (  # (direction in W, intensity)
    ((-1.0, 0.3, -1.0), 0.6),
    ((-1.0, -0.3, -0.3), 0.6),
)


def render_engine_params():
    """RenderEngineVtkParams: light background, two directional lights fixed in the world, no headlight."""

    lights = [LightParameter(type="directional", frame="world", direction=list(d), intensity=i) for d, i in LIGHTS]
    return RenderEngineVtkParams(default_clear_color=list(BACKGROUND_RGB), lights=lights)


def ensure_renderer(scene_graph, name: str = RENDERER_NAME) -> str:
    """Add the VTK renderer to `scene_graph` once (geometries registered earlier are added too)."""

    if not scene_graph.HasRenderer(name):
        scene_graph.AddRenderer(name, MakeRenderEngineVtk(render_engine_params()))
    return name


def render_camera_core(camera: CameraModel, renderer_name: str = RENDERER_NAME):
    """RenderCameraCore with the intrinsics of `camera` in the VTK pixel convention (module docstring)."""

    info = CameraInfo(camera.width, camera.height, camera.fx, camera.fy, camera.cx + VTK_PIXEL_SHIFT, camera.cy + VTK_PIXEL_SHIFT)
    return RenderCameraCore(renderer_name, info, ClippingRange(0.01, 20.0), RigidTransform())


def color_render_camera(camera: CameraModel, renderer_name: str = RENDERER_NAME):
    """ColorRenderCamera of `camera` (no window)."""

    return ColorRenderCamera(render_camera_core(camera, renderer_name), False)


def make_rgbd_sensor(scene_graph, camera: CameraModel, renderer_name: str = RENDERER_NAME):
    """An RgbdSensor welded to the world at X_WC with the intrinsics of `camera` (x right, y down, z forward)."""

    core = render_camera_core(camera, renderer_name)
    return RgbdSensor(
        scene_graph.world_frame_id(),
        camera.X_WC.to_drake(),
        ColorRenderCamera(core, False),
        DepthRenderCamera(core, DepthRange(0.01, 20.0)),
    )


@dataclass
class RenderedLegCamera:
    """Handles of the rendered camera in a diagram (ports as LegCamera's, plus the image and uncertainty)."""

    sensor: object
    tracker: object
    leg_edges_output: object
    leg_visibility_output: object
    leg_edge_uncertainty_output: object
    color_image_output: object
    label_image_output: object
    region_camera: object = None  # the RegionOfInterestCamera feeding the tracker (None: full images)

    def initialize(self, root_context, X_WE: Pose) -> None:
        """Restart tracking from the exact edges at a known platform pose (call after setting the plant state)."""
        self.tracker.initialize(self.tracker.GetMyMutableContextFromRoot(root_context), X_WE)


def add_rendered_leg_camera(builder, hexapod, cfg, rate_hz: float | None = None, start_pose: Pose | None = None,
                            region_of_interest: bool = True, camera: CameraModel | None = None, name_suffix: str = "",
                            phase_s: float = 0.0):
    """Add renderer, RgbdSensor and LegEdgeTracker to `builder` for the plant `hexapod` (docs/interfaces.md).

    rate_hz: frame rate (default camera.rendered_rate_hz of the configuration). start_pose: the known pose the
    tracker starts from (default the home pose, Section VI-B); use `.initialize` for another one later.
    region_of_interest: feed the tracker through a RegionOfInterestCamera (only the rectangle it needs
    is rendered); False: the full RgbdSensor image. Several cameras: `camera` (default cfg.camera) is the one
    to add, `name_suffix` tells its systems apart, `phase_s` delays its frames after k / rate_hz; every camera
    renders with the one VTK engine of the scene graph.
    """

    rate = cfg.camera_settings.rendered_rate_hz if rate_hz is None else float(rate_hz)
    model = cfg.camera if camera is None else camera
    ensure_renderer(hexapod.scene_graph)
    sensor = builder.AddSystem(make_rgbd_sensor(hexapod.scene_graph, model))
    sensor.set_name(f"rendered_leg_camera{name_suffix}")
    builder.Connect(hexapod.scene_graph.get_query_output_port(), sensor.query_object_input_port())
    settings = TrackerSettings(observed_length=hexapod.observed_length)
    start = cfg.geometry.home_pose() if start_pose is None else start_pose
    tracker = builder.AddSystem(LegEdgeTracker(cfg.geometry, model, settings, rate, start, phase_s=phase_s))
    tracker.set_name(f"leg_edge_tracker{name_suffix}")
    roi = None
    if region_of_interest:
        roi = builder.AddSystem(RegionOfInterestCamera(model, color_render_camera, hexapod.scene_graph.world_frame_id()))
        roi.set_name(f"region_of_interest_camera{name_suffix}")
        builder.Connect(hexapod.scene_graph.get_query_output_port(), roi.GetInputPort("query_object"))
        builder.Connect(tracker.GetOutputPort("region_of_interest"), roi.GetInputPort("region"))
        builder.Connect(roi.GetOutputPort("color_image"), tracker.get_input_port(0))
    else:
        builder.Connect(sensor.color_image_output_port(), tracker.get_input_port(0))
    return RenderedLegCamera(
        sensor,
        tracker,
        tracker.GetOutputPort("leg_edges"),
        tracker.GetOutputPort("leg_visibility"),
        tracker.GetOutputPort("leg_edge_uncertainty"),
        sensor.color_image_output_port(),
        sensor.label_image_output_port(),
        roi,
    )
