"""Singularity scans of D_inv (eq. 13) and N^T (eq. 29), and the leg-direction ambiguity search."""
import json

import numpy as np
import pytest

from legvision.analysis import singularity as sg
from legvision.analysis.stability import WorkspaceBox, default_box
from legvision.models.config import load_config
from tests.cli.helpers import assert_one_line_error, run
from legvision.models.hexapod import HexapodGeometry, inverse_kinematics_batch
from legvision.models.lines import plucker_from_point_direction
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rpy
from legvision.models.vision_kinematics import interaction_matrices_M, interaction_matrices_N, stack_rows


@pytest.fixture(scope="module")
def cfg():
    return load_config()


def scan_one(cfg, X):
    return sg.scan_measures(cfg.geometry, cfg.camera, X.R[None], X.p[None])


def test_home_pose_condition_number_about_the_platform_centre(cfg):
    values, reachable, _ = scan_one(cfg, cfg.geometry.home_pose())
    assert reachable[0]
    assert 1.0 / values["D_platform_inverse_condition"][0] == pytest.approx(7.29, abs=0.01)
    # Same robot, same pose, another reference point (the optical centre, 1 m away): another number.
    assert abs(1.0 / values["D_inv_camera_inverse_condition"][0] - 7.29) > 1.0


def test_extreme_singular_values_match_a_full_svd():
    rng = np.random.default_rng(0)
    for shape in [(50, 6, 6), (50, 18, 6)]:
        J = rng.normal(size=shape) * rng.uniform(0.01, 3, size=(50, 1, 6))
        s = np.linalg.svd(J, compute_uv=False)
        s_min, s_max = sg.singular_values_extremes(J)
        np.testing.assert_allclose(s_min, s[:, -1], rtol=1e-7)
        np.testing.assert_allclose(s_max, s[:, 0], rtol=1e-10)


def test_camera_D_inv_moved_to_the_platform_centre_is_the_platform_jacobian(cfg):
    """Eq. (13) about C, shifted to E (and rotated), has the singular values of the rows [u, (B-E) x u]."""
    g, cam = cfg.geometry, cfg.camera
    R, p, _ = sg.pose_grid(default_box(g), 2)
    q, u_W, p_WB = inverse_kinematics_batch(g, R, p)
    u_C = cam.X_CW.rotate(u_W)
    D_cam = -np.concatenate([u_C, np.cross(np.broadcast_to(cam.X_CW.apply(g.p_WA), u_C.shape), u_C)], axis=-1)
    p_CE = cam.X_CW.apply(p)
    shifted = sg.shift_twist_reference(D_cam, -p_CE)
    from legvision.models.hexapod import inverse_jacobian_about

    D_E = inverse_jacobian_about(u_W, p_WB, p[:, None, :])
    np.testing.assert_allclose(np.linalg.svd(shifted, compute_uv=False), np.linalg.svd(D_E, compute_uv=False), rtol=1e-9)


def test_N_measure_is_the_stacked_interaction_matrix_at_convergence(cfg):
    g, cam = cfg.geometry, cfg.camera
    X = cfg.goal_pose()
    values, _, _ = scan_one(cfg, X)
    q, u_W, _ = inverse_kinematics_batch(g, X.R[None], X.p[None])
    u_C = cam.X_CW.rotate(u_W[0])
    N_T = stack_rows(interaction_matrices_N(interaction_matrices_M(u_C, cam.X_CW.apply(g.p_WA), q[0]), u_C))
    s = np.linalg.svd(N_T, compute_uv=False)
    assert values["N_camera_s_min"][0] == pytest.approx(s[-1], rel=1e-7)
    assert values["N_camera_inverse_condition"][0] == pytest.approx(s[-1] / s[0], rel=1e-7)


def test_scan_finds_the_yaw_singularity_with_the_stroke_lifted(cfg):
    """A 90 deg rotation about the vertical axis makes the six leg lines linearly dependent."""
    g = cfg.geometry
    X_sing = Pose(rotation_from_rpy(np.deg2rad([0.0, 0.0, 90.0])), [0.0, 0.0, 0.35])
    # Independent check of the built pose: rank of the six Plucker lines (u, P x u) from A_i and B_i.
    u, h_dir, h = plucker_from_point_direction(g.p_WA, X_sing.apply(g.p_EB) - g.p_WA)
    s = np.linalg.svd(np.concatenate([u, h[:, None] * h_dir], axis=1), compute_uv=False)
    assert s[-1] / s[0] < 1e-12
    # The scan over a yaw range that contains it, stroke limits ignored (it is out of stroke).
    box = WorkspaceBox([0, 0, 0.35, 0, 0, np.deg2rad(60)], [0, 0, 0.35, 0, 0, np.deg2rad(120)])
    R, p, axes = sg.pose_grid(box, 61)
    values, reachable, _ = sg.scan_measures(g, cfg.camera, R, p)
    assert not reachable.any()
    for m in ("D_inv_camera", "D_platform"):
        ic = values[f"{m}_inverse_condition"]
        assert ic.min() < 1e-7  # eigvalsh(J^T J) resolves 1/cond down to ~sqrt(eps)
        assert np.rad2deg(axes[5][np.argmin(ic)]) == pytest.approx(90.0)
        assert np.sort(ic)[1] > 1e-4  # only the singular pose itself (1 deg away: ~1e-3)
    det = sg.platform_jacobian_determinant(g, R, p)
    assert det[29] * det[31] < 0  # the determinant changes sign across the singular surface
    # and the home pose is far from singular
    assert scan_one(cfg, g.home_pose())[0]["D_platform_inverse_condition"][0] > 0.1


