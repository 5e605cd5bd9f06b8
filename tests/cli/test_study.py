"""`legvision study`: each study on a tiny grid, resume, bad input."""
import json

import numpy as np
import pytest

from legvision.analysis import studies
from legvision.cli.main import main
from legvision.models.config import load_config
from tests.cli.helpers import assert_one_line_error


def test_tails_on_a_tiny_grid_writes_rows_and_resumes(tmp_path, capsys):
    argv = ["study", "tails", "--gains-times-period", "0.1", "--noise-deg", "0,0.05", "--reps", "2",
            "--set", "scenario.duration=5", "--json", "--quiet", "--out", str(tmp_path)]
    assert main(argv) == 0
    result = json.loads(capsys.readouterr().out)
    assert [(r["gain_times_period"], r["noise_deg"]) for r in result["rows"]] == [(0.1, 0.0), (0.1, 0.05)]
    noise_free, noisy = result["rows"]
    # Without noise the calibration is exact and the loop converges: after the speed-limited start (0.08 m/s, about
    # 1.5 s here), e_(k+1) = (1 - lambda T) e_k leaves (0.9)^100 ~ 3e-5 of the error by the tail's start at 3.5 s.
    assert noise_free["calibration_max_component_error_mm_median"] < 1e-9
    assert noise_free["tail_max_position_mm"] < 0.01
    assert noise_free["tail_max_orientation_deg"] < 1e-3
    assert noisy["tail_median_orientation_deg"] > 10 * noise_free["tail_median_orientation_deg"]
    assert noisy["tail_median_position_mm"] > 10 * noise_free["tail_median_position_mm"]
    assert {"tails.json", "tails.md", "tails.png", "cells"} <= {p.name for p in tmp_path.iterdir()}
    # A rerun takes the saved cells (resume) and gives the same rows.
    stamp = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "cells").iterdir()}
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)["rows"] == result["rows"]
    assert {p.name: p.stat().st_mtime_ns for p in (tmp_path / "cells").iterdir()} == stamp


