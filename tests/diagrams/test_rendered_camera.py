"""Rendered camera: VTK frames of the real plant, tracked edges vs the exact projection (eq. 15-16).

The label image (never seen by the tracker) tells which legs are fully visible or occluded.
"""
import numpy as np
import pytest

from legvision.models.camera import observe_legs
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec

pytest.importorskip("pydrake")

from legvision.analysis import image_noise  # noqa: E402
from legvision.models.pose import small_motion  # noqa: E402
from legvision.diagrams.posed_legs_scene import Occluder, PosedLegsScene  # noqa: E402
from legvision.models.leg_edge_tracking import LegEdgeTracking, TrackerSettings, memory_from_edges  # noqa: E402


def angle_deg(a, b):
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


def poses(cfg):
    home = cfg.geometry.home_pose()
    goal = cfg.goal_pose()
    mid = Pose(rotation_from_rotvec(np.deg2rad([4.0, -3.0, 5.0])) @ home.R, home.p + [0.01, -0.01, 0.06])
    return [home, mid, goal]


def visible_fraction(cfg, scene, labels, obs, i, length):
    return image_noise.visible_fraction(cfg, labels, scene.leg_labels[i], obs.p_CA[i], obs.u_C[i], obs.edges[i], length)


@pytest.fixture(scope="module")
def scene(cfg):
    return PosedLegsScene(cfg)


def tracked(cfg, scene, X, start):
    tracking = LegEdgeTracking(cfg.geometry, cfg.camera, TrackerSettings(observed_length=scene.observed_length))
    rgba, labels = scene.render(X, label=True)
    return tracking.track(tracking.start(start), rgba)[1], labels


def test_fully_visible_legs_within_a_fifth_of_a_degree(cfg, scene):
    errors = []
    for X in poses(cfg):
        # Start the tracker from a slightly different pose: the prediction is a few pixels off.
        start = Pose(rotation_from_rotvec(np.deg2rad([0.4, 0.0, 0.0])) @ X.R, X.p - [0, 0, 0.003])
        res, labels = tracked(cfg, scene, X, start)
        obs = observe_legs(cfg.geometry, cfg.camera, X)
        for i in range(6):
            if visible_fraction(cfg, scene, labels, obs, i, scene.observed_length) > 0.99:
                assert res.valid[i], f"fully visible leg {i} not tracked"
                errors.append(angle_deg(res.edges[i], obs.edges[i]))
    errors = np.concatenate(errors)
    assert len(errors) >= 8
    # README: edges within 0.012 deg (mean) of the exact projection; measured here 0.011 mean, 0.091 max.
    # Margin 2x: a regression by a factor of two fails.
    assert errors.mean() < 0.024
    assert errors.max() < 0.18


def occluder_over_leg(cfg, i, along, length, scene_length):
    """A box between the camera and the tube of leg i, centred at `along` (fraction of the tube), `length` m along it."""
    g, X = cfg.geometry, cfg.geometry.home_pose()
    from legvision.models.hexapod import inverse_kinematics

    from legvision.diagrams.plant import frame_with_z_along

    u_W = inverse_kinematics(g, X)[1][i]
    P = g.p_WA[i] + along * scene_length * u_W
    C = cfg.camera.X_WC.p
    centre = P + 0.35 * (C - P)
    return Occluder(Pose(frame_with_z_along(u_W), centre), (0.05, 0.05, length))


@pytest.mark.parametrize("covered, expect_valid", [(0.8, False), (0.2, True)])
def test_occluded_leg_is_flagged_or_measured_from_its_visible_part(cfg, scene, covered, expect_valid):
    leg = 0
    X = cfg.geometry.home_pose()
    # Boxes 35 % of the way to the camera look (1/0.65) larger than the part of the tube they hide.
    box = occluder_over_leg(cfg, leg, 0.5, 0.65 * covered * scene.observed_length, scene.observed_length)
    occluded = PosedLegsScene(cfg, occluders=(box,))
    res, labels = tracked(cfg, occluded, X, X)
    obs = observe_legs(cfg.geometry, cfg.camera, X)
    shown = visible_fraction(cfg, occluded, labels, obs, leg, occluded.observed_length)
    assert shown < 1.0 - 0.7 * covered  # the occlusion really happened (label image)
    assert res.valid[leg] == expect_valid
    if expect_valid:
        assert np.max(angle_deg(res.edges[leg], obs.edges[leg])) < 0.2
    else:
        assert np.all(res.edges[leg] == 0.0)


