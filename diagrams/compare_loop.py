"""The compared controllers (legvision compare) on the same plant, each in its own closed loop.

    leg_servo    LegCamera -> LegDirectionEstimator -> LegServoController            (diagrams.closed_loop)
    joint_space  LegCamera -> LegDirectionEstimator -> JointSpaceController (+ encoders)
    pbvs         TargetCamera -> PbvsController (PnP, eq. 5 at the estimated pose)
    ibvs         TargetCamera -> IbvsController (image points, depths and eq. 5 from PnP)
    eye_in_hand  PlatformLegCamera -> LegDirectionEstimator -> EyeInHandController (+ encoders)

Every controller is given its goal the same way, "teaching by showing": what its own sensor reads
with the robot at the goal (noise-free), passed through its own estimator and its own model. Each
controller's model (`ControllerModel`: ^cA_i, ^eB_i, target points) may be wrong; the plant and the
cameras always use the true robot.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import DiagramBuilder

from legvision.diagrams.closed_loop import CONTROLLER_LATENCY_S, ClosedLoopDiagram, build_closed_loop, check_scenario
from legvision.diagrams.plant import add_actuated_hexapod
from legvision.models.camera import observe_legs
from legvision.models.errors import ConfigError, KinematicsError, VisibilityError
from legvision.models.eye_in_hand import platform_camera_model, platform_camera_pose
from legvision.models.hexapod import inverse_kinematics, within_stroke
from legvision.models.pose import Pose
from legvision.models.pose_from_legs import joint_targets, platform_pose_from_legs
from legvision.models.target import check_target_visible, observe_target, target_points, target_pose
from legvision.systems.eye_in_hand_controller import EyeInHandController
from legvision.systems.joint_space_controller import JointSpaceController
from legvision.systems.leg_camera import LegCamera
from legvision.systems.leg_direction_estimator import LegDirectionEstimator
from legvision.systems.pbvs_controller import IbvsController, PbvsController
from legvision.systems.platform_leg_camera import PlatformLegCamera
from legvision.systems.target_camera import TargetCamera

CONTROLLERS = ("leg_servo", "joint_space", "pbvs", "eye_in_hand", "ibvs")
DEFAULT_CONTROLLERS = CONTROLLERS[:4]  # ibvs on request


@dataclass(frozen=True)
class ControllerModel:
    """What a controller believes: ^cA_i (6, 3) in the leg camera's frame, ^eB_i (6, 3), target points (n, 3) in E."""

    p_CA: np.ndarray
    p_EB: np.ndarray
    p_ET: np.ndarray


def true_model(cfg) -> ControllerModel:
    return ControllerModel(cfg.p_CA_true, cfg.geometry.p_EB, target_points(cfg.target.points))


def check_controller(name: str) -> str:
    if name not in CONTROLLERS:
        raise ConfigError(f"unknown controller {name!r} (known: {', '.join(CONTROLLERS)})")
    return name


def platform_camera(cfg, X_WE: Pose):
    """(X_EC', the platform camera posed for X_WE)."""
    X_EC = platform_camera_pose(cfg.platform_camera.offset)
    return X_EC, platform_camera_model(cfg.camera, cfg.platform_camera.focal_px, X_WE @ X_EC)


def check_compared_scenario(cfg, name: str, start: Pose, goal: Pose, model: ControllerModel) -> None:
    """LegvisionError naming the cause if `name` cannot run from start to goal (stroke, what its camera sees)."""
    check_controller(name)
    if name in ("leg_servo", "joint_space"):
        check_scenario(cfg, start, goal, cfg.controller.legs, model.p_CA)
        return
    for where, pose in (("start", start), ("goal", goal)):
        q, _ = inverse_kinematics(cfg.geometry, pose)
        if not within_stroke(cfg.geometry, q):
            raise KinematicsError(f"{where} pose is outside the workspace (leg lengths {np.round(q, 4).tolist()} m)")
        if name in ("pbvs", "ibvs"):
            check_target_visible(cfg.camera, pose, target_points(cfg.target.points), where)
        else:
            seen = int(observe_legs(cfg.geometry, platform_camera(cfg, pose)[1], pose, model_occlusions=False).visible.sum())
            if seen < 3:
                raise VisibilityError(f"the platform camera sees only {seen} legs at the {where} pose (three needed; "
                                      "check platform_camera.offset and focal_px)")


def _add_leg_camera(builder, cfg, hexapod):
    cam = builder.AddNamedSystem("leg_camera", LegCamera(cfg.geometry, cfg.camera, cfg.noise_deg, cfg.camera_settings.rate_hz,
                                                         cfg.seed, hexapod.platform_body_index))
    builder.Connect(hexapod.body_poses_output, cam.GetInputPort("body_poses"))
    return cam


