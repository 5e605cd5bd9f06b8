"""A render-only scene of the hexapod posed by inverse kinematics (no dynamics), for tests and image statistics.

Each leg is drawn as the observed cylinder of radius R from A_i along u_i (eq. 2-3 of the 2006
paper) of length `observed_length`, plus a thinner piston hanging from B_i; the platform and
the base are light discs. Extra boxes can be placed as occluders. `render(X_WE)` returns the
colour and label images the rendered camera would see at that pose, in a few tens of ms.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.hexapod import inverse_kinematics
from models.pose import Pose

PLATFORM_RGBA = (0.80, 0.76, 0.62, 1.0)
BASE_RGBA = (0.70, 0.70, 0.74, 1.0)
OCCLUDER_RGBA = (0.55, 0.35, 0.30, 1.0)


@dataclass(frozen=True)
class Occluder:
    """A box of `size` (m) posed at X_WO, drawn in front of whatever it hides."""

    X_WO: Pose
    size: tuple[float, float, float]


def rotation_z_along(u: np.ndarray) -> np.ndarray:
    """A rotation whose z axis is the unit vector u (the cylinder axis of Drake's Cylinder)."""
    z = np.asarray(u, float) / np.linalg.norm(u)
    x = np.cross([0.0, 1.0, 0.0], z)
    if np.linalg.norm(x) < 1e-6:
        x = np.cross([1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


class PosedLegsScene:
    """Plant of free bodies (legs, pistons, platform) placed kinematically, seen by the rendered camera."""

    def __init__(self, cfg, observed_length: float | None = None, occluders: tuple[Occluder, ...] = ()):
        from pydrake.geometry import Box, Cylinder
        from pydrake.math import RigidTransform
        from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
        from pydrake.multibody.tree import SpatialInertia
        from pydrake.systems.framework import DiagramBuilder

        from diagrams.rendered_camera import LEG_RGBA, ensure_renderer, make_rgbd_sensor

        g = cfg.geometry
        self.cfg = cfg
        self.observed_length = float(observed_length or g.stroke_min - 0.05)
        piston = g.stroke_max - self.observed_length + 0.02
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        ensure_renderer(scene_graph)
        inertia = SpatialInertia.SolidBoxWithMass(1.0, 0.05, 0.05, 0.05)
        self.legs, self.pistons = [], []
        for i in range(6):
            leg = plant.AddRigidBody(f"leg{i}", inertia)
            L = self.observed_length
            plant.RegisterVisualGeometry(leg, RigidTransform([0, 0, L / 2]), Cylinder(g.leg_radius, L), f"leg{i}", np.array(LEG_RGBA))
            self.legs.append(leg)
        for i in range(6):
            rod = plant.AddRigidBody(f"piston{i}", inertia)
            plant.RegisterVisualGeometry(rod, RigidTransform([0, 0, -piston / 2]), Cylinder(0.5 * g.leg_radius, piston), f"piston{i}", np.array(LEG_RGBA))
            self.pistons.append(rod)
        self.platform = plant.AddRigidBody("platform", inertia)
        r_p = float(np.linalg.norm(g.p_EB[0])) + 0.025
        plant.RegisterVisualGeometry(self.platform, RigidTransform([0, 0, 0.006]), Cylinder(r_p, 0.012), "platform", np.array(PLATFORM_RGBA))
        r_b = float(np.linalg.norm(g.p_WA[0])) + 0.05
        plant.RegisterVisualGeometry(plant.world_body(), RigidTransform([0, 0, -0.01]), Cylinder(r_b, 0.02), "base", np.array(BASE_RGBA))
        for k, occ in enumerate(occluders):
            plant.RegisterVisualGeometry(plant.world_body(), occ.X_WO.to_drake(), Box(*occ.size), f"occluder{k}", np.array(OCCLUDER_RGBA))
        plant.Finalize()
        self.sensor = builder.AddSystem(make_rgbd_sensor(scene_graph, cfg.camera))
        builder.Connect(scene_graph.get_query_output_port(), self.sensor.query_object_input_port())
        self.plant = plant
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self._plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self._sensor_context = self.sensor.GetMyContextFromRoot(self.context)
        self.leg_labels = [int(leg.index()) for leg in self.legs]

    def set_pose(self, X_WE: Pose) -> None:
        """Place legs, pistons and platform at the platform pose X_WE (inverse kinematics, eq. 2-3)."""
        from pydrake.math import RigidTransform, RotationMatrix

        g = self.cfg.geometry
        _, u_W = inverse_kinematics(g, X_WE)
        p_WB = X_WE.apply(g.p_EB)
        for i in range(6):
            R = RotationMatrix(rotation_z_along(u_W[i]))
            self.plant.SetFreeBodyPose(self._plant_context, self.legs[i], RigidTransform(R, g.p_WA[i]))
            self.plant.SetFreeBodyPose(self._plant_context, self.pistons[i], RigidTransform(R, p_WB[i]))
        self.plant.SetFreeBodyPose(self._plant_context, self.platform, X_WE.to_drake())

    def render(self, X_WE: Pose) -> tuple[np.ndarray, np.ndarray]:
        """Colour (H, W, 4) uint8 RGBA and label (H, W) int images at X_WE."""
        self.set_pose(X_WE)
        rgba = np.array(self.sensor.color_image_output_port().Eval(self._sensor_context).data)
        label = np.array(self.sensor.label_image_output_port().Eval(self._sensor_context).data)[..., 0]
        return rgba, label
