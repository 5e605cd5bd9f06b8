"""The multibody hexapod plant and its leg velocity actuation.

Each check compares the Drake plant with models/ computed independently: IK (eq. 2-3) for the
initial state, forward kinematics for the platform pose, the integral of the command for the legs.
"""
import numpy as np
import pytest

pytest.importorskip("pydrake")

from pydrake.geometry import Role  # noqa: E402
from pydrake.systems.framework import DiagramBuilder  # noqa: E402

from legvision.diagrams.actuation import add_leg_velocity_actuation  # noqa: E402
from legvision.systems.leg_velocity_actuation import DEFAULT_MAX_LEG_SPEED, clamped_step, speed_limited  # noqa: E402
from legvision.diagrams.plant import (  # noqa: E402
    TUBE_LENGTH,
    add_actuated_hexapod,
    frame_with_z_along,
    universal_angles,
)
from legvision.analysis.bench import benchmark_bare_plant  # noqa: E402
from legvision.diagrams.bare_plant import run_bare_plant  # noqa: E402
from legvision.models.config import load_config  # noqa: E402
from legvision.models.errors import KinematicsError  # noqa: E402
from legvision.models.hexapod import forward_kinematics, inverse_kinematics, pose_with_equal_legs  # noqa: E402
from legvision.models.pose import Pose  # noqa: E402
from legvision.models.so3 import rotation_angle_between, rotation_from_rpy  # noqa: E402


@pytest.fixture(scope="module")
def cfg():
    return load_config()


@pytest.fixture(scope="module")
def built(cfg):
    builder = DiagramBuilder()
    hexapod = add_actuated_hexapod(builder, cfg)
    builder.ExportInput(hexapod.command_input, "leg_velocity_command")
    diagram = builder.Build()
    return hexapod, diagram


def _rx(a):
    return rotation_from_rpy([a, 0.0, 0.0])


def _ry(a):
    return rotation_from_rpy([0.0, a, 0.0])


def test_universal_angles_reproduce_the_direction():
    rng = np.random.default_rng(3)
    for _ in range(20):
        d = rng.normal(size=3)
        d[2] = abs(d[2]) + 0.5  # within the joint's working hemisphere
        d /= np.linalg.norm(d)
        t1, t2 = universal_angles(d)
        np.testing.assert_allclose(_rx(t1) @ _ry(t2) @ [0, 0, 1], d, atol=1e-12)
        np.testing.assert_allclose(frame_with_z_along(d)[:, 2], d, atol=1e-12)


def test_clamped_step_saturates_at_the_stroke():
    q = np.array([0.346, 0.484, 0.40, 0.345, 0.485, 0.41])
    v = np.array([-1.0, 1.0, 0.02, -0.02, 0.02, -0.02])
    q_next, rate = clamped_step(q, v, 0.005, 0.345, 0.485)
    np.testing.assert_allclose(q_next, [0.345, 0.485, 0.4001, 0.345, 0.485, 0.4099])
    np.testing.assert_allclose(rate, (q_next - q) / 0.005)


def test_speed_limit_scales_all_legs_together():
    v = np.array([0.16, -0.04, 0.08, 0.0, -0.12, 0.02])
    limited = speed_limited(v, 0.08)
    assert np.max(np.abs(limited)) == pytest.approx(0.08)
    np.testing.assert_allclose(limited * np.linalg.norm(v) / np.linalg.norm(limited), v)  # same direction
    np.testing.assert_array_equal(speed_limited(0.5 * v, 0.08), 0.5 * v)  # within the limit: unchanged


def test_actuation_diagram_steps_as_clamped_step_of_the_limited_command(cfg):
    """The Drake-primitive actuation: output [q_d, v_d] and the next target are clamped_step(q, speed_limited(v))."""
    g = cfg.geometry
    builder = DiagramBuilder()
    actuation = add_leg_velocity_actuation(builder, g, 0.005)
    command = builder.ExportInput(actuation.command_input, "command")
    desired = builder.ExportOutput(actuation.desired_state_output, "desired_state")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    q = np.array([0.346, 0.484, 0.40, 0.3452, 0.4848, 0.41])
    for v in (np.array([-0.05, 0.06, 0.02, -0.02, 0.02, -0.02]), np.array([0.3, -0.1, 0.0, 0.05, 0.0, 0.0])):
        actuation.set_target(context, q)
        diagram.get_input_port(command).FixValue(context, v)
        q_next, rate = clamped_step(q, speed_limited(v, DEFAULT_MAX_LEG_SPEED), 0.005, g.stroke_min, g.stroke_max)
        np.testing.assert_allclose(diagram.get_output_port(desired).Eval(context), np.concatenate([q_next, rate]), rtol=0, atol=1e-14)
        update = diagram.EvalUniquePeriodicDiscreteUpdate(context)
        np.testing.assert_allclose(update.get_vector().CopyToVector(), q_next, rtol=0, atol=1e-15)
    assert np.abs(rate).max() == pytest.approx(DEFAULT_MAX_LEG_SPEED) and q_next[0] > q[0]  # limited, not clamped
    np.testing.assert_allclose(actuation.target(context), q)


