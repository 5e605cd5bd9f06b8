"""Designed step-1 poses of the 2005 method (analysis/mechanism_design.py): the CRLB against simulation, the design against random."""
import numpy as np
import pytest

from legvision.analysis import leg_calibration as lc
from legvision.analysis.mechanism_design import PoseDesign, check_pose_design, choose_poses, pose_information, predicted_centre_rms
from legvision.analysis.mechanism_experiment import I4Plate, Simulation, candidate_poses, i4_cameras, run
from legvision.models.errors import LegvisionError
from legvision.models.mechanism_i4 import TABLE_II_IDENTIFIED, i4_mechanism
from legvision.models.mechanism_measurement import bar_axis_from_edges, measure_bar_edges, orient_edges


def i4_candidates(count, seed=0):
    mech = i4_mechanism(TABLE_II_IDENTIFIED)
    plate = I4Plate(TABLE_II_IDENTIFIED)
    sim = Simulation(mech, plate, i4_cameras(1, TABLE_II_IDENTIFIED.H), ((0, 1, 2, 3),), 0.0)
    q_lock = mech.actuator_positions(plate.points(plate.nominal))[1]
    _, start_C, end_C = candidate_poses(sim, 0, 1, q_lock, count, np.random.default_rng(seed))
    return sim, start_C, end_C


def maximum_likelihood_centre(edges, u0, P0, radius):
    """The joint centre P and directions u_k fitted to the measured edge normals (eq. 15-16), each residual in its tangent plane."""
    from scipy.optimize import least_squares

    from legvision.analysis.mechanism_design import _edges, _tangent

    T = _tangent(u0)  # (K, 2, 3)
    basis = _tangent(edges)  # (K, 2 edges, 2, 3)

    def residuals(x):
        P, t = x[:3], x[3:].reshape(-1, 2)
        model = np.array([_edges(P, u + tk @ Tk, radius) for u, tk, Tk in zip(u0, t, T)])
        return np.einsum("keij,kej->kei", basis, model - edges).ravel()

    return least_squares(residuals, np.concatenate([P0, np.zeros(2 * len(u0))]), xtol=1e-14, ftol=1e-14).x[:3]


def test_crlb_of_the_joint_centre_matches_the_maximum_likelihood_scatter():
    sim, start_C, end_C = i4_candidates(5)
    start_C, end_C = start_C[:, 0], end_C[:, 0]  # one bar, five images
    radius, amplitude = sim.mechanism.bar_radius, np.deg2rad(0.002)
    rng = np.random.default_rng(1)
    ml, eq4 = [], []
    for _ in range(80):
        edges = np.array([measure_bar_edges(sim.cameras[0], s[None], e[None], radius, amplitude, rng)[0] for s, e in zip(start_C, end_C)])
        edges = orient_edges(edges, 0.5 * (start_C + end_C))
        u, M = bar_axis_from_edges(edges, radius, end_C - start_C)
        A, _ = lc.joint_centre(u, M)
        eq4.append(np.linalg.norm(A - start_C[0]))
        ml.append(np.linalg.norm(maximum_likelihood_centre(edges, u, A, radius) - start_C[0]))
    bound = predicted_centre_rms(start_C[:, None], end_C[:, None], radius, amplitude)
    assert np.sqrt(np.mean(np.square(ml))) == pytest.approx(bound, rel=0.15)
    assert np.sqrt(np.mean(np.square(eq4))) > 0.95 * bound  # eq. (4) is unweighted: at best the bound


def test_the_weighted_eq4_reaches_the_bound_where_eq4_does_not():
    """leg_calibration.weighted_joint_centre weighs each axis line by the inverse of its placement's covariance (sideways
    h eps, in depth h^2 eps / R): on the same noisy images its scatter is within 30 % of the CRLB, eq. (4)'s is
    several times it (measured 0.95x and 4.0x, 80 draws); noise-free both give the centre to rounding."""
    sim, start_C, end_C = i4_candidates(5)
    start_C, end_C = start_C[:, 0], end_C[:, 0]  # one bar, five images
    radius, amplitude = sim.mechanism.bar_radius, np.deg2rad(0.002)
    exact = bar_axis_from_edges(orient_edges(np.array([measure_bar_edges(sim.cameras[0], s[None], e[None], radius, 0.0, None)[0]
                                                       for s, e in zip(start_C, end_C)]), 0.5 * (start_C + end_C)), radius, end_C - start_C)
    assert np.linalg.norm(lc.weighted_joint_centre(*exact, radius)[0] - start_C[0]) < 1e-9
    rng = np.random.default_rng(1)
    weighted, eq4 = [], []
    for _ in range(80):
        edges = np.array([measure_bar_edges(sim.cameras[0], s[None], e[None], radius, amplitude, rng)[0] for s, e in zip(start_C, end_C)])
        u, M = bar_axis_from_edges(orient_edges(edges, 0.5 * (start_C + end_C)), radius, end_C - start_C)
        weighted.append(np.linalg.norm(lc.weighted_joint_centre(u, M, radius)[0] - start_C[0]))
        eq4.append(np.linalg.norm(lc.joint_centre(u, M)[0] - start_C[0]))
    bound = predicted_centre_rms(start_C[:, None], end_C[:, None], radius, amplitude)
    rms_weighted, rms_eq4 = np.sqrt(np.mean(np.square(weighted))), np.sqrt(np.mean(np.square(eq4)))
    assert rms_weighted < 1.3 * bound and rms_weighted > 0.8 * bound
    assert rms_eq4 > 2 * rms_weighted


def test_a_and_d_optimal_poses_beat_random_ones_by_their_bound():
    sim, start_C, end_C = i4_candidates(40)
    radius = sim.mechanism.bar_radius
    rng = np.random.default_rng(2)
    random_rms = [predicted_centre_rms(start_C[k], end_C[k], radius, 1e-3) for k in (rng.choice(40, 4, replace=False) for _ in range(30))]
    for criterion in ("a-optimal", "d-optimal"):
        chosen = choose_poses(PoseDesign(criterion), 4, start_C, end_C, radius, rng)
        assert len(set(chosen)) == 4
        assert predicted_centre_rms(start_C[chosen], end_C[chosen], radius, 1e-3) < min(random_rms)
    info = pose_information(start_C[:3], end_C[:3], radius)
    assert info.shape == (3, 2, 3, 3)
    assert np.all(np.linalg.eigvalsh(info) > -1e-6 * np.abs(info).max())  # information is positive semi-definite


@pytest.mark.parametrize("mechanism", ["i4", "planar"])
def test_designed_poses_keep_the_noise_free_recovery(mechanism):
    res = run(mechanism, 0.0, 3, 1, 3, 8, pose_design=PoseDesign("a-optimal", 12))
    assert res["max_parameter_error_mm"] < 1e-3
    assert res["joint_centre_error_rms_mm"] < 1e-6


@pytest.mark.parametrize("criterion, poses, candidates, message", [
    ("e-optimal", 3, 40, "unknown design criterion 'e-optimal'"),
    ("a-optimal", 1, 40, "below the identifiability minimum of eq. (4)"),
    ("d-optimal", 41, 40, "more than the 40 candidate poses"),
])
def test_bad_designs_are_refused_naming_the_cause(criterion, poses, candidates, message):
    with pytest.raises(LegvisionError, match=message.replace("(", r"\(").replace(")", r"\)")):
        check_pose_design(criterion, poses, candidates)
