"""`legvision simulate` runs that cannot succeed say so (issue 17, items 4-6, 9-12), the CLI in a subprocess.

Refused settings: exit 2 and one line naming the key and the bound, nothing written. A run that blows
up: stopped, summary.json with "status": "diverged" and the reason, exit 3. A run that does not reach
its goal: "converged": false with its tolerance, and a warning line.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from tests.cli.test_robustness_runs import legvision, one_line

SHORT = ["--no-html", "--duration", "0.4"]


@pytest.mark.parametrize("args, words", [
    # item 4: the sampled loop's bound lambda T < 2, and a negative adaptive gain
    (["--gain", "150"], ["controller.gain = 150.0", "lambda T = 3", "< 100", "allow_unstable"]),
    (["--adaptive", "--set", "controller.gain_zero=120"], ["controller.gain_zero", "lambda T = 2.4"]),
    (["--adaptive", "--set", "controller.gain_inf=5"], ["gain_inf (5.0) > controller.gain_zero (4.0)", "negative"]),
    (["--camera-rate", "10", "--gain", "25"], ["lambda T = 2.5"]),
    # item 5: the plant step must resolve the camera period
    (["--set", "simulation.time_step=0.1"], ["simulation.time_step (0.1 s) exceeds the camera period (0.02 s"]),
    # item 6: a start pose where N^T is singular (all legs vertical at home)
    (["--set", "robot.platform_radius=0.27", "--set", "robot.platform_half_angle_deg=55.75",
      "--goal-translation", "0,0,0.05", "--goal-rotation-deg", "5,0,0"], ["singular start"]),
    # item 10: memory
    (["--duration", "1e9"], ["memory", "scenario.duration"]),
    (["--camera", "rendered", "--set", "camera.width=40000", "--set", "camera.height=30000"], ["memory", "camera.width"]),
    # item 12
    (["--duration", "0.01"], ["shorter than one camera period"]),
    (["--set", "robot.leg_radius=0.3"], ["robot.leg_radius", "overlap"]),
    (["--noise-deg", "1000"], ["at most 180"]),
])
def test_settings_the_run_cannot_follow_are_refused(tmp_path, args, words):
    proc = legvision("simulate", *SHORT, "--out", tmp_path / "o", *args, timeout=120)
    one_line(proc, 2, *words)
    assert not (tmp_path / "o").exists()


def test_stability_refuses_a_sample_count_that_does_not_fit_in_memory(tmp_path):
    proc = legvision("stability", "--samples", "100000000", "--out", tmp_path / "o", timeout=120)
    one_line(proc, 2, "memory", "--samples")


def test_a_platform_falling_through_the_base_is_stopped_as_diverged(tmp_path):
    out = tmp_path / "o"
    proc = legvision("simulate", *SHORT, "--set", "robot.platform_mass=1e6", "--out", out)
    assert proc.returncode == 3, proc.stderr
    line = one_line(proc, 3, "diverged at t =")
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "diverged" and s["reason"] in line
    assert s["samples"] < 21 and s["diverged_at_s"] < 0.4  # stopped before the end (21 samples at 50 Hz)
    assert "constraints open" in s["reason"] or "workspace" in s["reason"] or "stroke" in s["reason"]


def test_a_deliberately_unstable_gain_runs_and_reports_diverged(tmp_path):
    out = tmp_path / "o"
    proc = legvision("simulate", *SHORT, "--gain", "150", "--set", "controller.allow_unstable=true", "--out", out)
    one_line(proc, 3, "diverged")
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "diverged" and s["converged"] is False and s["reason"]


def test_a_run_that_does_not_reach_its_goal_says_so(tmp_path):
    out = tmp_path / "o"
    proc = legvision("simulate", "--no-html", "--duration", "0.2", "--out", out)
    one_line(proc, 0, "warning", "did not converge", "1 mm", "0.1 deg")
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "done" and s["converged"] is False
    assert s["convergence_tolerance"] == {"position_mm": 1.0, "orientation_deg": 0.1}
    assert s["final_position_error_mm"] > 1.0


def test_out_on_a_dangling_symlink_is_refused_before_running(tmp_path):
    os.symlink(tmp_path / "nowhere" / "deeper", tmp_path / "o")
    one_line(legvision("simulate", *SHORT, "--out", tmp_path / "o"), 2, "symbolic link")


def test_a_negative_goal_rotation_needs_no_equals_sign(tmp_path):
    proc = legvision("simulate", *SHORT, "--goal-rotation-deg", "-15,0,0", "--gain", "0", "--out", tmp_path / "o")
    one_line(proc, 2, "controller.gain: must be positive")  # parsed: it fails on the gain, after the rotation


def test_meshcat_listens_on_localhost_only_by_default():
    from legvision.cli.simulate import make_meshcat

    meshcat = make_meshcat(None, live=False)
    port = meshcat.port()
    listening = {line.split()[1] for line in Path("/proc/net/tcp").read_text().splitlines()[1:]
                 + Path("/proc/net/tcp6").read_text().splitlines()[1:] if line.split()[3] == "0A"}
    ours = {a for a in listening if int(a.split(":")[1], 16) == port}
    assert ours and all(a.split(":")[0] in ("0100007F", "00000000000000000000000001000000") for a in ours), ours