def test_fast_command_is_limited_and_keeps_the_loops_closed(cfg):
    """A 0.2 m/s command along the Section VI-B motion (faster than the drive) moves the legs at the
    limit in the same direction, and the ball constraints stay closed to 1 um; with no limit they
    open by more than twice as much (the drift grows with the square of the speed, docs/plant.md)."""
    q_home, _ = inverse_kinematics(cfg.geometry, cfg.geometry.home_pose())
    q_goal, _ = inverse_kinematics(cfg.geometry, cfg.goal_pose())
    velocity = 0.2 * (q_goal - q_home) / np.max(np.abs(q_goal - q_home))
    run = run_bare_plant(cfg, velocity, 0.1)
    expected = q_home + run.times[:, None] * velocity[None] * (DEFAULT_MAX_LEG_SPEED / 0.2)
    np.testing.assert_allclose(run.targets, expected, atol=1e-12)
    assert run.constraint_violation.max() < 1e-6
    unlimited = run_bare_plant(cfg, velocity, 0.1, max_leg_speed=np.inf)
    np.testing.assert_allclose(unlimited.targets[-1], q_home + 0.1 * velocity, atol=1e-12)
    assert unlimited.constraint_violation.max() > 2.0 * run.constraint_violation.max()


def test_ports_and_sizes(built):
    hexapod, _ = built
    plant = hexapod.plant
    assert plant.is_finalized() and plant.time_step() > 0
    assert plant.get_body(hexapod.platform_body_index).name() == "platform"
    assert plant.num_positions() == 6 * 3 + 7 and plant.num_actuators() == 6
    assert hexapod.command_input.size() == 6  # the speed limit's input (a SymbolicVectorSystem: port u0)
    assert hexapod.leg_lengths_output.size() == 6  # the encoders' MatrixGain (port y0); values checked below
    assert hexapod.body_poses_output.get_name() == plant.get_body_poses_output_port().get_name()
    mass = plant.get_body(hexapod.platform_body_index).default_mass()
    assert mass == pytest.approx(2.0)


@pytest.mark.parametrize("which", ["home", "goal", "tilted"])
def test_initial_state_is_consistent_with_ik(cfg, built, which):
    hexapod, diagram = built
    g = cfg.geometry
    X_WE = {
        "home": g.home_pose(),
        "goal": cfg.goal_pose(),
        "tilted": Pose(rotation_from_rpy(np.deg2rad([-5.0, 8.0, 12.0])), [0.01, -0.02, 0.33]),
    }[which]
    context = diagram.CreateDefaultContext()
    q_ik, u_W = inverse_kinematics(g, X_WE)
    q = hexapod.set_initial_pose(context, X_WE)
    np.testing.assert_allclose(q, q_ik, atol=1e-15)
    X = hexapod.platform_pose(context)
    np.testing.assert_allclose(X.p, X_WE.p, atol=1e-12)
    assert rotation_angle_between(X.R, X_WE.R) < 1e-9
    np.testing.assert_allclose(hexapod.leg_lengths(context), q_ik, atol=1e-12)
    encoder_context = hexapod.encoders.GetMyContextFromRoot(context)
    np.testing.assert_allclose(hexapod.leg_lengths_output.Eval(encoder_context), q_ik, atol=1e-12)
    assert hexapod.constraint_violation(context) < 1e-12
    np.testing.assert_allclose(hexapod.actuation.target(context), q_ik)
    # Each tube's axis (its body z) points from A_i along u_i.
    plant_context = hexapod.plant.GetMyContextFromRoot(context)
    for i in range(6):
        X_WT = hexapod.plant.EvalBodyPoseInWorld(plant_context, hexapod.plant.GetBodyByName(f"tube_{i}"))
        np.testing.assert_allclose(X_WT.translation(), g.p_WA[i], atol=1e-12)
        np.testing.assert_allclose(X_WT.rotation().matrix()[:, 2], u_W[i], atol=1e-12)


def test_default_context_is_the_home_pose(cfg, built):
    hexapod, diagram = built
    context = diagram.CreateDefaultContext()
    np.testing.assert_allclose(hexapod.platform_pose(context).p, cfg.geometry.home_pose().p, atol=1e-12)
    assert hexapod.constraint_violation(context) < 1e-12


