"""One built closed loop serves many runs: everything a run changes lives in its context."""
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from legvision.diagrams.closed_loop import build_closed_loop, new_run_context, scenario_poses, simulate_closed_loop
from legvision.models.config import load_config
from legvision.models.errors import ConfigError
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rpy

DURATION = 0.6


@pytest.fixture(scope="module")
def runs():
    """Two runs that differ in everything per-run: noise, seed, gain, goal and ^cA_i estimate."""
    base = load_config(None).with_overrides([("scenario", "duration", DURATION)])
    start, goal = scenario_poses(base)
    rng = np.random.default_rng(5)
    other_goal = goal @ Pose(rotation_from_rpy(np.deg2rad([0.0, 4.0, -3.0])), np.array([0.01, -0.005, 0.0]))
    return [
        (base.with_overrides(["noise.amplitude_deg=0.05", "noise.seed=1", "controller.gain=1.5"]), goal,
         base.p_CA_true + 2e-3 * rng.standard_normal((6, 3))),
        (base.with_overrides(["noise.amplitude_deg=0.1", "noise.seed=2", "controller.adaptive=true"]), other_goal, None),
    ]


def separate(runs):
    """Each run on its own freshly built diagram."""
    return [simulate_closed_loop(cfg, goal=goal, p_CA_estimate=p_CA) for cfg, goal, p_CA in runs]


def test_two_contexts_stepped_in_turn_equal_two_separate_runs(runs):
    cfg0 = runs[0][0]
    start, _ = scenario_poses(cfg0)
    loop = build_closed_loop(cfg0)
    simulators, contexts = [], []
    for cfg, goal, p_CA in runs:
        context = new_run_context(loop, cfg, goal, p_CA)
        loop.hexapod.set_initial_pose(context, start)
        simulator = Simulator(loop.diagram, context)
        simulator.Initialize()
        simulators.append(simulator)
        contexts.append(context)
    error_port = loop.controller.GetOutputPort("servo_error")
    period = 1.0 / loop.rate_hz
    n = int(np.floor(DURATION / period + 1e-9)) + 1
    poses, errors = [[], []], [[], []]
    for k in range(n):  # alternate: run 0 to sample k, then run 1 to sample k
        for r, (simulator, context) in enumerate(zip(simulators, contexts)):
            simulator.AdvanceTo(k * period + 2 * loop.latency_s)  # the sampling of run_and_log
            poses[r].append(loop.hexapod.platform_pose(context))
            errors[r].append(error_port.Eval(loop.controller.GetMyContextFromRoot(context)).copy())
    for r, alone in enumerate(separate(runs)):
        np.testing.assert_array_equal(np.array(errors[r]), alone.signals["servo_error"])
        np.testing.assert_array_equal(np.array([X.p for X in poses[r]]), np.array([X.p for X in alone.platform_poses]))
    # The two runs really differ (else the comparison could not see them mixed up).
    assert not np.allclose(errors[0], errors[1])


def test_rerunning_one_diagram_equals_building_one_per_run(runs):
    loop = build_closed_loop(runs[1][0])  # built for the second run's parameters, used for both
    for (cfg, goal, p_CA), alone in zip(runs, separate(runs)):
        again = simulate_closed_loop(cfg, goal=goal, p_CA_estimate=p_CA, loop=loop)
        for name in ("leg_edges", "servo_error", "servo_status", "leg_lengths"):
            np.testing.assert_array_equal(again.signals[name], alone.signals[name])
        np.testing.assert_array_equal(again.u_desired_C, alone.u_desired_C)
        assert again.summary["gain"] == alone.summary["gain"] == cfg.controller.gain


def test_a_diagram_refuses_a_run_that_needs_another_structure(runs):
    cfg = runs[0][0]
    loop = build_closed_loop(cfg)
    with pytest.raises(ConfigError, match="built for another"):
        new_run_context(loop, cfg.with_overrides(["controller.legs=[0, 2, 4]"]))
    with pytest.raises(ConfigError, match="camera"):
        simulate_closed_loop(cfg, loop=loop, camera="rendered")
