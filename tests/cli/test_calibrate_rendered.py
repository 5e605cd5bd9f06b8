"""`legvision calibrate --camera rendered`: eq. (39) from tracked image edges, one deterministic repetition."""
import json

import numpy as np
import pytest

from legvision.analysis import calibration as cal
from legvision.analysis.rendered_calibration import estimate_from_tracked
from legvision.cli.main import main
from legvision.models.calibration_file import load_calibration
from legvision.models.errors import CalibrationError


@pytest.fixture(scope="module")
def problem(cfg):
    return cal.extremal_configurations(cfg.geometry, cfg.camera)


def test_lost_legs_are_left_out_of_their_least_squares(problem, cfg, rng):
    edges = cal.kinematic_edges(problem, np.deg2rad(0.05), rng)
    tracked = rng.uniform(size=(problem.n, 6)) > 0.3
    lost = np.where(tracked[..., None, None], edges, 0.0)
    est, _ = estimate_from_tracked(lost, tracked, problem.q, "linear", cfg.geometry.leg_radius, 0.0)
    for i in range(6):  # each leg: eq. (39) on exactly its tracked configurations
        ref = cal.estimate_linear(edges[tracked[:, i]][:, [i] * 6], cfg.geometry.leg_radius)
        assert np.allclose(est.p_CA[i], ref.p_CA[0], atol=1e-12)
        assert np.allclose(est.p_CA_cov[i], ref.p_CA_cov[0], rtol=1e-9, atol=1e-18)


def test_exact_edges_give_exact_points_for_both_methods(problem, cfg):
    tracked = np.ones((problem.n, 6), bool)
    tracked[::3, 2] = False  # a leg lost in a third of the configurations: the refined bundle drops them
    edges = np.where(tracked[..., None, None], problem.exact_edges, 0.0)
    lin, _ = estimate_from_tracked(edges, tracked, problem.q, "linear", cfg.geometry.leg_radius, 0.0)
    assert np.allclose(lin.p_CA, problem.p_CA_true, atol=1e-9)
    ref, used = estimate_from_tracked(edges, tracked, problem.q, "refined", cfg.geometry.leg_radius, np.deg2rad(0.03))
    assert len(used) == tracked.all(1).sum() and not np.any(np.isin(np.arange(0, problem.n, 3), used))
    assert np.allclose(ref.p_CA, problem.p_CA_true, atol=1e-7)


def test_a_leg_tracked_too_rarely_is_an_error_not_a_guess(problem, cfg):
    tracked = np.ones((problem.n, 6), bool)
    tracked[1:, 4] = False
    edges = np.where(tracked[..., None, None], problem.exact_edges, 0.0)
    with pytest.raises(CalibrationError, match="leg 4"):
        estimate_from_tracked(edges, tracked, problem.q, "linear", cfg.geometry.leg_radius, 0.0)


def test_bad_input_exits_2_without_output(tmp_path, capsys):
    for extra, message in ((["--path", "diagram"], "--path diagram"), (["--reps", "0"], "--reps"),
                           (["--noise-deg", "-1"], "--noise-deg")):
        out = tmp_path / "o"
        assert main(["calibrate", "--camera", "rendered", "--out", str(out), *extra]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1
        assert not out.exists()


def test_rendered_calibration_writes_the_geometric_outputs_and_frames(tmp_path, capsys, cfg, problem):
    pytest.importorskip("pydrake")
    out = tmp_path / "cal"
    assert main(["calibrate", "--camera", "rendered", "--reps", "3", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "one repetition" in captured.err and "geometric camera at 0.03 deg, 3 repetitions" in captured.out
    s = json.loads((out / "summary.json").read_text())
    assert s["camera"] == "rendered" and s["reps"] == 1 and s["geometric_at_matched_noise"]["reps"] == 3
    p_CA = load_calibration(out / "calibration.json")["p_CA"]
    err_mm = 1e3 * np.linalg.norm(p_CA - problem.p_CA_true, axis=1)
    assert np.allclose(err_mm, s["point_error_mm"])
    assert err_mm.max() < 1.5  # measured 0.73 mm (docs/image_loop.md); 2x margin
    rep = json.loads((out / "reps" / "rep_000000.json").read_text())
    assert np.array(rep["tracked"]).sum(0).tolist() == s["configurations_tracked_per_leg"]
    assert min(s["configurations_tracked_per_leg"]) >= 32
    assert len(list(out.glob("calibration_frame_*.png"))) >= 4
    assert (out / "calibration_configurations.gif").stat().st_size > 0
    # A geometric campaign refuses the rendered folder (other settings) instead of mixing results.
    assert main(["calibrate", "--out", str(out)]) == 2
    assert "other settings" in capsys.readouterr().err


def test_a_failed_rendered_calibration_leaves_no_folder(tmp_path, capsys, monkeypatch):
    pytest.importorskip("pydrake")
    from legvision.analysis import rendered_calibration

    def too_few(*args, **kwargs):
        raise CalibrationError("eq. (39) is singular for leg 3: tracked in 1 configuration(s) only")

    monkeypatch.setattr(rendered_calibration, "estimate_from_tracked", too_few)
    out = tmp_path / "cal"
    assert main(["calibrate", "--camera", "rendered", "--quiet", "--out", str(out)]) == 2
    assert "leg 3" in capsys.readouterr().err
    assert not out.exists()
