"""The Meshcat recording `legvision simulate` saves shows the robot: opened in headless Chromium (WebGL on
SwiftShader), its screenshot holds the platform's orange (diagrams.plant.PLATFORM_COLOUR), which an empty
Meshcat page of the same size does not. .ci/run installs Debian's chromium when it is missing."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tests.cli.test_robustness_runs import legvision

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = ["--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--disable-gpu",
         "--disable-background-networking", "--no-first-run", "--window-size=800,600", "--virtual-time-budget=8000"]


def screenshot(html: Path, png: Path) -> np.ndarray:
    import matplotlib.image

    proc = subprocess.run([CHROMIUM, *FLAGS, f"--screenshot={png}", html.as_uri()], capture_output=True, text=True,
                          timeout=180, cwd=png.parent)
    assert png.exists(), proc.stderr[-2000:]
    return matplotlib.image.imread(png)[..., :3]  # floats in [0, 1]


def orange_pixels(image: np.ndarray) -> int:
    """Pixels of the platform's hue (R well above G and B), whatever the lighting, inside a filled region:
    two erosions remove the thin red and orange lines of Meshcat's axes triad (measured: 65 pixels before)."""
    from scipy.ndimage import binary_erosion

    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    return int(np.count_nonzero(binary_erosion((r > g + 0.2) & (r > b + 0.3), iterations=2)))


@pytest.mark.skipif(CHROMIUM is None, reason="needs Debian's chromium (apt-get install chromium; .ci/run installs it)")
def test_the_saved_recording_draws_the_robot(tmp_path):
    from pydrake.geometry import Meshcat, MeshcatParams

    proc = legvision("simulate", "--duration", "0.1", "--quiet", "--out", tmp_path / "run")
    assert proc.returncode == 0, proc.stderr
    robot = screenshot(tmp_path / "run" / "meshcat_recording.html", tmp_path / "robot.png")
    params = MeshcatParams()
    params.host = "localhost"
    empty_html = tmp_path / "empty.html"
    empty_html.write_text(Meshcat(params).StaticHtml())
    empty = screenshot(empty_html, tmp_path / "empty.png")
    assert robot.shape == empty.shape == (600, 800, 3)
    assert orange_pixels(empty) == 0
    assert orange_pixels(robot) > 500  # the platform disc: measured 2714 at 800 x 600
