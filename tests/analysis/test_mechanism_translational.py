"""The Delta-like and Orthoglide-like mechanisms (Fig. 2 of the 2005 paper): geometry and noise-free calibration."""
import numpy as np
import pytest

from legvision.analysis.mechanism_experiment import run
from legvision.models.mechanism_translational import linear_delta, orthoglide_like


def test_delta_rails_are_parallel_and_legs_reach_the_platform():
    mech, p_EB = linear_delta()
    assert np.allclose(mech.w_B, [0.0, 0.0, 1.0])
    q = mech.actuator_positions(p_EB)
    A = mech.joint_centres(q)
    assert np.allclose(np.linalg.norm(p_EB - A, axis=1), mech.lengths)
    assert np.all(A[:, 2] > p_EB[:, 2])  # the platform hangs below the carriages (branch +1)
    # the two bars of each parallelogram are parallel to the equivalent link A_j B_j
    start, end = mech.bars(q, p_EB)
    assert np.allclose(np.cross(end - start, (p_EB - A)[:, None, :]), 0.0)


def test_orthoglide_actuators_are_orthogonal_and_legs_lie_along_them_at_the_reference():
    mech, p_EB = orthoglide_like()
    assert np.allclose(mech.w_B @ mech.w_B.T, np.eye(3))
    q = mech.actuator_positions(p_EB)
    assert np.allclose(mech.leg_directions(q, p_EB), mech.w_B)
    assert np.allclose(q, 0.25)


@pytest.mark.parametrize("name", ["delta", "orthoglide"])
def test_noise_free_translational_mechanisms_recover_every_parameter(name):
    """Every parameter within 1e-6 m (axis components 1e-6), poses from eq. (20)/(22) within 1e-6 m / 1e-6 rad."""
    r = run(name, 0.0, seed=5, camera_locations=1)
    assert r["max_parameter_error_mm"] < 1e-3 and r["max_axis_component_error_mrad"] < 1e-3
    assert r["pose_error_max_mm"] < 1e-3 and r["pose_error_max_mrad"] < 1e-3
    moved = [abs(p["truth"] - p["a_priori"]) for p in r["parameters"].values()]
    assert max(moved) > 1e-3


def test_translational_plan_with_two_legs_per_location_is_refused():
    from legvision.models.errors import CalibrationError

    with pytest.raises(CalibrationError, match="condition"):
        run("delta", 0.0, seed=0, camera_locations=2, observed=((0, 1), (1, 2)))
