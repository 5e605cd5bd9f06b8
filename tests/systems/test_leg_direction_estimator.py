import numpy as np

from legvision.models.camera import observe_legs
from legvision.models.lines import plucker_from_point_direction
from legvision.systems.leg_direction_estimator import LegDirectionEstimator
from tests.systems.conftest import near_goal_pose, set_vector_inputs


def evaluate(cfg, edges, visibility):
    est = LegDirectionEstimator(cfg.geometry, cfg.camera)
    context = est.CreateDefaultContext()
    set_vector_inputs(est, context, leg_edges=edges, leg_visibility=visibility)
    out = {name: est.GetOutputPort(name).Eval(context).copy() for name in ("leg_directions", "leg_axes", "leg_validity")}
    return est, out


def test_ports(cfg):
    est, out = evaluate(cfg, np.zeros(36), np.zeros(6))
    assert [est.get_input_port(i).get_name() for i in range(2)] == ["leg_edges", "leg_visibility"]
    assert {k: v.size for k, v in out.items()} == {"leg_directions": 18, "leg_axes": 42, "leg_validity": 6}
    assert np.all(out["leg_validity"] == 0) and np.all(out["leg_directions"] == 0)


def test_exact_edges_give_the_true_directions_and_axes_in_any_edge_order(cfg):
    pose = near_goal_pose(cfg, 0.4)
    obs = observe_legs(cfg.geometry, cfg.camera, pose)
    edges = obs.edges.copy()
    edges[::2] = edges[::2, ::-1]  # swap edge 1 and edge 2 of legs 0, 2, 4: the sign must not change
    _, out = evaluate(cfg, edges, np.ones(6))
    assert np.all(out["leg_validity"] == 1)
    np.testing.assert_allclose(out["leg_directions"].reshape(6, 3), obs.u_C, atol=1e-12)
    axes = out["leg_axes"].reshape(6, 7)
    _, h_dir, h = plucker_from_point_direction(obs.p_CA, obs.u_C)
    np.testing.assert_allclose(axes[:, :3], obs.u_C, atol=1e-12)
    np.testing.assert_allclose(h, axes[:, 6], rtol=1e-9)
    # Same line: either the same normal or (for swapped edge order, axis orientation kept by u) the same h_dir.
    np.testing.assert_allclose(np.abs(np.sum(axes[:, 3:6] * h_dir, axis=1)), 1.0, atol=1e-9)


def test_invisible_or_degenerate_legs_are_invalid(cfg):
    obs = observe_legs(cfg.geometry, cfg.camera, cfg.geometry.home_pose())
    edges = obs.edges.copy()
    edges[1, 1] = edges[1, 0]  # parallel edges: no vanishing point
    edges[4] = 0.0
    visibility = np.ones(6)
    visibility[4] = 0.0
    _, out = evaluate(cfg, edges, visibility)
    np.testing.assert_array_equal(out["leg_validity"], [1, 0, 1, 1, 0, 1])
    u = out["leg_directions"].reshape(6, 3)
    assert np.all(u[[1, 4]] == 0) and np.allclose(u[[0, 2, 3, 5]], obs.u_C[[0, 2, 3, 5]], atol=1e-12)


def test_outputs_follow_input_changes(cfg):
    est = LegDirectionEstimator(cfg.geometry, cfg.camera)
    context = est.CreateDefaultContext()
    for fraction in (0.0, 1.0):
        obs = observe_legs(cfg.geometry, cfg.camera, near_goal_pose(cfg, fraction))
        set_vector_inputs(est, context, leg_edges=obs.edges, leg_visibility=np.ones(6))
        np.testing.assert_allclose(est.GetOutputPort("leg_directions").Eval(context).reshape(6, 3), obs.u_C, atol=1e-12)


def test_two_contexts_keep_their_own_estimates(cfg):
    """The shared estimate lives in each context's cache, not on the system: interleaved contexts do not mix."""
    est = LegDirectionEstimator(cfg.geometry, cfg.camera)
    contexts, truths = [], []
    for fraction in (0.0, 1.0):
        obs = observe_legs(cfg.geometry, cfg.camera, near_goal_pose(cfg, fraction))
        context = est.CreateDefaultContext()
        set_vector_inputs(est, context, leg_edges=obs.edges, leg_visibility=np.ones(6))
        contexts.append(context)
        truths.append(obs.u_C)
    assert not np.allclose(truths[0], truths[1], atol=1e-3)
    for context, u_C in [*zip(contexts, truths), *zip(contexts[::-1], truths[::-1])]:
        np.testing.assert_allclose(est.GetOutputPort("leg_directions").Eval(context).reshape(6, 3), u_C, atol=1e-12)
        np.testing.assert_array_equal(est.GetOutputPort("leg_validity").Eval(context), np.ones(6))


def test_estimate_is_the_composition_of_valid_edge_pairs_and_eq_17_bit_for_bit(rng):
    """estimate_leg_directions against the functions it replaces on the per-sample path, degenerate pairs included."""
    from legvision.models.lines import direction_from_edges
    from legvision.systems.leg_direction_estimator import estimate_leg_directions, valid_edge_pairs

    for k in range(2000):
        e1, e2, up = rng.normal(size=(6, 3)), rng.normal(size=(6, 3)), rng.normal(size=3)
        e2[k % 6] = 3.0 * e1[k % 6]  # parallel edges
        e1[(k + 1) % 6] = np.nan if k % 2 else 0.0
        visible = rng.uniform(size=6) > 0.2
        valid = valid_edge_pairs(e1, e2, visible)
        want = np.zeros((6, 3))
        if valid.any():
            want[valid] = direction_from_edges(e1[valid], e2[valid], up)
        u, got_valid = estimate_leg_directions(e1, e2, visible, up)
        assert np.array_equal(got_valid, valid) and np.array_equal(u, want)
