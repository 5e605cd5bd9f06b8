"""MultiCameraLegFusion and FrameGrabber: the several-camera leg observation."""
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from legvision.models.camera import observe_legs
from legvision.models.config import load_config
from legvision.models.measurement import measure_leg_edges
from legvision.systems.frame_grabber import FrameGrabber
from legvision.systems.leg_direction_estimator import LegDirectionEstimator
from legvision.systems.multi_camera_fusion import MultiCameraLegFusion
from tests.systems.conftest import near_goal_pose, set_vector_inputs



@pytest.fixture(scope="module")
def two():
    from pathlib import Path

    return load_config(Path(__file__).resolve().parents[2] / "examples" / "configs" / "two_cameras.toml")


def fusion_for(cfg, max_age=0.03, sigma=1e-3):
    R = np.stack([cfg.camera.X_CW.R @ m.X_WC.R for m in cfg.camera_models])
    return MultiCameraLegFusion(R, cfg.camera.X_CW.rotate([0.0, 0.0, 1.0]), [max_age] * len(R), [sigma] * len(R))


def evaluate(fusion, frames, time=0.0):
    """frames: per camera (edges (6, 2, 3), visibility (6,), sample_time)."""
    context = fusion.CreateDefaultContext()
    context.SetTime(time)
    for k, (edges, visibility, t) in enumerate(frames):
        set_vector_inputs(fusion, context, **{f"leg_edges_{k}": np.nan_to_num(edges), f"leg_visibility_{k}": visibility,
                                              f"leg_edge_uncertainty_{k}": np.zeros(12), f"sample_time_{k}": [t]})
    return {name: fusion.GetOutputPort(name).Eval(context).copy()
            for name in ("leg_directions", "leg_validity", "legs_seen_per_camera", "camera_age")}


def test_one_camera_is_the_single_camera_estimator(cfg):
    obs = measure_leg_edges(cfg.geometry, cfg.camera, near_goal_pose(cfg, 0.5), np.deg2rad(0.1), np.random.default_rng(4))
    est = LegDirectionEstimator(cfg.geometry, cfg.camera)
    context = est.CreateDefaultContext()
    set_vector_inputs(est, context, leg_edges=np.nan_to_num(obs.edges), leg_visibility=obs.visible.astype(float))
    out = evaluate(fusion_for(cfg), [(obs.edges, obs.visible.astype(float), 0.0)])
    np.testing.assert_allclose(out["leg_directions"], est.GetOutputPort("leg_directions").Eval(context), atol=1e-12)
    np.testing.assert_array_equal(out["leg_validity"], est.GetOutputPort("leg_validity").Eval(context))


def test_hand_off_a_leg_hidden_in_camera_0_stays_valid_from_camera_1(two):
    pose = near_goal_pose(two, 0.7)
    obs = [observe_legs(two.geometry, m, pose) for m in two.camera_models]
    hidden = np.ones(6)
    hidden[[1, 4]] = 0.0
    edges0 = np.where(hidden[:, None, None] > 0, obs[0].edges, 0.0)
    out = evaluate(fusion_for(two), [(edges0, hidden, 0.0), (obs[1].edges, np.ones(6), 0.0)])
    assert np.all(out["leg_validity"] == 1)
    np.testing.assert_allclose(out["leg_directions"].reshape(6, 3), obs[0].u_C, atol=1e-12)
    np.testing.assert_array_equal(out["legs_seen_per_camera"].reshape(2, 6), [hidden, np.ones(6)])
    # Hidden in both: dropped.
    out = evaluate(fusion_for(two), [(edges0, hidden, 0.0), (obs[1].edges, hidden, 0.0)])
    np.testing.assert_array_equal(out["leg_validity"], hidden)


def test_a_stale_camera_counts_as_unseen(two):
    pose = near_goal_pose(two, 0.7)
    obs = [observe_legs(two.geometry, m, pose) for m in two.camera_models]
    only_in_1 = np.ones(6)
    only_in_1[2] = 0.0
    frames = [(np.where(only_in_1[:, None, None] > 0, obs[0].edges, 0.0), only_in_1, 1.0), (obs[1].edges, np.ones(6), 0.98)]
    fresh = evaluate(fusion_for(two, max_age=0.03), frames, time=1.0)
    assert np.all(fresh["leg_validity"] == 1)
    np.testing.assert_allclose(fresh["camera_age"], [0.0, 0.02], atol=1e-12)
    stale = evaluate(fusion_for(two, max_age=0.015), frames, time=1.0)  # camera 1's frame is 20 ms old
    np.testing.assert_array_equal(stale["leg_validity"], only_in_1)
    assert np.all(stale["legs_seen_per_camera"].reshape(2, 6)[1] == 0)
    dead = evaluate(fusion_for(two), [(obs[0].edges, np.ones(6), -np.inf), (obs[1].edges, np.ones(6), -np.inf)], time=0.5)
    assert np.all(dead["leg_validity"] == 0) and np.all(dead["leg_directions"] == 0)


def test_frame_grabber_latches_time_stamps_and_injects_faults():
    grabber = FrameGrabber(rate_hz=10.0, phase_s=0.02, dark_after_s=0.25, frozen_after_s=0.45)
    simulator = Simulator(grabber)
    context = simulator.get_mutable_context()
    set_vector_inputs(grabber, context, leg_edges=np.ones(36), leg_visibility=np.ones(6), leg_edge_uncertainty=np.zeros(12))
    simulator.Initialize()
    rows = []
    for t in (0.05, 0.13, 0.23, 0.33, 0.43, 0.53, 0.83):
        simulator.AdvanceTo(t)
        rows.append((grabber.GetOutputPort("sample_time").Eval(context)[0], grabber.GetOutputPort("leg_visibility").Eval(context)[0]))
    times, seen = np.array(rows).T
    np.testing.assert_allclose(times, [0.0, 0.12, 0.22, 0.32, 0.42, 0.42, 0.42], atol=1e-9)  # frozen from 0.45 s
    np.testing.assert_array_equal(seen, [1, 1, 1, 0, 0, 0, 0])  # dark from 0.25 s
