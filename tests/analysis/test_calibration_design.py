"""Designed calibration experiments (analysis/calibration_design.py): per-configuration information, optimizers, CLI."""
import json

import numpy as np
import pytest

from legvision.analysis import calibration_design as cd
from legvision.analysis.calibration import crlb_linear
from legvision.cli.main import main


@pytest.fixture(scope="module")
def extremal(cfg):
    problem = cd.candidate_problem(cfg.geometry, cfg.camera, "extremal")
    return problem, cd.configuration_information(problem)


def test_information_sums_to_the_crlb_of_any_subset(extremal, rng):
    """Additivity over configurations: inv(sum_k I_k) is crlb_linear of the subset (at the design amplitude)."""
    problem, info = extremal
    for count in (3, 11, 40):
        rows = np.sort(rng.choice(problem.n, count, replace=False))
        predicted = np.linalg.inv(info[rows].sum(axis=0))
        direct = crlb_linear(problem.subset(rows), 1e-3)
        assert np.allclose(predicted, direct, rtol=1e-6, atol=0)


def _random_information(rng, n, strong=()):
    G = rng.normal(size=(n, 6, 3, 3))
    info = np.einsum("nlij,nlkj->nlik", G, G)
    for k in strong:
        info[k] *= 10.0
    return info


@pytest.mark.parametrize("criterion", ["a-optimal", "d-optimal"])
def test_optimal_design_picks_the_informative_configurations(rng, criterion):
    info = _random_information(rng, 20, strong=(3, 7, 11, 15))
    assert sorted(cd.optimal_design(info, 4, criterion)) == [3, 7, 11, 15]


@pytest.mark.parametrize("criterion", ["a-optimal", "d-optimal"])
def test_exchange_ends_where_no_single_swap_improves(rng, criterion):
    info = _random_information(rng, 15)
    chosen = cd.optimal_design(info, 5, criterion)
    assert len(set(chosen)) == 5
    best = cd.criterion_value(info[chosen].sum(axis=0), criterion)
    for slot in range(5):
        for k in set(range(15)) - set(chosen):
            trial = chosen[:slot] + [k] + chosen[slot + 1:]
            assert cd.criterion_value(info[trial].sum(axis=0), criterion) >= best - 1e-9 * abs(best)


def test_heuristic_starts_from_the_widest_pair_and_adds_distinct_configurations(extremal):
    problem, _ = extremal
    chosen = cd.largest_angle_design(problem, 10)
    assert len(set(chosen)) == 10
    u = cd.leg_directions(problem)
    summed = np.arccos(np.clip(np.einsum("kid,lid->kli", u, u), -1, 1)).sum(axis=-1)
    assert summed[chosen[0], chosen[1]] == pytest.approx(summed.max())


def test_design_crlb_matches_simulation(extremal):
    """The design's predicted RMS (CRLB) is within 20 % of the RMS of 100 simulated linear calibrations."""
    problem, info = extremal
    design = cd.choose_configurations(problem, "a-optimal", 16, info=info)
    sub = cd.design_subset(problem, design)
    sim = cd.simulate_linear(sub, 0.05, 100, seed=0)
    assert sim["rms_point_error_mm"] == pytest.approx(cd.predicted_rms_mm(sub, 0.05), rel=0.2)


def test_grid_candidates_contain_the_extremal_ones(cfg):
    grid = cd.candidate_problem(cfg.geometry, cfg.camera, "grid")
    assert grid.n == 729 and set(cd.candidate_problem(cfg.geometry, cfg.camera).labels) <= set(grid.labels)


def test_calibrate_design_json(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["calibrate", "--design", "a-optimal", "--configurations", "8", "--noise-deg", "0.05", "--reps", "20",
            "--json", "--quiet", "--workers", "1", "--out", str(out)]
    assert main(argv) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["configurations_used"] == 8 and s["design"]["criterion"] == "a-optimal"
    assert len(set(s["design"]["chosen_in_order"])) == 8
    assert json.loads((out / "summary.json").read_text())["design"] == s["design"]


@pytest.mark.parametrize("argv, message", [
    (["--design", "e-optimal", "--configurations", "16"], "unknown design criterion 'e-optimal'"),
    (["--design", "a-optimal", "--configurations", "65"], "more than the 64 candidate configurations"),
    (["--design", "a-optimal", "--configurations", "1"], "identifiability minimum of eq. (39)"),
    (["--configurations", "16"], "--design and --configurations go together"),
    (["--design", "a-optimal", "--configurations", "16", "--camera", "rendered"], "not with --camera rendered"),
])
def test_bad_design_is_one_line_exit_2(tmp_path, capsys, argv, message):
    out = tmp_path / "run"
    assert main(["calibrate", *argv, "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not out.exists()
