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

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Box, Cylinder, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, ApplyMultibodyPlantConfig
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    PdControllerGains,
    PrismaticJoint,
    SpatialInertia,
    UnitInertia,
    UniversalJoint,
)
from pydrake.systems.primitives import MatrixGain

from legvision.diagrams.actuation import add_leg_velocity_actuation, add_setpoint_actuation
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
from legvision.systems.leg_velocity_actuation import DEFAULT_KD, DEFAULT_KP, set_pd_gains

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
        self.actuation.set_target(root_context, q)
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

    def constraint_violation(self, root_context, X_WE: Pose | None = None) -> float:
        """max_i ||piston tip - B_i|| (m): how far the six ball constraints are from closed (X_WE: the platform pose of
        `root_context` if already read)."""
        context = self.plant.GetMyContextFromRoot(root_context)
        X_WE = self.platform_pose(root_context) if X_WE is None else X_WE
        p_WB = X_WE.apply(self.geometry.p_EB)
        tips = np.array([self.plant.EvalBodyPoseInWorld(context, b).translation() for b in self.pistons])
        return float(np.max(np.linalg.norm(tips - p_WB, axis=1)))


def add_leg_friction(plant, joint, friction) -> object | None:
    """Coulomb + viscous friction on one prismatic leg, both implicit in SAP's step (Drake primitives).

    Viscous: the joint's damping (force -c v). Coulomb: a second actuator on the joint, PD-controlled with kp = 0,
    kd = F_c / v_s towards v = 0 and effort limit F_c, so its force is clamp(-kd v, -F_c, F_c): a leg whose other
    forces stay below F_c sticks (creeping below v_s), above it slips against F_c (SAP's regularized stiction, as
    Drake regularizes Coulomb friction in contact). Returns the friction actuator, None without Coulomb friction.
    """
    joint.set_default_damping(friction.viscous_ns_per_m)
    if friction.coulomb_n <= 0.0:
        return None
    actuator = plant.AddJointActuator(f"{joint.name()}_friction", joint, friction.coulomb_n)
    actuator.set_controller_gains(PdControllerGains(p=0.0, d=friction.coulomb_n / friction.stiction_speed_m_s))
    return actuator


def motor_gains(cfg, kp: float = DEFAULT_KP, kd: float = DEFAULT_KD) -> tuple[float, float, float]:
    """(kp, kd, force limit) of the legs' position loop: the stiff drive's (kp, kd, no limit), or with
    drive.position_loop = "analog" the experiment's weaker loop whose force saturates (docs/experiment.md)."""
    d = cfg.drive
    if d.position_loop == "analog":
        return d.kp_n_per_m, d.kd_ns_per_m, d.force_limit_n
    return kp, kd, np.inf


def build_hexapod_plant(builder, cfg, kp: float = DEFAULT_KP, kd: float = DEFAULT_KD):
    """Add the discrete SAP MultibodyPlant of the hexapod (finalized) and its SceneGraph.

    The default context holds the home pose (all legs at q_min). PD gains (`motor_gains`: kp, kd, or the analog
    loop's) go on each prismatic joint actuator; the [friction] table adds joint friction (`add_leg_friction`).
    Returns (plant, scene_graph, parts) with parts = dict(platform, universal_joints, prismatic_joints, pistons,
    actuators, friction_actuators, R_WF). Connect the legs' desired state with `desired_state_input`.
    """
    g: HexapodGeometry = cfg.geometry
    robot = cfg.robot
    kp, kd, force_limit = motor_gains(cfg, kp, kd)
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, cfg.simulation.time_step)
    ApplyMultibodyPlantConfig(cfg.simulation.plant_config(), plant)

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
    mass = robot.platform_mass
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
    parts = dict(platform=platform, universal_joints=[], prismatic_joints=[], pistons=[], actuators=[],
                 friction_actuators=[], R_WF=[])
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
        parts["actuators"].append(plant.AddJointActuator(f"leg_{i}_actuator", pjoint, force_limit))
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
    for joint in parts["prismatic_joints"]:  # after the motors: their actuator indices stay 0..5
        friction = add_leg_friction(plant, joint, cfg.friction)
        if friction is not None:
            parts["friction_actuators"].append(friction)
    plant.Finalize()
    return plant, scene_graph, parts


def desired_state_input(builder, plant, parts):
    """The input port of the legs' desired state [q_d, v_d] (12): the plant's own, or with friction actuators a
    MatrixGain that appends their zero desired state (the plant's port holds [q_d, v_d] of every PD actuator in
    actuator order: six motors, then six friction actuators whose kp = 0 and v_d = 0)."""
    port = plant.get_desired_state_input_port(parts["prismatic_joints"][0].model_instance())
    n = len(parts["actuators"]) + len(parts["friction_actuators"])
    if n == 6:
        return port
    selection = np.zeros((2 * n, 12))
    selection[np.arange(6), np.arange(6)] = 1.0
    selection[n + np.arange(6), 6 + np.arange(6)] = 1.0
    padding = builder.AddNamedSystem("desired_state_with_friction", MatrixGain(selection))
    builder.Connect(padding.get_output_port(), port)
    return padding.get_input_port()


def leg_encoders(plant, prismatic_joints) -> MatrixGain:
    """The joint sensors (eq. 2): the six prismatic positions selected from the plant state by a MatrixGain (C++, so
    nothing in Python at the plant's step)."""
    selection = np.zeros((6, plant.num_multibody_states()))
    selection[np.arange(6), [j.position_start() for j in prismatic_joints]] = 1.0
    return MatrixGain(selection)


def add_actuated_hexapod(builder, cfg, kp: float = DEFAULT_KP, kd: float = DEFAULT_KD,
                         max_leg_speed: float | None = None) -> ActuatedHexapod:
    """Plant + scene graph + leg encoders + leg velocity actuation, wired in `builder`.

    `max_leg_speed` (m/s) is the drive's speed limit (systems/leg_velocity_actuation.py; inf = none;
    default cfg.robot.max_leg_speed).

    The caller connects `command_input` (leg_velocity_command, 6 m/s) and calls
    `set_initial_pose(root_context, X_WE)` once the diagram context exists.
    """
    plant, scene_graph, parts = build_hexapod_plant(builder, cfg, kp, kd)
    speed = cfg.robot.max_leg_speed if max_leg_speed is None else max_leg_speed
    if cfg.drive.position_loop == "analog":
        actuation = add_setpoint_actuation(builder, cfg.geometry, 1.0 / cfg.drive.setpoint_rate_hz, speed)
    else:
        actuation = add_leg_velocity_actuation(builder, cfg.geometry, cfg.simulation.time_step, speed)
    builder.Connect(actuation.desired_state_output, desired_state_input(builder, plant, parts))
    encoders = builder.AddNamedSystem("leg_encoders", leg_encoders(plant, parts["prismatic_joints"]))
    builder.Connect(plant.get_state_output_port(), encoders.get_input_port(0))
    return ActuatedHexapod(
        geometry=cfg.geometry,
        plant=plant,
        scene_graph=scene_graph,
        platform_body_index=parts["platform"].index(),
        command_input=actuation.command_input,
        leg_lengths_output=encoders.get_output_port(),
        body_poses_output=plant.get_body_poses_output_port(),
        actuation=actuation,
        encoders=encoders,
        universal_joints=parts["universal_joints"],
        prismatic_joints=parts["prismatic_joints"],
        pistons=parts["pistons"],
        R_WF=parts["R_WF"],
    )
