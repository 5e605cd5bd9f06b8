"""Campaigns: per-repetition determinism, resume, local pool and dask.distributed, CLI errors."""
import json

import numpy as np
import pytest

from legvision.analysis import calibration as cal
from legvision.analysis.campaign import rep_path, run_campaign, run_repetition
from legvision.cli.main import main
from legvision.models.errors import ConfigError


@pytest.fixture(scope="module")
def problem(cfg):
    return cal.extremal_configurations(cfg.geometry, cfg.camera)


def _p(result):
    return np.array([r["p_CA"] for r in result.repetitions])


def test_summary_statistics_follow_their_definitions(problem):
    res = run_campaign(problem, "linear", 0.05, 12, seed=4, progress=False)
    s = res.summary
    err = _p(res) - problem.p_CA_true
    assert s["median_point_error_mm"] == pytest.approx(1e3 * np.median(np.linalg.norm(err, axis=-1)))
    assert s["median_max_component_error_mm"] == pytest.approx(1e3 * np.median(np.abs(err).max(axis=(1, 2))))
    assert s["worst_component_error_mm"] == pytest.approx(1e3 * np.abs(err).max())
    assert s["configurations_used"] == 64 and s["reps"] == 12
    assert s["crlb_rms_point_error_mm"] > 0


def test_repetitions_do_not_depend_on_the_campaign_size(problem):
    a = run_campaign(problem, "linear", 0.05, 3, seed=1, progress=False)
    b = run_campaign(problem, "linear", 0.05, 5, seed=1, progress=False)
    assert np.array_equal(_p(a), _p(b)[:3])
    assert not np.array_equal(_p(b)[3], _p(b)[4])


def test_interrupted_campaign_resumes_with_identical_results(problem, tmp_path):
    full = run_campaign(problem, "linear", 0.05, 6, seed=2, out_dir=tmp_path / "a", progress=False)
    run_campaign(problem, "linear", 0.05, 4, seed=2, out_dir=tmp_path / "b", progress=False)
    rep_path(tmp_path / "b", 1).unlink()  # as if killed before repetition 1 was written
    resumed = run_campaign(problem, "linear", 0.05, 6, seed=2, out_dir=tmp_path / "b", progress=False)
    assert resumed.summary["repetitions_resumed"] == 3
    assert np.array_equal(_p(full), _p(resumed))
    assert json.loads((tmp_path / "b" / "summary.json").read_text())["reps"] == 6


def test_resume_refuses_corrupt_files_and_other_settings(problem, tmp_path):
    run_campaign(problem, "linear", 0.05, 2, seed=2, out_dir=tmp_path, progress=False)
    with pytest.raises(ConfigError, match="other settings"):
        run_campaign(problem, "linear", 0.1, 2, seed=2, out_dir=tmp_path, progress=False)
    rep_path(tmp_path, 1).write_text('{"rep": 1, "p_CA": [1, 2')
    with pytest.raises(ConfigError, match="corrupt resume file"):
        run_campaign(problem, "linear", 0.05, 2, seed=2, out_dir=tmp_path, progress=False)


def test_local_process_pool_gives_the_in_process_results(problem):
    pool = run_campaign(problem, "refined", 0.05, 2, seed=5, workers=2, progress=False)
    assert pool.summary["backend"].startswith("process pool")
    for r in range(2):
        single = run_repetition(problem, "refined", np.deg2rad(0.05), 5, r)
        assert np.array_equal(single["p_CA"], pool.repetitions[r]["p_CA"])


def test_dask_cluster_gives_the_local_results(problem, tmp_path):
    from distributed import LocalCluster

    local = run_campaign(problem, "linear", 0.05, 8, seed=3, progress=False)
    with LocalCluster(processes=False, n_workers=1, threads_per_worker=2, dashboard_address=None) as cluster:
        remote = run_campaign(problem, "linear", 0.05, 8, seed=3, out_dir=tmp_path,
                              dask_scheduler=cluster.scheduler_address, progress=False)
    assert remote.summary["backend"].startswith("dask")
    assert np.array_equal(_p(local), _p(remote))
    assert len(list((tmp_path / "reps").glob("rep_*.json"))) == 8


def _cli_error(capsys, args):
    assert main(["calibrate", "--quiet", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("legvision calibrate: error:")
    return err[0]


@pytest.mark.parametrize("args, words", [
    (["--noise-deg", "-0.1"], "non-negative"),
    (["--reps", "0"], "at least 1"),
    (["--dask-scheduler", "tcp://127.0.0.1:9", "--dask-timeout", "0.5"], "Dask scheduler"),
])
def test_cli_bad_input_is_one_line_and_writes_nothing(capsys, tmp_path, args, words):
    out = tmp_path / "out"
    assert words in _cli_error(capsys, ["--out", str(out), *args])
    assert not out.exists()


def test_cli_corrupt_resume_file_leaves_no_partial_file(capsys, tmp_path):
    assert main(["calibrate", "--quiet", "--reps", "2", "--noise-deg", "0.05", "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    (tmp_path / "summary.json").unlink()
    rep_path(tmp_path, 0).write_text("not json")
    assert "corrupt resume file" in _cli_error(capsys, ["--reps", "2", "--noise-deg", "0.05", "--out", str(tmp_path)])
    assert not (tmp_path / "summary.json").exists()
    assert not list(tmp_path.rglob("*.tmp"))


def test_cli_json_summary_and_calibration_file(capsys, tmp_path):
    from legvision.models.calibration_file import load_calibration

    assert main(["calibrate", "--quiet", "--json", "--reps", "3", "--noise-deg", "0.05", "--seed", "9",
                 "--out", str(tmp_path)]) == 0
    s = json.loads(capsys.readouterr().out)
    for key in ("method", "noise_deg", "reps", "configurations_used", "median_point_error_mm",
                "median_max_component_error_mm", "worst_component_error_mm", "crlb_rms_point_error_mm", "wall_time_s"):
        assert key in s
    c = load_calibration(tmp_path / "calibration.json")
    rep0 = json.loads(rep_path(tmp_path, 0).read_text())
    np.testing.assert_array_equal(c["p_CA"], np.array(rep0["p_CA"]))
    assert c["method"] == "linear" and c["seed"] == 9 and c["noise_deg"] == 0.05