def test_unreachable_initial_pose_is_refused(cfg, built):
    hexapod, diagram = built
    with pytest.raises(KinematicsError, match="stroke"):
        hexapod.set_initial_pose(diagram.CreateDefaultContext(), Pose(np.eye(3), [0.0, 0.0, 0.60]))


def test_tube_geometry_is_the_observed_cylinder(cfg, built):
    """A dark cylinder of radius leg_radius on each tube, centred on the axis through A_i, with perception role."""
    hexapod, diagram = built
    inspector = hexapod.scene_graph.model_inspector()
    plant = hexapod.plant
    for i in range(6):
        frame = plant.GetBodyFrameIdOrThrow(plant.GetBodyByName(f"tube_{i}").index())
        tubes = [gid for gid in inspector.GetGeometries(frame, Role.kPerception) if inspector.GetName(gid).endswith(f"tube_{i}")]
        assert len(tubes) == 1
        shape = inspector.GetShape(tubes[0])
        assert shape.radius() == pytest.approx(cfg.geometry.leg_radius)
        assert shape.length() == pytest.approx(TUBE_LENGTH) and TUBE_LENGTH < cfg.geometry.stroke_min
        X_TG = inspector.GetPoseInFrame(tubes[0])
        np.testing.assert_allclose(X_TG.translation(), [0, 0, TUBE_LENGTH / 2], atol=1e-15)
        rgba = inspector.GetIllustrationProperties(tubes[0]).GetProperty("phong", "diffuse")
        assert max(rgba.r(), rgba.g(), rgba.b()) < 0.3  # dark against a light background


@pytest.fixture(scope="module")
def motion(cfg):
    """1 s of a smooth leg velocity command from a mid-stroke pose (legs move both ways)."""
    X0 = pose_with_equal_legs(cfg.geometry, 0.41)
    velocity = np.array([0.02, -0.02, 0.01, -0.01, 0.015, 0.0])
    return X0, velocity, run_bare_plant(cfg, velocity, 1.0, X_WE0=X0)


def test_legs_follow_a_constant_velocity_command(motion):
    X0, velocity, run = motion
    expected = 0.41 + run.times[:, None] * velocity[None]
    np.testing.assert_allclose(run.targets, expected, atol=1e-12)
    # PD tracking under the platform weight: a few micrometres.
    assert np.max(np.abs(run.leg_lengths - expected)) < 20e-6


def test_ball_constraints_stay_closed(motion):
    _, _, run = motion
    assert run.constraint_violation.max() < 1e-6


def test_platform_pose_equals_forward_kinematics_of_leg_lengths(cfg, motion):
    _, _, run = motion
    for k in (len(run.times) // 2, len(run.times) - 1):
        X_plant = run.platform_poses[k]
        X_fk = forward_kinematics(cfg.geometry, run.leg_lengths[k], seed=run.platform_poses[0]).X_WE
        assert np.linalg.norm(X_fk.p - X_plant.p) < 5e-6
        assert rotation_angle_between(X_fk.R, X_plant.R) < 5e-5


def test_no_jump_on_the_first_step(cfg):
    run = run_bare_plant(cfg, np.zeros(6), 0.05, X_WE0=cfg.goal_pose())
    displacement = [np.linalg.norm(X.p - run.platform_poses[0].p) for X in run.platform_poses]
    assert displacement[1] < 20e-6 and max(displacement) < 20e-6


def test_stroke_clamp_holds(cfg):
    g = cfg.geometry
    velocity = np.array([0.05, 0.05, 0.05, 0.05, 0.05, 0.05])
    run = run_bare_plant(cfg, velocity, 0.5, X_WE0=pose_with_equal_legs(g, g.stroke_max - 0.01), sample_period=0.05)
    assert run.targets.max() == pytest.approx(g.stroke_max, abs=1e-15)
    np.testing.assert_allclose(run.targets[-1], g.stroke_max)
    assert run.leg_lengths.max() <= g.stroke_max + 1e-6
    np.testing.assert_allclose(run.leg_lengths[-1], g.stroke_max, atol=20e-6)
    # Back down: the target leaves the stop at once (no wind-up).
    back = run_bare_plant(cfg, -velocity, 0.1, X_WE0=pose_with_equal_legs(g, g.stroke_max), sample_period=0.05)
    np.testing.assert_allclose(back.targets[-1], g.stroke_max - 0.005, atol=1e-12)


def test_benchmark_bare_plant_reports_its_keys(cfg):
    result = benchmark_bare_plant(cfg, 0.2)
    for key in ("real_time_factor", "wall_time_s", "time_per_step_ms", "final_constraint_violation_m"):
        assert np.isfinite(result[key])
    assert result["real_time_factor"] > 0 and result["duration_s"] == 0.2
