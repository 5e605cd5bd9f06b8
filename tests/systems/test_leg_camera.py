import dataclasses

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import InitializeParams, Simulator

from legvision.models.errors import ConfigError
from legvision.models.measurement import measure_leg_edges
from legvision.systems.leg_camera import LegCamera
from tests.systems.conftest import near_goal_pose


def make(cfg, camera=None, noise_deg=0.0, seed=3, pose=None):
    cam = LegCamera(cfg.geometry, camera or cfg.camera, noise_deg, 50.0, seed, platform_body_index=1)
    context = cam.CreateDefaultContext()
    pose = pose if pose is not None else near_goal_pose(cfg)
    cam.GetInputPort("body_poses").FixValue(context, AbstractValue.Make([RigidTransform(), pose.to_drake()]))
    return cam, context, pose


def test_ports_and_sizes(cfg):
    cam, _, _ = make(cfg)
    assert cam.num_input_ports() == 1 and cam.get_input_port(0).get_name() == "body_poses"
    sizes = {cam.get_output_port(i).get_name(): cam.get_output_port(i).size() for i in range(cam.num_output_ports())}
    assert sizes == {"leg_edges": 36, "leg_edges_pixels": 36, "leg_visibility": 6}


def test_sample_at_initialization_matches_the_shared_measurement_function(cfg):
    cam, context, pose = make(cfg, noise_deg=0.05, seed=7)
    sim = Simulator(cam, context)
    sim.Initialize()
    edges = cam.GetOutputPort("leg_edges").Eval(context).reshape(6, 2, 3)
    expected = measure_leg_edges(cfg.geometry, cfg.camera, pose, np.deg2rad(0.05), np.random.default_rng(7))
    assert np.all(expected.visible)
    np.testing.assert_allclose(edges, expected.edges, atol=1e-15)
    # Noise really was applied, at the stated amplitude.
    clean = measure_leg_edges(cfg.geometry, cfg.camera, pose, 0.0, None).edges
    angles = np.arccos(np.clip(np.sum(edges * clean, axis=-1), -1, 1))
    assert 0 < angles.max() <= np.deg2rad(0.05) + 1e-12


def test_reinitialization_repeats_the_noise_stream_and_samples_are_held(cfg):
    cam, context, _ = make(cfg, noise_deg=0.1, seed=1)
    sim = Simulator(cam, context)
    sim.Initialize()
    first = cam.GetOutputPort("leg_edges").Eval(context).copy()
    sim.AdvanceTo(0.015)  # before the next sample at 0.02 s: held
    held = cam.GetOutputPort("leg_edges").Eval(context).copy()
    sim.AdvanceTo(0.021)
    later = cam.GetOutputPort("leg_edges").Eval(context).copy()
    context.SetTime(0.0)
    sim.Initialize()
    np.testing.assert_array_equal(cam.GetOutputPort("leg_edges").Eval(context), first)
    np.testing.assert_array_equal(held, first)
    assert not np.allclose(later, first)  # a fresh noise draw at the 0.02 s sample


def test_pixel_lines_pass_through_the_projected_edge_points(cfg):
    cam, context, _ = make(cfg)
    Simulator(cam, context).Initialize()
    edges = cam.GetOutputPort("leg_edges").Eval(context).reshape(12, 3)
    pixels = cam.GetOutputPort("leg_edges_pixels").Eval(context).reshape(12, 3)
    np.testing.assert_allclose(np.linalg.norm(pixels[:, :2], axis=1), 1.0)
    for h, l in zip(edges, pixels):
        for other in (np.array([1.0, 0.3, 0.2]), np.array([-0.2, 1.0, 0.5])):
            x = np.cross(h, other)  # a point of the edge's plane through the optical centre
            col_row = cfg.camera.project(x if x[2] > 0 else -x)
            assert abs(l @ np.append(col_row, 1.0)) < 1e-6


def test_invisible_legs_give_zeros_and_flag(cfg):
    narrow = dataclasses.replace(cfg.camera, width=400, cx=199.5)  # crops the image around its centre
    cam, context, pose = make(cfg, camera=narrow)
    Simulator(cam, context).Initialize()
    visible = cam.GetOutputPort("leg_visibility").Eval(context)
    edges = cam.GetOutputPort("leg_edges").Eval(context).reshape(6, 6)
    assert 0 < visible.sum() < 6
    assert np.all(edges[visible == 0] == 0.0) and np.all(np.abs(edges[visible == 1]).sum(axis=1) > 0)


def test_bad_arguments(cfg):
    with pytest.raises(ConfigError):
        LegCamera(cfg.geometry, cfg.camera, -1.0, 50.0, 0, 1)
    with pytest.raises(ConfigError):
        LegCamera(cfg.geometry, cfg.camera, 0.0, 0.0, 0, 1)


def test_samples_follow_one_generator_of_the_seed_and_contexts_keep_their_own_stream(cfg):
    """Sample k draws what the k-th measure_leg_edges call on default_rng(seed) draws; a cloned context continues
    its own copy of the stream (the stream index is state of the context, not of the system)."""
    cam, context, pose = make(cfg, noise_deg=0.1, seed=4)
    sim = Simulator(cam, context)
    sim.Initialize()
    rng = np.random.default_rng(4)
    for k in range(4):
        if k:
            sim.AdvanceTo(0.02 * k + 0.001)
        want = measure_leg_edges(cfg.geometry, cfg.camera, pose, np.deg2rad(0.1), rng).edges
        np.testing.assert_allclose(cam.GetOutputPort("leg_edges").Eval(context).reshape(6, 2, 3), want, rtol=0, atol=1e-15)
        if k == 1:
            twin = context.Clone()
    twin_sim = Simulator(cam, twin)
    twin_sim.Initialize(InitializeParams(suppress_initialization_events=True))
    twin_sim.AdvanceTo(0.041)  # its sample 2, drawn from its own stream: the one context's sample 2
    rng = np.random.default_rng(4)
    for _ in range(3):
        want = measure_leg_edges(cfg.geometry, cfg.camera, pose, np.deg2rad(0.1), rng).edges
    np.testing.assert_allclose(cam.GetOutputPort("leg_edges").Eval(twin).reshape(6, 2, 3), want, rtol=0, atol=1e-15)