def test_summary_locates_the_minimum_and_counts_the_fraction(cfg):
    g = cfg.geometry
    box = WorkspaceBox([0, 0, 0.35, 0, 0, np.deg2rad(-20)], [0, 0, 0.35, 0, 0, np.deg2rad(20)])
    R, p, axes = sg.pose_grid(box, 41)
    values, reachable, _ = sg.scan_measures(g, cfg.camera, R, p)
    assert reachable.all()
    ic = values["D_platform_inverse_condition"]
    thr = float(np.median(ic))
    s = sg.summarize_scan(values, reachable, R, p, thr)["D_platform"]
    assert s["min_inverse_condition"] == ic.min()
    assert s["fraction_below_threshold"] == pytest.approx(np.mean(ic < thr))
    assert s["argmin_rpy_deg"][2] == pytest.approx(np.rad2deg(axes[5][np.argmin(ic)]))


def test_ambiguity_search_finds_parallel_legs_of_a_degenerate_robot():
    """With B_i = A_i (identical rings) and no rotation, all legs stay parallel to p: (I, p) and (I, 2p) agree."""
    a = np.deg2rad([0, 40, 120, 160, 240, 280])
    ring = 0.25 * np.stack([np.cos(a), np.sin(a), np.zeros(6)], axis=1)
    g = HexapodGeometry(ring, ring, 0.25, 0.5, 0.02)
    box = WorkspaceBox([0, 0, 0.26, 0, 0, 0], [0, 0, 0.49, 0, 0, 0])
    best, best_any, solves, returned = sg.direction_ambiguity_search(g, box, np.random.default_rng(0), 2, 3)
    assert best is not None and best.both_reachable
    assert best.direction_mismatch_rad < 1e-6 and best.distance_m > 0.01


def test_ambiguity_search_on_the_delta_lab_robot_finds_only_the_target(cfg):
    """Six leg directions fix the pose of this robot in its workspace (docs/stability.md): the least squares comes
    back to the target from some starts, and whatever else it stops at is no true ambiguity."""
    g = cfg.geometry
    best, best_any, solves, returned = sg.direction_ambiguity_search(g, default_box(g), np.random.default_rng(1), 1, 5)
    assert solves == 5 and returned >= 1  # a search that did not converge would never return to the target
    assert best is None or best.direction_mismatch_rad > 1e-4  # no reachable pose with the same six directions
    for c in (best, best_any):
        assert c is None or c.direction_mismatch_rad == pytest.approx(sg.leg_direction_mismatch(g, c.X_first, c.X_second))


@pytest.mark.parametrize(
    "args, message",
    [
        (["--resolution", "-3"], "--resolution must be a positive integer"),
        (["--resolution", "2", "--z", "1.0", "1.2"], "no pose of the workspace box is within the stroke"),
        (["--x", "0.1", "-0.1"], "lower bound exceeds its upper bound"),
        (["--threshold", "nan"], "--threshold must lie in (0, 1)"),
    ],
)
def test_cli_bad_input_one_line_exit_2(tmp_path, capsys, args, message):
    assert_one_line_error("singularity", args, message, tmp_path, capsys)


def test_cli_small_run_writes_json_and_figures(tmp_path, capsys):
    out = tmp_path / "o"
    code, stdout, _ = run(["singularity", "--resolution", "4", "--slice-resolution", "12", "--ambiguity-targets", "1",
                           "--ambiguity-starts", "2", "--json", "--out", str(out)], capsys)
    assert code == 0
    data = json.loads((out / "singularity.json").read_text())
    assert json.loads(stdout) == data
    assert data["poses_scanned"] == 4**6
    assert 0 < data["reachable_fraction"] < 1
    for key in ("min_inverse_condition_D_inv", "min_inverse_condition_N", "poses_per_second"):
        assert data[key] > 0
    for f in data["figures"]:
        assert (out / f).stat().st_size > 1000


