"""`legvision simulate --camera rendered` writes annotated camera frames and a GIF beside its usual outputs."""
import json

import numpy as np
import pytest

from legvision.cli.main import main


def test_rendered_simulation_writes_annotated_frames_and_gif(tmp_path, capsys):
    pytest.importorskip("pydrake")
    from PIL import Image

    out = tmp_path / "sim"
    assert main(["simulate", "--camera", "rendered", "--duration", "0.3", "--no-html", "--out", str(out)]) == 0
    capsys.readouterr()
    s = json.loads((out / "summary.json").read_text())
    assert s["camera"] == "rendered" and s["camera_rate_hz"] == 15.0
    frames = sorted(out.glob("camera_frame_*.png"))
    assert 2 <= len(frames) <= 4
    img = np.asarray(Image.open(frames[0]).convert("RGB")).astype(int)
    # Tracked edges are drawn in pure-ish green (analysis.render_media.GREEN) over a grey scene.
    green = (img[..., 1] > 180) & (img[..., 0] < 90) & (img[..., 2] < 90)
    assert green.sum() > 500
    gif = Image.open(out / "camera_servo.gif")
    assert gif.n_frames == len(np.load(out / "signals.npz")["times"])


def test_no_media_skips_the_frames(tmp_path, capsys):
    pytest.importorskip("pydrake")
    out = tmp_path / "sim"
    assert main(["simulate", "--camera", "rendered", "--duration", "0.1", "--no-html", "--no-media", "--out", str(out)]) == 0
    capsys.readouterr()
    assert (out / "summary.json").exists() and not list(out.glob("camera_*"))
