"""Image-noise analysis: the matching amplitude inverts the Section VI-A model; the CLI writes its outputs."""
import json

import numpy as np
import pytest

from legvision.analysis import image_noise as imn
from legvision.cli.main import main


def test_matching_amplitude_recovers_the_model_amplitude(cfg, rng):
    poses = imn.random_reachable_poses(cfg, rng, 5)
    assert len(poses) == 5
    for amplitude_deg in (0.02, 0.1):
        errors = imn.model_angle_errors(cfg, poses * 200, np.deg2rad(amplitude_deg), rng)
        m = imn.matching_amplitude(cfg, poses, errors, rng)
        assert m["matching_noise_deg_mean"] == pytest.approx(amplitude_deg, rel=0.03)
        assert m["matching_noise_deg_rms"] == pytest.approx(amplitude_deg, rel=0.03)
    # Small-angle theory: angle uniform on [0, a] about an axis uniform on the sphere.
    assert m["model_mean_over_amplitude"] == pytest.approx(np.pi / 8, rel=0.03)
    assert m["model_rms_over_amplitude"] == pytest.approx(np.sqrt(2) / 3, rel=0.03)


def test_random_poses_are_reachable_and_seen(cfg, rng):
    from legvision.models.camera import observe_legs
    from legvision.models.hexapod import leg_lengths, within_stroke

    for X in imn.random_reachable_poses(cfg, rng, 4):
        assert within_stroke(cfg.geometry, leg_lengths(cfg.geometry, X))
        assert observe_legs(cfg.geometry, cfg.camera, X).visible.all()


def test_bad_arguments_exit_2_without_output(tmp_path, capsys):
    assert main(["image-noise", "--frames", "0", "--out", str(tmp_path / "o")]) == 2
    assert "--frames" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_cli_small_run_writes_summary_figure_and_frames(tmp_path, capsys):
    pytest.importorskip("pydrake")
    out = tmp_path / "noise"
    assert main(["image-noise", "--frames", "2", "--no-calibration", "--annotated", "1", "--out", str(out), "--seed", "3"]) == 0
    s = json.loads((out / "image_noise.json").read_text())
    assert s["frames"] == 2 and s["seed"] == 3
    assert s["angle_error_deg_fully_visible"]["mean"] < 0.012  # measured 0.0056 deg on these two frames; 2x margin
    assert s["matching"]["matching_noise_deg_mean"] > 0
    assert (out / "image_noise.png").stat().st_size > 0
    assert len(list(out.glob("annotated_*.png"))) == 1
    assert "--noise-deg" in capsys.readouterr().out
