"""The compared controllers (the four and ibvs) on the multibody plant: short (3.5 s, lambda = 3) runs of the default scenario."""
import pytest

from legvision.analysis.compare import ErrorSetting, run_controller
from legvision.diagrams.closed_loop import scenario_poses
from legvision.diagrams.compare_loop import CONTROLLERS, build_compared_loop, check_compared_scenario, true_model
from legvision.models.errors import ConfigError, VisibilityError


@pytest.fixture(scope="module")
def short(cfg):
    return cfg.with_overrides(["controller.gain=3", "scenario.duration=3.5"])


@pytest.mark.parametrize("name", CONTROLLERS)
def test_each_controller_converges_noise_free(short, name):
    row, series = run_controller(short, name, ErrorSetting(0.0, 0.0), seed=0)
    assert row["final_position_error_mm"] < 0.1 and row["final_orientation_error_deg"] < 0.01
    assert row["stopped_samples"] == 0 and row["constraint_violation_max_um"] < 1.0
    # It got there by moving: the start is 10 cm and 15 deg away.
    assert series["position_error_mm"][0] > 50.0 and series["orientation_error_deg"][0] > 10.0


def test_a_model_error_moves_joint_space_control_off_the_goal_not_the_leg_servo(short):
    """Section I: joint control through a wrong model reaches the wrong pose; the leg servo's fixed point u = u_d does not use the model."""
    setting = ErrorSetting(0.0, 3.0)
    leg, _ = run_controller(short, "leg_servo", setting, seed=0)
    joint, _ = run_controller(short, "joint_space", setting, seed=0)
    assert leg["final_position_error_mm"] < 0.1
    assert joint["final_position_error_mm"] > 1.0 and joint["tail_mean_position_error_mm"] > 1.0


def test_unknown_controller_and_invisible_target_are_refused(cfg):
    start, goal = scenario_poses(cfg)
    with pytest.raises(ConfigError, match="unknown controller 'bogus'"):
        build_compared_loop(cfg, "bogus", goal, start, true_model(cfg))
    far = cfg.with_overrides([("target", "points", (5.0, 0, 0, 5.0, 0.1, 0, 5.0, 0, 0.1, 5.0, 0.1, 0.1))])
    with pytest.raises(VisibilityError, match="cannot see target points"):
        check_compared_scenario(far, "pbvs", start, goal, true_model(far))