def test_rendered_camera_in_a_diagram_is_a_drop_in_for_leg_camera(cfg):
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from legvision.diagrams.plant import add_actuated_hexapod
    from legvision.diagrams.rendered_camera import add_rendered_leg_camera

    builder = DiagramBuilder()
    hexapod = add_actuated_hexapod(builder, cfg)
    source = builder.AddSystem(ConstantVectorSource(np.zeros(6)))
    builder.Connect(source.get_output_port(), hexapod.command_input)
    cam = add_rendered_leg_camera(builder, hexapod, cfg, rate_hz=20.0)
    simulator = Simulator(builder.Build())
    context = simulator.get_mutable_context()
    goal = cfg.goal_pose()
    hexapod.set_initial_pose(context, goal)
    cam.initialize(context, goal)  # tracking starts from the pose actually set
    simulator.Initialize()
    simulator.AdvanceTo(0.12)
    tracker_context = cam.tracker.GetMyContextFromRoot(context)
    edges = cam.leg_edges_output.Eval(tracker_context)
    visibility = cam.leg_visibility_output.Eval(tracker_context)
    uncertainty = cam.leg_edge_uncertainty_output.Eval(tracker_context)
    assert edges.shape == (36,) and visibility.shape == (6,) and uncertainty.shape == (12,)
    assert cam.tracker.memory(tracker_context).frames in (2, 3)  # 20 Hz over 0.12 s: frames at 0, 0.05, 0.10
    obs = observe_legs(cfg.geometry, cfg.camera, hexapod.platform_pose(context))
    assert np.all(visibility == 1.0)
    assert np.mean(angle_deg(edges.reshape(6, 2, 3), obs.edges)) < 0.05
    assert np.all(uncertainty > 0.0) and np.all(uncertainty < np.deg2rad(0.1))


