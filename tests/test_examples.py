"""Each script of examples/ runs in a fresh interpreter (short-run mode) and prints what it claims.

The checks parse the printed numbers and compare them with what the papers predict (eq. 17 exact,
slope -2 lambda, refined calibration closer than the linear one, calibration reduces the I4's
displacement gaps), so a broken library function or a broken example fails here.
"""
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def run_example(name: str, *args: str) -> str:
    env = {**os.environ, "LEGVISION_EXAMPLE_QUICK": "1", "MPLBACKEND": "Agg"}
    done = subprocess.run([sys.executable, str(EXAMPLES / name), *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def number_after(text: str, label: str) -> float:
    match = re.search(re.escape(label) + r"\s*(-?[0-9.]+(?:e[-+]?[0-9]+)?)", text)
    assert match, f"{label!r} not in output:\n{text}"
    return float(match.group(1))


def test_every_example_is_tested_and_listed():
    scripts = sorted(p.name for p in EXAMPLES.glob("[0-9][0-9]_*.py"))
    assert len(scripts) == 7
    readme = (EXAMPLES / "README.md").read_text()
    source = Path(__file__).read_text()
    for name in scripts:
        assert name in readme and f'"{name}"' in source


def test_01_kinematics():
    out = run_example("01_kinematics.py")
    assert number_after(out, "position error") < 1e-10
    assert number_after(out, "worst leg:") < 1e-4  # eq. (17) is exact on exact edges
    assert "same directions as IK rotated into C: True" in out


def test_02_servo_in_drake():
    out = run_example("02_servo_in_drake.py")
    slope = number_after(out, "fitted slope of log E^T E")
    assert slope == pytest.approx(-2.0, rel=0.05)  # eq. (28), lambda = 1
    assert number_after(out, "ball constraints closed to") < 1.0  # um


def test_03_calibrate():
    out = run_example("03_calibrate.py")
    assert "64 extremal configurations used, 0 skipped" in out
    linear, linear_bound = (float(v) for v in re.search(r"linear\s+([0-9.]+) mm\s+([0-9.]+) mm", out).groups())
    refined, refined_bound = (float(v) for v in re.search(r"refined\s+([0-9.]+) mm\s+([0-9.]+) mm", out).groups())
    assert refined < linear and refined_bound < linear_bound
    # Two repetitions: the RMS error is within a factor 3 of its Cramer-Rao bound.
    assert linear_bound / 3 < linear < 3 * linear_bound and refined_bound / 3 < refined < 3 * refined_bound


def test_04_stability_map():
    out = run_example("04_stability_map.py")
    rows = [line.strip() for line in out.splitlines() if re.fullmatch(r"\s+[.+-]+", line)]
    assert len(rows) == 7 and all(len(r) == 7 for r in rows)
    held, reachable = (int(v) for v in re.search(r"hold at (\d+) of (\d+) reachable", out).groups())
    assert reachable == sum(r.count("+") + r.count("-") for r in rows) and held == sum(r.count("+") for r in rows)
    radius_mm = number_after(out, "direction sets):")
    assert 75 < radius_mm < 300  # measured 149 mm on this slice (quick mode); a factor of two either way fails
    assert held < reachable


def test_05_rendered_camera(tmp_path):
    cv2 = pytest.importorskip("cv2")
    out = run_example("05_rendered_camera.py", str(tmp_path))
    image = cv2.imread(str(tmp_path / "05_rendered_camera.png"))
    assert image is not None and image.shape == (768, 1024, 3)
    edge_errors = np.array(re.findall(r"edge errors ([0-9.]+), ([0-9.]+) deg", out), dtype=float)
    assert len(edge_errors) >= 4 and edge_errors.max() < 0.04  # measured 0.016 deg at most (eq. 15-16); 2x margin


def test_06_mechanism_2005():
    out = run_example("06_mechanism_2005.py")
    before = number_after(out, "std")
    after = number_after(out, "mm before ->")
    assert after < before / 5
    assert number_after(out, "largest parameter error") < 8.0  # mm (measured 4.06, quick mode), a-priori errors of 84 mm


def test_07_camera_locations():
    """The a-optimal location's CRLB is never above the mechanism's own (a candidate too), and every row ran."""
    out = run_example("07_camera_locations.py")
    rows = {m.group(1): [float(v) for v in m.groups()[1:]]
            for m in re.finditer(r"\| (own|a-optimal|d-optimal|random) \| ([0-9.]+) \| ([0-9.]+) \| ([0-9.]+) \|", out)}
    assert set(rows) == {"own", "a-optimal", "d-optimal", "random"}, out
    assert rows["a-optimal"][2] <= rows["own"][2] and rows["a-optimal"][2] <= rows["random"][2]
    assert all(0 < r[0] < 5 for r in rows.values())  # mm: the Delta's joint centres at 0.0007 deg (measured 0.7-1.0)
