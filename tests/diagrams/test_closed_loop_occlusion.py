"""The closed loop when a leg hides behind another mid-run (camera.model_occlusions, docs/occlusion.md).

Camera moved to (0.342, 0.940, 0.45) m (70 deg around the base, a little higher): on the default
Section VI-B scenario leg 1 passes behind a nearer leg about 0.5 s into the run and stays hidden.
"""
import numpy as np
import pytest

pytest.importorskip("pydrake")

from legvision.diagrams.closed_loop import build_closed_loop, run_and_log, scenario_poses, simulate_closed_loop  # noqa: E402
from legvision.models.config import merge_and_validate  # noqa: E402
from legvision.models.vision_kinematics import inverse_differential_kinematics, leg_velocity_command  # noqa: E402
from legvision.systems.leg_servo_controller import STATUS_OK, STATUS_TOO_FEW_LEGS  # noqa: E402

OCCLUDING_VIEW = {"camera": {"model_occlusions": True, "position": [0.342, 0.940, 0.45]}}
HIDDEN_LEG = 1


@pytest.fixture(scope="module")
def cfg():
    return merge_and_validate(OCCLUDING_VIEW)


@pytest.fixture(scope="module")
def run(cfg):
    return simulate_closed_loop(cfg.with_overrides(["scenario.duration=6.0"]))


def test_leg_is_hidden_mid_run_and_dropped_from_the_error(run):
    visible = run.signals["leg_visibility"] > 0.5
    assert visible[0].all()  # all six seen at the start
    hidden = ~visible
    assert hidden[:, HIDDEN_LEG].sum() > 100 and hidden.sum(axis=0)[np.arange(6) != HIDDEN_LEG].sum() == 0
    first = int(np.argmax(hidden[:, HIDDEN_LEG]))
    assert 0.2 < run.times[first] < 1.5
    E = run.signals["servo_error"].reshape(len(run.times), 6, 3)
    status = run.signals["servo_status"]
    assert np.all(E[hidden[:, HIDDEN_LEG], HIDDEN_LEG] == 0.0)  # out of E (and N)
    assert np.all(status[hidden[:, HIDDEN_LEG], 1] == 5) and np.all(status[:, 0] == STATUS_OK)
    assert np.all(run.signals["leg_validity"][hidden[:, HIDDEN_LEG], HIDDEN_LEG] == 0.0)


def test_hidden_leg_keeps_its_last_direction_in_d_inv(cfg, run):
    visible = run.signals["leg_visibility"][:, HIDDEN_LEG] > 0.5
    first = int(np.argmax(~visible))
    u = run.signals["leg_directions"].reshape(len(run.times), 6, 3)
    last_seen = u[first - 1, HIDDEN_LEG]
    p_CA = cfg.camera.X_CW.apply(cfg.geometry.p_WA)
    k = first + 50
    assert not visible[k]
    u_used = u[k].copy()
    u_used[HIDDEN_LEG] = last_seen
    tau_c = run.signals["camera_twist"][k]
    q_dot = leg_velocity_command(inverse_differential_kinematics(u_used, p_CA), tau_c)
    np.testing.assert_allclose(run.leg_velocity_command[k], q_dot, rtol=1e-9, atol=1e-12)
    # The leg's true direction has moved on since: with it the command would differ.
    true_u = cfg.camera.X_CW.rotate(run.platform_poses[k].apply(cfg.geometry.p_EB)[HIDDEN_LEG] - cfg.geometry.p_WA[HIDDEN_LEG])
    true_u /= np.linalg.norm(true_u)
    assert np.degrees(np.arccos(np.clip(true_u @ last_seen, -1, 1))) > 0.5


def test_loop_converges_with_the_remaining_five_legs(run):
    s = run.summary
    print(f"occluded view: leg {HIDDEN_LEG} hidden {int((run.signals['leg_visibility'][:, HIDDEN_LEG] < 0.5).sum())} "
          f"of {len(run.times)} samples; final position error {s['final_position_error_mm']:.3f} mm, "
          f"orientation {s['final_orientation_error_deg']:.4f} deg, E^T E {s['final_error_norm_sq']:.2e}, "
          f"fitted rate {s['fitted_decay_rate']:.3f}")
    assert run.E_sq[-1] < 1e-4 * run.E_sq[0]
    assert s["final_position_error_mm"] < 1.0 and s["final_orientation_error_deg"] < 0.2
    assert s["fitted_decay_rate"] == pytest.approx(-2.0, rel=0.1)  # eq. (28) with lambda = 1 on five legs
    assert s["constraint_violation_max_m"] < 1e-6 and s["stroke_ok"]


def test_too_few_legs_left_stops_the_servo_with_zero_command(cfg):
    """Servo on legs 1, 3, 5 only: when leg 1 hides, two are left, the command drops to zero and the platform halts."""
    start, goal = scenario_poses(cfg)
    p_CA = cfg.camera.X_CW.apply(cfg.geometry.p_WA)
    loop = build_closed_loop(cfg.with_overrides(["controller.legs=[1, 3, 5]"]), goal, p_CA)
    r = run_and_log(loop, start, 2.0)
    status, command = r.signals["servo_status"], r.signals["leg_velocity_command"]
    hidden = r.signals["leg_visibility"][:, HIDDEN_LEG] < 0.5
    assert hidden.any() and not hidden[0]
    first = int(np.argmax(hidden))
    assert np.all(status[:first, 0] == STATUS_OK) and np.any(np.abs(command[first - 1]) > 1e-4)
    assert np.all(status[first:, 0] == STATUS_TOO_FEW_LEGS) and np.all(command[first:] == 0.0)
    # Once the command is zero the platform stays where it was (within the PD's settling).
    moved = np.linalg.norm(r.platform_poses[-1].p - r.platform_poses[first + 5].p)
    assert moved < 1e-4 and np.all(hidden[first:])
    assert np.max(r.signals["constraint_violation"]) < 1e-6
