"""The plant's visuals posed by inverse kinematics (no simulation), for tests and image statistics.

`PosedLegsScene(cfg)` builds the real hexapod (`diagrams.plant.add_actuated_hexapod`, so the
images show exactly the closed loop's geometry and colours) with the rendered camera's sensor, and
optional box occluders registered directly with the SceneGraph. `render(X_WE)` sets the plant
state from inverse kinematics (eq. 2-3 of the 2006 paper) and returns the colour and label images.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box, GeometryInstance, PerceptionProperties, RenderLabel, Rgba
from pydrake.systems.framework import DiagramBuilder

from legvision.diagrams.plant import add_actuated_hexapod
from legvision.diagrams.rendered_camera import ensure_renderer, make_rgbd_sensor
from legvision.models.pose import Pose

OCCLUDER_RGBA = (0.85, 0.80, 0.55, 1.0)
OCCLUDER_LABEL = 900
STROKE_TOLERANCE = 1e-4  # m


@dataclass(frozen=True)
class Occluder:
    """A box of `size` (m) posed at X_WO (anchored in the world)."""

    X_WO: Pose
    size: tuple[float, float, float]


def _add_occluders(scene_graph, occluders) -> None:
    if not occluders:
        return
    source = scene_graph.RegisterSource("occluders")
    for k, occ in enumerate(occluders):
        instance = GeometryInstance(occ.X_WO.to_drake(), Box(*occ.size), f"occluder_{k}")
        props = PerceptionProperties()
        props.AddProperty("phong", "diffuse", Rgba(*OCCLUDER_RGBA))
        props.AddProperty("label", "id", RenderLabel(OCCLUDER_LABEL))
        instance.set_perception_properties(props)
        scene_graph.RegisterAnchoredGeometry(source, instance)


class PosedLegsScene:
    """The hexapod plant and the rendered camera's RgbdSensor, posed kinematically."""

    def __init__(self, cfg, occluders: tuple[Occluder, ...] = ()):
        self.cfg = cfg
        builder = DiagramBuilder()
        hexapod = add_actuated_hexapod(builder, cfg)
        # Poses logged by a simulation may sit a few micrometres outside the stroke (PD tracking):
        # posing for rendering tolerates STROKE_TOLERANCE beyond each limit.
        g = cfg.geometry
        tolerant = dataclasses.replace(g, stroke_min=g.stroke_min - STROKE_TOLERANCE, stroke_max=g.stroke_max + STROKE_TOLERANCE)
        self.hexapod = dataclasses.replace(hexapod, geometry=tolerant)
        scene_graph = self.hexapod.scene_graph
        ensure_renderer(scene_graph)
        _add_occluders(scene_graph, occluders)
        self.sensor = builder.AddSystem(make_rgbd_sensor(scene_graph, cfg.camera))
        builder.Connect(scene_graph.get_query_output_port(), self.sensor.query_object_input_port())
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self._sensor_context = self.sensor.GetMyContextFromRoot(self.context)
        self.observed_length = self.hexapod.observed_length  # the tube, from A_i
        plant = self.hexapod.plant
        self.leg_labels = [int(plant.GetBodyByName(f"tube_{i}").index()) for i in range(6)]

    def render(self, X_WE: Pose, label: bool = False):
        """Colour image (H, W, 4) uint8 RGBA at X_WE; with label=True also the label image (H, W) int."""
        self.hexapod.set_initial_pose(self.context, X_WE)
        rgba = np.array(self.sensor.color_image_output_port().Eval(self._sensor_context).data)
        return (rgba, self.label_image()) if label else rgba

    def label_image(self) -> np.ndarray:
        """Label image (H, W) int at the pose last rendered (body index of each tube, see leg_labels)."""
        return np.array(self.sensor.label_image_output_port().Eval(self._sensor_context).data)[..., 0]