def _add_estimator(builder, cfg, camera, cam):
    estimator = builder.AddNamedSystem("leg_direction_estimator", LegDirectionEstimator(cfg.geometry, camera))
    for port in ("leg_edges", "leg_visibility"):
        builder.Connect(cam.GetOutputPort(port), estimator.GetInputPort(port))
    return estimator


def build_compared_loop(cfg, name: str, goal: Pose, start: Pose, model: ControllerModel) -> ClosedLoopDiagram:
    """The closed loop of controller `name` (CONTROLLERS) with `model`; gain, noise, seed and rate from cfg."""
    check_controller(name)
    if name == "leg_servo":
        return build_closed_loop(cfg, goal, model.p_CA, "geometric", None, start)
    g, gain = cfg.geometry, cfg.controller.gain
    rate = cfg.camera_settings.rate_hz
    latency = min(CONTROLLER_LATENCY_S, 0.25 / rate)
    builder = DiagramBuilder()
    hexapod = add_actuated_hexapod(builder, cfg)
    logged = {"leg_lengths": hexapod.leg_lengths_output}
    if name == "joint_space":
        cam = _add_leg_camera(builder, cfg, hexapod)
        estimator = _add_estimator(builder, cfg, cfg.camera, cam)
        q_goal, u_goal = inverse_kinematics(g, goal)
        seen = observe_legs(g, cfg.camera, goal).visible  # the legs the camera sees at the goal
        X_CE_goal = platform_pose_from_legs(cfg.camera.X_CW.rotate(u_goal), q_goal, model.p_CA, model.p_EB, seen)
        controller = JointSpaceController(joint_targets(X_CE_goal, model.p_CA, model.p_EB), model.p_CA, model.p_EB,
                                          gain, rate, latency)
        controller = builder.AddNamedSystem("joint_space_controller", controller)
        for port in ("leg_directions", "leg_validity"):
            builder.Connect(estimator.GetOutputPort(port), controller.GetInputPort(port))
            logged[port] = estimator.GetOutputPort(port)
        builder.Connect(hexapod.leg_lengths_output, controller.GetInputPort("leg_lengths"))
        extra = ("estimated_pose",)
    elif name in ("pbvs", "ibvs"):
        p_ET_true = target_points(cfg.target.points)
        cam = builder.AddNamedSystem("target_camera", TargetCamera(cfg.camera, p_ET_true, cfg.noise_deg, rate, cfg.seed,
                                                                   hexapod.platform_body_index))
        builder.Connect(hexapod.body_poses_output, cam.GetInputPort("body_poses"))
        pixels_goal, _ = observe_target(cfg.camera, goal, p_ET_true)
        X_CE_goal = target_pose(pixels_goal, model.p_ET, cfg.camera)
        if name == "pbvs":
            controller = PbvsController(cfg.camera, model.p_ET, model.p_CA, model.p_EB, X_CE_goal, gain, rate, latency)
        else:
            controller = IbvsController(cfg.camera, model.p_ET, model.p_CA, model.p_EB, X_CE_goal, pixels_goal, gain,
                                        rate, latency)
        controller = builder.AddNamedSystem(f"{name}_controller", controller)
        for port in ("target_pixels", "target_visibility"):
            builder.Connect(cam.GetOutputPort(port), controller.GetInputPort(port))
            logged[port] = cam.GetOutputPort(port)
        extra = ("estimated_pose",)
    else:
        X_EC, camera_home = platform_camera(cfg, start)
        cam = builder.AddNamedSystem("platform_leg_camera", PlatformLegCamera(
            g, camera_home, X_EC, cfg.noise_deg, rate, cfg.seed, hexapod.platform_body_index))
        builder.Connect(hexapod.body_poses_output, cam.GetInputPort("body_poses"))
        estimator = _add_estimator(builder, cfg, camera_home, cam)
        _, u_goal_W = inverse_kinematics(g, goal)
        controller = builder.AddNamedSystem("eye_in_hand_controller", EyeInHandController(
            model.p_EB, X_EC.R, goal.inverse().rotate(u_goal_W), gain, rate, latency))
        for port in ("leg_directions", "leg_validity"):
            builder.Connect(estimator.GetOutputPort(port), controller.GetInputPort(port))
            logged[port] = estimator.GetOutputPort(port)
        builder.Connect(hexapod.leg_lengths_output, controller.GetInputPort("leg_lengths"))
        extra = ("servo_error",)
    builder.Connect(controller.GetOutputPort("leg_velocity_command"), hexapod.command_input)
    for port in ("leg_velocity_command", "servo_status") + extra:
        logged[port] = controller.GetOutputPort(port)
    return ClosedLoopDiagram(diagram=builder.Build(), hexapod=hexapod, desired=None, controller=controller, camera=None,
                             rendered=None, structure=None, rate_hz=rate, latency_s=latency, logged=logged)
