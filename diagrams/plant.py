"""The multibody hexapod: six closed U-P-S loops in a discrete (SAP) MultibodyPlant.

Topology (2006 paper, Section II, eq. 2-3): base body welded to the world (W = base);
for each leg i a universal joint at A_i carries the tube, an actuated prismatic joint along the
tube's z axis carries the piston whose body origin is the leg tip, and a ball constraint joins
the tip to the point B_i of the free platform body "platform" (frame E). The prismatic joint
position is the leg length q_i = ||A_iB_i|| of eq. (2), so the encoders read it directly.

`add_actuated_hexapod(builder, cfg)` adds plant, scene graph, leg encoders and the leg velocity
actuation (diagrams/actuation.py) and returns an `ActuatedHexapod` (docs/interfaces.md).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Box, Cylinder, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, ApplyMultibodyPlantConfig, MultibodyPlantConfig
from pydrake.multibody.tree import FixedOffsetFrame, PrismaticJoint, SpatialInertia, UniversalJoint, UnitInertia

from legvision.systems.leg_encoders import LegEncoders
from legvision.systems.leg_velocity_actuation import DEFAULT_KD, DEFAULT_KP, DEFAULT_MAX_LEG_SPEED, LegVelocityActuation, set_pd_gains
from legvision.models.errors import KinematicsError
from legvision.models.hexapod import HexapodGeometry, inverse_kinematics, within_stroke
from legvision.models.occlusion import (
    BASE_DISC_MARGIN,
    BASE_DISC_OFFSET,
    BASE_DISC_THICKNESS,
    PISTON_LENGTH,
    PISTON_RADIUS_RATIO,
    PLATFORM_DISC_MARGIN,
    PLATFORM_DISC_OFFSET,
    PLATFORM_DISC_THICKNESS,
    TUBE_LENGTH,
)
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec

# Visual layout (m, in models/occlusion.py: the geometric camera's occlusion model uses the same
# shapes) and colours (RGBA). The observed cylinder is the tube: radius leg_radius,
# axis through A_i, from A_i towards B_i. Dark tubes stand out against a light background.
TUBE_COLOUR = (0.08, 0.10, 0.16, 1.0)
PISTON_COLOUR = (0.55, 0.57, 0.60, 1.0)
BASE_COLOUR = (0.80, 0.82, 0.86, 1.0)  # light: the dark tubes stand out in front of it too
PLATFORM_COLOUR = (0.80, 0.35, 0.15, 1.0)

# Light legs: tube and piston masses (kg). A heavier piston stiffens SAP's regularized ball
# constraint (its compliance scales with the inverse effective mass): 0.03 kg gave 1.2 um of
# violation under the platform weight at a 5 ms step, 0.15 kg gives ~0.3 um (docs/plant.md).
TUBE_MASS = 0.2
PISTON_MASS = 0.15


def frame_with_z_along(u: np.ndarray) -> np.ndarray:
    """R_WF of a frame whose z axis is the unit vector u (shortest rotation from e_z)."""
    u = np.asarray(u, dtype=float) / np.linalg.norm(u)
    axis = np.cross([0.0, 0.0, 1.0], u)
    s, c = np.linalg.norm(axis), u[2]
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    return rotation_from_rotvec(axis / s * np.arctan2(s, c))


def universal_angles(d_F: np.ndarray) -> tuple[float, float]:
    """Angles (theta1 about Fx, theta2 about Iy) of a Drake UniversalJoint whose M z axis is d_F.

    R_FM = Rx(theta1) Ry(theta2), so R_FM e_z = (sin t2, -sin t1 cos t2, cos t1 cos t2).
    """
    d = np.asarray(d_F, dtype=float) / np.linalg.norm(d_F)
    return float(np.arctan2(-d[1], d[2])), float(np.arcsin(np.clip(d[0], -1.0, 1.0)))


def _cylinder_inertia(mass: float, radius: float, length: float, z_offset: float):
    """Solid cylinder along z whose centre of mass is at z_offset in the body frame."""
    unit = UnitInertia.SolidCylinder(radius, length, [0.0, 0.0, 1.0])
    return SpatialInertia(mass, [0.0, 0.0, z_offset], unit.ShiftFromCenterOfMass([0.0, 0.0, -z_offset]))


@dataclass
class ActuatedHexapod:
    """The hexapod in a diagram: plant, scene graph, ports and state helpers (docs/interfaces.md)."""

    geometry: HexapodGeometry
    plant: object
    scene_graph: object
    platform_body_index: object
    command_input: object
    leg_lengths_output: object
    body_poses_output: object
    actuation: object
    encoders: object
    universal_joints: list = field(default_factory=list)
    prismatic_joints: list = field(default_factory=list)
    pistons: list = field(default_factory=list)
    R_WF: list = field(default_factory=list)  # orientation of each universal joint's base frame
    observed_length: float = TUBE_LENGTH  # length (m) from A_i of the observed cylinder (the tube)

    def set_initial_pose(self, root_context, X_WE: Pose) -> np.ndarray:
        """Plant state and actuation integrator from inverse kinematics (eq. 2-3), zero velocity.

        Raises KinematicsError when a leg would leave the stroke. Returns the leg lengths q.
        """
        q, u_W = inverse_kinematics(self.geometry, X_WE)
        if not within_stroke(self.geometry, q):
            raise KinematicsError(
                "initial pose needs leg lengths " + ", ".join(f"{v:.4f}" for v in q)
                + f" m, outside the stroke [{self.geometry.stroke_min}, {self.geometry.stroke_max}] m"
            )
        context = self.plant.GetMyMutableContextFromRoot(root_context)
        for i in range(6):
            t1, t2 = universal_angles(self.R_WF[i].T @ u_W[i])
            self.universal_joints[i].set_angles(context, [t1, t2])
            self.universal_joints[i].set_angular_rates(context, [0.0, 0.0])
            self.prismatic_joints[i].set_translation(context, q[i])
            self.prismatic_joints[i].set_translation_rate(context, 0.0)
        platform = self.plant.get_body(self.platform_body_index)
        self.plant.SetFreeBodyPose(context, platform, X_WE.to_drake())
        self.plant.SetFreeBodySpatialVelocity(context, platform, SpatialVelocity(np.zeros(3), np.zeros(3)))
        self.actuation.set_target(self.actuation.GetMyMutableContextFromRoot(root_context), q)
        return q

    def platform_pose(self, root_context) -> Pose:
        """X_WE of the platform body, read from the plant."""
        context = self.plant.GetMyContextFromRoot(root_context)
        body = self.plant.get_body(self.platform_body_index)
        return Pose.from_drake(self.plant.EvalBodyPoseInWorld(context, body))

    def leg_lengths(self, root_context) -> np.ndarray:
        """The six prismatic joint positions q_i (m)."""
        context = self.plant.GetMyContextFromRoot(root_context)
        return np.array([j.get_translation(context) for j in self.prismatic_joints])

    def constraint_violation(self, root_context) -> float:
        """max_i ||piston tip - B_i|| (m): how far the six ball constraints are from closed."""
        context = self.plant.GetMyContextFromRoot(root_context)
        X_WE = self.platform_pose(root_context)
        p_WB = X_WE.apply(self.geometry.p_EB)
        tips = np.array([self.plant.EvalBodyPoseInWorld(context, b).translation() for b in self.pistons])
        return float(np.max(np.linalg.norm(tips - p_WB, axis=1)))


def build_hexapod_plant(builder, cfg, kp: float = DEFAULT_KP, kd: float = DEFAULT_KD):
    """Add the discrete SAP MultibodyPlant of the hexapod (finalized) and its SceneGraph.

    The default context holds the home pose (all legs at q_min). PD gains (kp, kd) go on each
    prismatic joint actuator. Returns (plant, scene_graph, parts) with parts = dict(platform,
    universal_joints, prismatic_joints, pistons, actuators, R_WF).
    """
    g: HexapodGeometry = cfg.geometry
    robot = cfg.raw["robot"]
    time_step = float(cfg.raw["simulation"]["time_step"])
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    ApplyMultibodyPlantConfig(MultibodyPlantConfig(time_step=time_step, discrete_contact_approximation="sap"), plant)

    # Base: welded to the world; W = base frame. Its visual disc lies just below z = 0.
    base_radius = float(np.max(np.linalg.norm(g.p_WA[:, :2], axis=1)))
    base = plant.AddRigidBody("base", SpatialInertia.SolidCylinderWithMass(5.0, base_radius, 0.02, [0, 0, 1]))
    plant.WeldFrames(plant.world_frame(), base.body_frame(), RigidTransform())
    plant.RegisterVisualGeometry(
        base, RigidTransform([0.0, 0.0, BASE_DISC_OFFSET]), Cylinder(base_radius + BASE_DISC_MARGIN, BASE_DISC_THICKNESS),
        "base_disc", np.array(BASE_COLOUR),
    )

    # Platform: free body E, mass from the configuration, a thin disc just above the B_i plane.
    platform_radius = float(np.max(np.linalg.norm(g.p_EB[:, :2], axis=1)))
    mass = float(robot["platform_mass"])
    platform = plant.AddRigidBody(
        "platform", SpatialInertia(mass, np.zeros(3), UnitInertia.SolidCylinder(platform_radius, 0.02, [0, 0, 1]))
    )
    plant.RegisterVisualGeometry(
        platform, RigidTransform([0.0, 0.0, PLATFORM_DISC_OFFSET]),
        Cylinder(platform_radius + PLATFORM_DISC_MARGIN, PLATFORM_DISC_THICKNESS), "platform_disc",
        np.array(PLATFORM_COLOUR),
    )
    plant.RegisterVisualGeometry(
        platform, RigidTransform([0.06, 0.0, 0.025]), Box(0.05, 0.02, 0.01), "platform_x_marker", np.array(TUBE_COLOUR)
    )

    # Default state: the home pose (all legs at q_min), consistent with IK.
    home = g.home_pose()
    q_home, u_home = inverse_kinematics(g, home)
    plant.SetDefaultFloatingBaseBodyPose(platform, home.to_drake())
    piston_radius = PISTON_RADIUS_RATIO * g.leg_radius
    parts = dict(platform=platform, universal_joints=[], prismatic_joints=[], pistons=[], actuators=[], R_WF=[])
    for i in range(6):
        # Universal joint frame F at A_i with z along the leg at home: the joint works near zero angles.
        R_WF = frame_with_z_along(u_home[i])
        tube = plant.AddRigidBody(f"tube_{i}", _cylinder_inertia(TUBE_MASS, g.leg_radius, TUBE_LENGTH, TUBE_LENGTH / 2))
        piston = plant.AddRigidBody(
            f"piston_{i}", _cylinder_inertia(PISTON_MASS, piston_radius, PISTON_LENGTH, -PISTON_LENGTH / 2)
        )
        A_frame = plant.AddFrame(FixedOffsetFrame(f"A_{i}", base.body_frame(), RigidTransform(RotationMatrix(R_WF), g.p_WA[i])))
        ujoint = plant.AddJoint(UniversalJoint(f"universal_{i}", A_frame, tube.body_frame(), 0.0))
        ujoint.set_default_angles(universal_angles(R_WF.T @ u_home[i]))
        pjoint = plant.AddJoint(PrismaticJoint(
            f"leg_{i}", tube.body_frame(), piston.body_frame(), [0.0, 0.0, 1.0],
            g.stroke_min, g.stroke_max, 0.0,
        ))
        pjoint.set_default_translation(q_home[i])
        parts["actuators"].append(plant.AddJointActuator(f"leg_{i}_actuator", pjoint))
        # The observed cylinder: tube of radius leg_radius from A_i along the leg.
        plant.RegisterVisualGeometry(
            tube, RigidTransform([0.0, 0.0, TUBE_LENGTH / 2]), Cylinder(g.leg_radius, TUBE_LENGTH), f"tube_{i}",
            np.array(TUBE_COLOUR),
        )
        plant.RegisterVisualGeometry(
            piston, RigidTransform([0.0, 0.0, -PISTON_LENGTH / 2]), Cylinder(piston_radius, PISTON_LENGTH),
            f"piston_{i}", np.array(PISTON_COLOUR),
        )
        plant.RegisterVisualGeometry(piston, RigidTransform(), Sphere(1.2 * piston_radius), f"ball_{i}", np.array(PISTON_COLOUR))
        plant.AddBallConstraint(piston, np.zeros(3), platform, g.p_EB[i])
        parts["universal_joints"].append(ujoint)
        parts["prismatic_joints"].append(pjoint)
        parts["pistons"].append(piston)
        parts["R_WF"].append(R_WF)
    set_pd_gains(parts["actuators"], kp, kd)
    plant.Finalize()
    return plant, scene_graph, parts


def add_actuated_hexapod(builder, cfg, kp: float = DEFAULT_KP, kd: float = DEFAULT_KD,
                         max_leg_speed: float = DEFAULT_MAX_LEG_SPEED) -> ActuatedHexapod:
    """Plant + scene graph + leg encoders + leg velocity actuation, wired in `builder`.

    `max_leg_speed` (m/s) is the drive's speed limit (diagrams/actuation.py; inf = none).

    The caller connects `command_input` (leg_velocity_command, 6 m/s) and calls
    `set_initial_pose(root_context, X_WE)` once the diagram context exists.
    """
    plant, scene_graph, parts = build_hexapod_plant(builder, cfg, kp, kd)
    time_step = float(cfg.raw["simulation"]["time_step"])
    actuation = builder.AddNamedSystem("leg_velocity_actuation", LegVelocityActuation(cfg.geometry, time_step, max_leg_speed))
    builder.Connect(actuation.GetOutputPort("desired_state"), plant.get_desired_state_input_port(parts["prismatic_joints"][0].model_instance()))
    encoders = builder.AddNamedSystem("leg_encoders", LegEncoders(plant, parts["prismatic_joints"]))
    builder.Connect(plant.get_state_output_port(), encoders.get_input_port(0))
    return ActuatedHexapod(
        geometry=cfg.geometry,
        plant=plant,
        scene_graph=scene_graph,
        platform_body_index=parts["platform"].index(),
        command_input=actuation.GetInputPort("leg_velocity_command"),
        leg_lengths_output=encoders.GetOutputPort("leg_lengths"),
        body_poses_output=plant.get_body_poses_output_port(),
        actuation=actuation,
        encoders=encoders,
        universal_joints=parts["universal_joints"],
        prismatic_joints=parts["prismatic_joints"],
        pistons=parts["pistons"],
        R_WF=parts["R_WF"],
    )


@dataclass
class PlantRun:
    """Samples of a bare-plant run (`run_bare_plant`): one row per sample time."""

    times: np.ndarray  # (n,)
    leg_lengths: np.ndarray  # (n, 6) measured q
    targets: np.ndarray  # (n, 6) integrated, clamped target
    constraint_violation: np.ndarray  # (n,) max_i ||tip - B_i|| (m)
    platform_poses: list  # n Pose X_WE
    wall_time_s: float  # time spent in AdvanceTo
    time_step: float


def run_bare_plant(cfg, leg_velocity=np.zeros(6), duration: float = 1.0, X_WE0: Pose | None = None,
                   sample_period: float | None = None,
                   max_leg_speed: float = DEFAULT_MAX_LEG_SPEED) -> PlantRun:
    """Plant + actuation alone under a constant leg velocity command (m/s), from X_WE0 (default home).

    Samples every `sample_period` s (default: the plant step); with sample_period >= duration the
    run is a single AdvanceTo, which is what the real-time factor should time.
    """
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    builder = DiagramBuilder()
    hexapod = add_actuated_hexapod(builder, cfg, max_leg_speed=max_leg_speed)
    source = builder.AddSystem(ConstantVectorSource(np.asarray(leg_velocity, dtype=float).reshape(6)))
    builder.Connect(source.get_output_port(), hexapod.command_input)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    hexapod.set_initial_pose(context, X_WE0 if X_WE0 is not None else cfg.geometry.home_pose())
    simulator.Initialize()
    dt = float(cfg.raw["simulation"]["time_step"])
    period = dt if sample_period is None else min(float(sample_period), duration)
    n = max(1, int(round(duration / period)))
    actuation_context = hexapod.actuation.GetMyContextFromRoot(context)
    rows = {"t": [], "q": [], "target": [], "violation": [], "pose": []}

    def sample():
        rows["t"].append(context.get_time())
        rows["q"].append(hexapod.leg_lengths(context))
        rows["target"].append(hexapod.actuation.target(actuation_context))
        rows["violation"].append(hexapod.constraint_violation(context))
        rows["pose"].append(hexapod.platform_pose(context))

    sample()
    wall = 0.0
    for k in range(1, n + 1):
        start = time.perf_counter()
        simulator.AdvanceTo(min(k * period, duration))
        wall += time.perf_counter() - start
        sample()
    return PlantRun(np.array(rows["t"]), np.array(rows["q"]), np.array(rows["target"]),
                    np.array(rows["violation"]), rows["pose"], wall, dt)


def benchmark_bare_plant(cfg, duration: float = 10.0) -> dict:
    """Real-time factor of the bare plant (plant + actuation, zero command) holding the home pose."""
    run = run_bare_plant(cfg, np.zeros(6), duration, sample_period=duration)
    steps = int(round(duration / run.time_step))
    return {
        "duration_s": float(duration),
        "time_step_s": run.time_step,
        "wall_time_s": run.wall_time_s,
        "real_time_factor": float(duration / run.wall_time_s),
        "time_per_step_ms": 1e3 * run.wall_time_s / steps,
        "final_constraint_violation_m": float(run.constraint_violation[-1]),
        "final_leg_error_m": float(np.max(np.abs(run.leg_lengths[-1] - run.targets[-1]))),
    }


def measure_actuation(cfg, speed: float = 0.02, duration: float = 5.0) -> dict:
    """The figures of docs/plant.md: tracking, ball-constraint violation, FK agreement, first step.

    Three runs: all legs at +`speed` from home; the legs driven linearly from the home to the goal
    lengths in `duration`; the goal pose held with zero command (first-step jump, sag).
    """
    from legvision.models.hexapod import forward_kinematics
    from legvision.models.so3 import rotation_angle_between

    g = cfg.geometry
    goal = cfg.goal_pose()
    q_home, _ = inverse_kinematics(g, g.home_pose())
    q_goal, _ = inverse_kinematics(g, goal)
    runs = {
        "constant_speed": run_bare_plant(cfg, np.full(6, speed), duration),
        "home_to_goal": run_bare_plant(cfg, (q_goal - q_home) / duration, duration),
        "hold_goal": run_bare_plant(cfg, np.zeros(6), min(duration, 2.0), X_WE0=goal),
    }
    out = {"speed_m_per_s": speed, "duration_s": duration, "time_step_s": runs["hold_goal"].time_step}
    for name, run in runs.items():
        position, angle, seed = 0.0, 0.0, run.platform_poses[0]
        for q, X_plant in zip(run.leg_lengths[::10], run.platform_poses[::10]):
            seed = forward_kinematics(g, q, seed=seed, check_stroke=False).X_WE
            position = max(position, float(np.linalg.norm(seed.p - X_plant.p)))
            angle = max(angle, rotation_angle_between(seed.R, X_plant.R))
        out[name] = {
            "max_leg_tracking_error_m": float(np.max(np.abs(run.leg_lengths - run.targets))),
            "max_constraint_violation_m": float(run.constraint_violation.max()),
            "max_fk_position_mismatch_m": position,
            "max_fk_orientation_mismatch_deg": float(np.rad2deg(angle)),
            "first_step_platform_displacement_m": float(np.linalg.norm(run.platform_poses[1].p - run.platform_poses[0].p)),
            "leg_length_range_m": [float(run.leg_lengths.min()), float(run.leg_lengths.max())],
        }
    return out


if __name__ == "__main__":
    import json
    import sys

    from legvision.models.config import load_config
    from legvision.models.errors import LegvisionError

    if len(sys.argv) > 2 or sys.argv[1:2] in (["-h"], ["--help"]):
        sys.exit("usage: python -m diagrams.plant [CONFIG.toml]  (prints the docs/plant.md measurements as JSON)")
    try:
        config = load_config(sys.argv[1] if len(sys.argv) > 1 else None)
        print(json.dumps({"actuation": measure_actuation(config), "bare_plant": benchmark_bare_plant(config, 10.0)}, indent=1))
    except LegvisionError as exc:
        sys.stderr.write(f"legvision.diagrams.plant: error: {exc}\n")
        sys.exit(2)
