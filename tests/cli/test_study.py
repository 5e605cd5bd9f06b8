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
    assert noisy["tail_median_position_mm"] > 10 * noise_free["tail_median_position_mm"]
    assert {"tails.json", "tails.md", "tails.png", "cells"} <= {p.name for p in tmp_path.iterdir()}
    # A rerun takes the saved cells (resume) and gives the same rows.
    stamp = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "cells").iterdir()}
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)["rows"] == result["rows"]
    assert {p.name: p.stat().st_mtime_ns for p in (tmp_path / "cells").iterdir()} == stamp


def test_tail_errors_from_lengths_is_the_forward_kinematics_of_the_goal_lengths():
    """At the goal's own leg lengths the tail error is zero; a known offset of the goal shows up in full."""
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
])
def test_bad_input_one_line_exit_2(tmp_path, capsys, args, message):
    assert_one_line_error("study", args, message, tmp_path, capsys)