def test_losing_every_leg_stops_the_servo(cfg):
    """A wall between camera and robot: every leg lost, the controller commands zero and flags the stop."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from legvision.diagrams.plant import add_actuated_hexapod
    from legvision.diagrams.posed_legs_scene import _add_occluders
    from legvision.diagrams.rendered_camera import add_rendered_leg_camera
    from legvision.systems.desired_leg_directions import DesiredLegDirections
    from legvision.systems.leg_direction_estimator import LegDirectionEstimator
    from legvision.systems.leg_servo_controller import STATUS_TOO_FEW_LEGS, LegServoController

    g, camera = cfg.geometry, cfg.camera
    builder = DiagramBuilder()
    hexapod = add_actuated_hexapod(builder, cfg)
    wall = Occluder(Pose(camera.X_WC.R, camera.X_WC.apply([0.0, 0.0, 0.3])), (2.0, 2.0, 0.01))
    _add_occluders(hexapod.scene_graph, (wall,))
    cam = add_rendered_leg_camera(builder, hexapod, cfg)
    estimator = builder.AddSystem(LegDirectionEstimator(g, camera))
    desired = builder.AddSystem(DesiredLegDirections(g, camera, cfg.goal_pose()))
    controller = builder.AddSystem(LegServoController(camera.X_CW.apply(g.p_WA), g, 1.0, range(6), True, rate_hz=15.0))
    builder.Connect(cam.leg_edges_output, estimator.GetInputPort("leg_edges"))
    builder.Connect(cam.leg_visibility_output, estimator.GetInputPort("leg_visibility"))
    for name in ("leg_directions", "leg_validity"):
        builder.Connect(estimator.GetOutputPort(name), controller.GetInputPort(name))
    builder.Connect(desired.get_output_port(0), controller.GetInputPort("desired_leg_directions"))
    builder.Connect(hexapod.leg_lengths_output, controller.GetInputPort("leg_lengths"))
    builder.Connect(controller.GetOutputPort("leg_velocity_command"), hexapod.command_input)
    simulator = Simulator(builder.Build())
    context = simulator.get_mutable_context()
    hexapod.set_initial_pose(context, g.home_pose())
    simulator.Initialize()
    commands = []
    for t in (0.05, 0.15, 0.25):
        simulator.AdvanceTo(t)
        c = controller.GetMyContextFromRoot(context)
        commands.append(controller.GetOutputPort("leg_velocity_command").Eval(c))
        assert controller.GetOutputPort("servo_status").Eval(c)[0] == STATUS_TOO_FEW_LEGS
    assert np.all(cam.leg_visibility_output.Eval(cam.tracker.GetMyContextFromRoot(context)) == 0.0)
    assert np.all(np.array(commands) == 0.0)
    np.testing.assert_allclose(hexapod.leg_lengths(context), g.stroke_min, atol=1e-5)


def test_region_of_interest_camera_renders_the_pixels_of_the_full_image(cfg):
    """RegionOfInterestCamera (principal point shifted) = the same rectangle of the full RgbdSensor image."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from legvision.diagrams.plant import add_actuated_hexapod
    from legvision.diagrams.rendered_camera import add_rendered_leg_camera

    builder = DiagramBuilder()
    hexapod = add_actuated_hexapod(builder, cfg)
    source = builder.AddSystem(ConstantVectorSource(np.zeros(6)))
    builder.Connect(source.get_output_port(), hexapod.command_input)
    cam = add_rendered_leg_camera(builder, hexapod, cfg)
    renders = []
    make_render_camera = cam.region_camera._render_camera
    cam.region_camera._render_camera = lambda camera: renders.append(camera) or make_render_camera(camera)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    X = poses(cfg)[1]
    hexapod.set_initial_pose(context, X)
    cam.initialize(context, X)
    region = cam.tracker.GetOutputPort("region_of_interest").Eval(cam.tracker.GetMyContextFromRoot(context)).astype(int)
    c0, r0, w, h = region
    assert 0.1 < w * h / (cfg.camera.width * cfg.camera.height) < 0.6
    crop = np.array(cam.tracker.get_input_port(0).Eval(cam.tracker.GetMyContextFromRoot(context)).data)
    full = np.array(cam.color_image_output.Eval(cam.sensor.GetMyContextFromRoot(context)).data)
    assert crop.shape == (h, w, 4)
    diff = np.abs(crop.astype(int) - full[r0:r0 + h, c0:c0 + w].astype(int))
    assert np.mean(diff) < 0.5 and np.percentile(diff, 99.9) <= 8  # same pixels (rasterization ties aside)
    assert len(renders) == 1 and (renders[0].width, renders[0].height) == (w, h)  # one render, of the region only


def test_a_leg_unknown_at_the_start_is_acquired_in_rendered_images(cfg, scene):
    """As if leg 3 were out of view at the start: found by the cone search once the platform moved (VTK image)."""
    home, mid, _ = poses(cfg)
    tracking = LegEdgeTracking(cfg.geometry, cfg.camera, TrackerSettings(observed_length=scene.observed_length))
    start_u_C = tracking.start(home).start_u_C  # leg 3's search cone: about its direction at home
    known = np.ones(6, bool)
    known[3] = False
    near = observe_legs(cfg.geometry, cfg.camera, small_motion(mid, np.random.default_rng(0))).edges
    memory = memory_from_edges(near, known, start_u_C)  # the others tracked near mid
    assert np.degrees(np.arccos(start_u_C[3] @ observe_legs(cfg.geometry, cfg.camera, mid).u_C[3])) > 2.0
    memory, res = tracking.track(memory, scene.render(mid))
    exact = observe_legs(cfg.geometry, cfg.camera, mid).edges
    assert res.valid[3] and memory.known[3]
    assert np.max(angle_deg(res.edges[3], exact[3])) < 0.2