def test_three_leg_servo_has_N_singularities_inside_the_stroke(cfg):
    """With legs (0, 2, 4) N^T loses rank in the reachable workspace: a twist keeps those three directions."""
    g, cam = cfg.geometry, cfg.camera
    box = WorkspaceBox([-0.3, -0.3, 0.18, -1.0, -1.0, -1.0], [0.3, 0.3, 0.58, 1.0, 1.0, 1.0])
    R, p, _ = sg.pose_grid(box, 7)
    values, reachable, _ = sg.scan_measures(g, cam, R, p, measures=("N_camera",), legs=(0, 2, 4))
    ic = np.where(reachable, values["N_camera_inverse_condition"], np.inf)
    k = int(np.argmin(ic))
    assert ic[k] < 2e-2
    # Refine the grid minimum locally (Nelder-Mead on rpy and position, stroke as a penalty).
    from scipy.optimize import minimize

    def measure(x, legs=(0, 2, 4)):
        v, ok, _ = sg.scan_measures(g, cam, rotation_from_rpy(x[3:])[None], x[None, :3], measures=("N_camera",), legs=legs)
        return v["N_camera_inverse_condition"][0] + (0.0 if ok[0] else 1.0)

    x0 = np.concatenate([p[k], [np.arctan2(R[k][2, 1], R[k][2, 2]), -np.arcsin(R[k][2, 0]), np.arctan2(R[k][1, 0], R[k][0, 0])]])
    assert measure(x0) == pytest.approx(ic[k])
    x = minimize(measure, x0, method="Nelder-Mead", options={"xatol": 1e-9, "fatol": 1e-12, "maxiter": 3000}).x
    assert measure(x) < 1e-4
    assert measure(x, legs=range(6)) > 0.01  # six legs: far from singular there
    # Independent check: the platform twist along N^T's null vector changes legs 0, 2, 4 directions
    # only to second order, the other legs to first order.
    X = Pose(rotation_from_rpy(x[3:]), x[:3])
    q, u_W, _ = inverse_kinematics_batch(g, X.R[None], X.p[None])
    u_C = cam.X_CW.rotate(u_W[0])
    N_T = stack_rows(interaction_matrices_N(interaction_matrices_M(u_C, cam.X_CW.apply(g.p_WA), q[0]), u_C)[[0, 2, 4]])
    tau = np.linalg.svd(N_T)[2][-1]  # camera twist about the optical centre in C; platform moves with -tau
    w_C, v_C = -tau[3:], -tau[:3]
    from legvision.models.so3 import rotation_from_rotvec

    def directions(dt):
        dR = rotation_from_rotvec(w_C * dt)
        X_CE = cam.X_CW @ X
        moved = cam.X_WC @ Pose(dR @ X_CE.R, dR @ X_CE.p + v_C * dt)
        return inverse_kinematics_batch(g, moved.R[None], moved.p[None])[1][0]

    change = np.linalg.norm(directions(1e-4) - directions(0.0), axis=1)
    assert np.all(change[[0, 2, 4]] < 0.1 * change[[1, 3, 5]].min())


@pytest.mark.parametrize("legs", [range(6), [0, 2, 5]])
def test_scan_gram_matrices_are_those_of_eq_13_and_29(cfg, legs):
    """The scan's shortcuts (eq. 2 as one affine map, two rows per leg for N^T) against the matrices themselves."""
    from legvision.analysis.stability import stacked_N_T
    from legvision.models.vision_kinematics import inverse_differential_kinematics

    g, cam = cfg.geometry, cfg.camera
    rng = np.random.default_rng(4)
    R = rotation_from_rpy(rng.uniform(-0.3, 0.3, size=(20, 3)))
    p = g.home_pose().p + rng.uniform(-0.05, 0.05, size=(20, 3))
    q, u_W, _ = inverse_kinematics_batch(g, R, p)
    u_C = cam.X_CW.rotate(u_W)
    q_fast, u_fast = sg.camera_leg_directions(sg.camera_leg_map(g, cam), R, p)
    np.testing.assert_allclose(q_fast, q, rtol=1e-13)
    np.testing.assert_allclose(u_fast, u_C, atol=1e-13)
    p_CA = cam.X_CW.apply(g.p_WA)
    D = inverse_differential_kinematics(u_C, np.broadcast_to(p_CA, u_C.shape))
    np.testing.assert_allclose(sg.d_inv_gram(u_C, p_CA), np.swapaxes(D, 1, 2) @ D, rtol=1e-12, atol=1e-12)
    N_T = stacked_N_T(u_C, np.broadcast_to(p_CA, u_C.shape), q, u_C, legs)
    want = np.swapaxes(N_T, 1, 2) @ N_T
    np.testing.assert_allclose(sg.n_gram_at_convergence(u_C, p_CA, q, legs), want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


def test_scan_reports_the_time_spent_per_measure_within_the_wall_time_of_the_call(cfg):
    import time

    X = cfg.geometry.home_pose()
    n = 200
    R, p = np.broadcast_to(X.R, (n, 3, 3)), X.p + np.linspace(-0.02, 0.02, n)[:, None] * [1.0, 0.0, 1.0]
    start = time.perf_counter()
    _, _, seconds = sg.scan_measures(cfg.geometry, cfg.camera, R, p, chunk=50)  # four chunks
    wall = time.perf_counter() - start
    assert set(seconds) == set(sg.MEASURES)
    assert all(s >= 0.0 for s in seconds.values())
    assert sum(seconds.values()) <= wall