def test_another_study_in_a_study_folder_is_refused_unless_replaced(tmp_path, capsys):
    """A study's folder holds one study: another one is refused in one line naming the first (its tables
    would sit beside the other's cells), and --replace clears it first."""
    out = tmp_path / "o"
    assert main(["study", "pixel-claim", "--quiet", "--out", str(out)]) == 0
    capsys.readouterr()
    argv = ["study", "tails", "--gains-times-period", "0.1", "--noise-deg", "0", "--reps", "1",
            "--set", "scenario.duration=1", "--quiet", "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "holds the results of another run (legvision study pixel-claim" in err and len(err.strip().splitlines()) == 1
    assert main([*argv, "--replace"]) == 0
    assert not (out / "pixel-claim.json").exists() and (out / "tails.json").exists()


def test_tail_errors_from_lengths_is_the_forward_kinematics_of_the_goal_lengths():
    """At the goal's own leg lengths the tail error is zero; a known offset of the goal (a translation, a rotation)
    shows up in full."""
    from legvision.analysis.batched_loop import BatchedLoopResult
    from legvision.models.hexapod import inverse_kinematics

    cfg = load_config()
    goal = cfg.goal_pose()
    q, _ = inverse_kinematics(cfg.geometry, goal)
    n = 10
    lengths = np.repeat(q[None, None], n, axis=1).repeat(2, axis=0)
    shifted = np.array([0.0, 0.0, 0.002])
    result = BatchedLoopResult(np.arange(n) * 0.02, np.zeros((2, n)), lengths, np.stack([goal.R] * 2),
                               np.stack([goal.p] * 2), np.stack([goal.R] * 2), np.stack([goal.p, goal.p + shifted]),
                               np.zeros(2, int), 0.0)
    median, maximum = studies.tail_errors_from_lengths(cfg, result)
    np.testing.assert_allclose(median, [0.0, 0.002], atol=1e-9)
    np.testing.assert_allclose(maximum, [0.0, 0.002], atol=1e-9)
    # The goal turned by 0.3 deg about an axis through the platform centre: the platform (at the old goal's lengths)
    # is 0.3 deg off in orientation and not at all in position.
    from legvision.models.so3 import rotation_from_rotvec

    turned = rotation_from_rotvec(np.deg2rad(0.3) * np.array([0.6, 0.0, 0.8])) @ goal.R
    result.goal_R_WE = np.stack([goal.R, turned])
    result.goal_p_WE = np.stack([goal.p, goal.p])
    tails = studies.tail_pose_errors(cfg, result)
    np.testing.assert_allclose(tails["orientation_median_deg"], [0.0, 0.3], atol=1e-6)
    np.testing.assert_allclose(tails["orientation_max_deg"], [0.0, 0.3], atol=1e-6)
    np.testing.assert_allclose(tails["position_max_m"], [0.0, 0.0], atol=1e-9)


def test_pixel_claim_scales_with_the_amplitude():
    cfg = load_config()
    a = studies.pixel_claim(cfg, 0.05, draws=400)
    b = studies.pixel_claim(cfg, 0.10, draws=400)
    # A rotation of h^e by delta moves the image line by about f delta at the image centre: 0.05 deg -> 0.9 px at most.
    assert 0.5 < a["end_shift_px_max"] < 1.5
    assert b["end_shift_px_mean"] == pytest.approx(2 * a["end_shift_px_mean"], rel=0.15)


@pytest.mark.parametrize("args, message", [
    (["nonsense"], "unknown study 'nonsense'"),
    (["tails", "--gains-times-period", ""], "the sweep is empty"),
    (["tails", "--gains-times-period", "2.5"], "lambda T must lie in (0, 2)"),
    (["tails", "--noise-deg", "-0.1"], "noise levels must be non-negative"),
    (["tails", "--reps", "0"], "--reps must be at least 1"),
    (["geometry", "--radii", ""], "the sweep is empty"),
    (["error-sources", "--sources", ""], "the sweep is empty"),
    (["error-sources", "--sources", "wind"], "unknown error source"),
    (["error-sources", "--noise-deg", "0.01,0.05"], "takes one value"),
    (["geometry", "--distances", "-1"], "camera distances must be positive"),
    (["geometry", "--gains-times-period", "0.1,0.2"], "takes one value"),
    (["tails", "--dask-scheduler", "tcp://127.0.0.1:1", "--dask-timeout", "0.5"], "Dask scheduler"),
])
def test_bad_input_one_line_exit_2(tmp_path, capsys, args, message):
    assert_one_line_error("study", args, message, tmp_path, capsys)


def test_geometry_on_a_tiny_grid_and_an_unusable_setting(tmp_path, capsys):
    """Two distances, one radius, one noise; a camera 0.5 m from its target does not see the legs: a row with its
    error, not a crash."""
    argv = ["study", "geometry", "--distances", "0.5,1", "--radii", "0.02", "--noise-deg", "0.05", "--reps", "2",
            "--set", "scenario.duration=4", "--json", "--quiet", "--out", str(tmp_path)]
    assert main(argv) == 0
    result = json.loads(capsys.readouterr().out)
    near, default = result["rows"]
    assert "not in two with distinct directions" in near["error"] or "visible" in near["error"]
    assert default["calibration_max_component_error_mm_median"] > 0 and default["tail_median_position_mm"] > 0
    assert 0.01 < default["radius_over_h"] < 0.05
    assert {"geometry.json", "geometry.md", "geometry.png", "cells"} <= {p.name for p in tmp_path.iterdir()}


def test_geometry_calibration_error_scales_as_h_over_R():
    """Eq. (39) with the same noise draws: the edges' angle is sin theta = R/h, and the calibration error of the
    A_i grows as 1/sin theta; doubling the leg radius halves it, zero noise leaves none."""
    from legvision.analysis import study_geometry as sg

    cfg = load_config()
    errors = [np.median(studies.calibrate_linear_batch(sg.camera_at_distance(cfg, 1.0, r), 0.05, 6, 0)[1])
              for r in (0.01, 0.02)]
    assert errors[1] / errors[0] == pytest.approx(0.5, rel=0.1)
    exact = studies.calibrate_linear_batch(sg.camera_at_distance(cfg, 1.0, 0.02), 0.0, 1, 0)[1]
    assert exact.max() < 1e-9
    moved = sg.camera_at_distance(cfg, 2.0, 0.02)
    assert np.linalg.norm(np.subtract(moved.camera_settings.position, moved.camera_settings.target)) == pytest.approx(2.0)
    assert sg.mean_axis_distance(moved) > 1.8 * sg.mean_axis_distance(sg.camera_at_distance(cfg, 1.0, 0.02))


def test_study_cells_on_a_dask_cluster_equal_the_in_process_cells(tmp_path):
    """The tails cells computed on a (threaded, local) Dask cluster are the in-process cells, saved as they complete."""
    from distributed import LocalCluster

    from legvision.analysis.study_runner import StudyCell, run_cells

    cfg = load_config().with_overrides(["scenario.duration=3"])
    cells = [StudyCell(c.key, c.key, studies.tails_cell, (cfg, c, 2, 0))
             for c in (studies.TailsCell(0.1, 0.05), studies.TailsCell(0.2, 0.05))]
    local = run_cells("tails", cells, tmp_path / "local", {"s": 1}, progress=False)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp", dashboard_address=None) as cluster:
        remote = run_cells("tails", cells, tmp_path / "dask", {"s": 1}, progress=False, dask_scheduler=cluster.scheduler_address)
    drop = lambda row: {k: v for k, v in row.items() if k != "loop_wall_time_s"}
    assert [drop(r) for r in remote] == [drop(r) for r in local]
    assert sorted(p.name for p in (tmp_path / "dask").iterdir()) == sorted(f"{c.key}.json" for c in cells)


def test_error_sources_on_a_tiny_grid(tmp_path, capsys):
    argv = ["study", "error-sources", "--quick", "--sources", "camera-translation", "--reps", "2",
            "--set", "scenario.duration=3", "--json", "--quiet", "--out", str(tmp_path)]
    assert main(argv) == 0
    result = json.loads(capsys.readouterr().out)
    assert [r["magnitude"] for r in result["rows"]] == [0.0, 5.0, 20.0, 50.0]
    assert all(r["predicted"]["margin_34"] > 0.99 for r in result["rows"])
    assert {"error-sources.json", "error-sources.md", "error-sources.png", "cells"} <= {p.name for p in tmp_path.iterdir()}
