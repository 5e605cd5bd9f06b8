"""The planar mechanism of Section III-D (2005 paper): planar frames, steps 2 and 4 in them, eq. (10) and (18)."""
import numpy as np
import pytest

from legvision.analysis.identifiability import check_plan
from legvision.analysis.mechanism_experiment import run_planar
from legvision.models.errors import CalibrationError
from legvision.models.mechanism_planar import in_planar_frames, perturbed_planar, planar_4prr, planar_frame, planar_platform_points


def test_planar_frame_axes_follow_section_iii_d(rng):
    n = np.array([0.1, -0.2, 1.0]) / np.linalg.norm([0.1, -0.2, 1.0])
    p1, p2 = rng.normal(size=3), rng.normal(size=3)
    X = planar_frame(p1, p2, n)
    assert np.allclose(X.R.T @ X.R, np.eye(3)) and np.linalg.det(X.R) == pytest.approx(1.0)
    assert np.allclose(X.R[:, 2], n) and np.allclose(X.p, p1)
    local = X.inverse().apply(p2)  # p2 on the x axis once projected on the plane
    assert local[0] > 0 and abs(local[1]) < 1e-12


def test_planar_truth_stays_planar_and_frames_keep_the_kinematics(rng):
    design, p_EB = planar_4prr()
    truth, p_EB_t = perturbed_planar(design, p_EB, rng)
    assert np.allclose(truth.p_BA0[:, 2], 0) and np.allclose(truth.w_B[:, 2], 0) and np.allclose(p_EB_t[:, 2], 0)
    mech_B, p_EB_E, X_oB, X_oE = in_planar_frames(truth, p_EB_t)
    assert np.allclose(mech_B.p_BA0[0], 0) and abs(mech_B.p_BA0[1, 1]) < 1e-12 and np.allclose(mech_B.p_BA0[:, 2], 0)
    assert np.allclose(p_EB_E[0], 0) and abs(p_EB_E[1, 1]) < 1e-12 and np.allclose(p_EB_E[:, 2], 0)
    B_old = planar_platform_points(p_EB_t, [0.03, -0.02, 0.1])
    assert np.allclose(truth.actuator_positions(B_old), mech_B.actuator_positions(X_oB.inverse().apply(B_old)))


def test_noise_free_planar_recovers_every_parameter():
    """Every parameter within 1e-6 m / 1e-6 rad; eq. (5) gives the plane normal at A_j (step 1) and at B_j (IV-D 2)."""
    r = run_planar(0.0, seed=3)
    assert r["max_parameter_error_mm"] < 1e-3
    assert r["max_axis_angle_error_mrad"] < 1e-3
    assert r["max_normal_error_mrad"] < 1e-3 and r["max_B_axis_error_mrad"] < 1e-3
    assert r["pose_error_max_mm"] < 1e-3 and r["pose_error_max_mrad"] < 1e-3
    moved = [abs(p["truth"] - p["a_priori"]) for p in r["parameters"].values()]
    assert max(moved) > 1e-3  # the truth differs from the a-priori design by millimetres


def test_noise_free_planar_two_locations_of_three_legs():
    r = run_planar(0.0, seed=4, observed=((0, 1, 2), (1, 2, 3)))
    assert r["max_parameter_error_mm"] < 1e-3 and r["max_axis_angle_error_mrad"] < 1e-3


@pytest.mark.parametrize("observed, equation", [
    ([(0,), (1,), (2,), (3,)], "eq. 10, planar"),
    ([(0, 1, 2), (2, 3)], "eq. 18, planar"),
])
def test_planar_plans_violating_eq_10_or_18_are_refused(observed, equation):
    with pytest.raises(CalibrationError, match=equation):
        check_plan(4, observed, revolute_legs=(0, 1, 2, 3), planar=True)


def test_planar_counts_differ_from_the_spatial_ones():
    """Five distance pairs: enough for the planar n_e = 2n - 3 = 5 (eq. 18), not for the spatial 3n - 6 = 6 (eq. 17)."""
    plan = [(0, 1, 2), (2, 3), (0, 3)]
    counts = check_plan(4, plan, revolute_legs=(0, 1, 2, 3), planar=True, needs_transforms=False)
    assert counts.n_b == 3 * 4 - 2 and counts.n_e == 2 * 4 - 3 and counts.step4_equations == 5
    with pytest.raises(CalibrationError, match="eq. 17"):
        check_plan(4, plan, revolute_legs=(0, 1, 2, 3), needs_transforms=False)


def test_planar_with_universal_or_spherical_joints_is_refused():
    with pytest.raises(CalibrationError, match="no universal joint"):
        check_plan(4, [(0, 1, 2, 3)], revolute_legs=(0, 1, 2, 3), planar=True, universal_legs=(1,))
    with pytest.raises(CalibrationError, match="revolute joint at every A_j"):
        check_plan(4, [(0, 1, 2, 3)], revolute_legs=(0, 1), planar=True)
