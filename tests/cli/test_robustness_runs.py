"""Runs that fail say so: the CLI is the subject, in a subprocess, for each failure a run can meet
after its input was accepted. docs/cli_robustness.md lists the exit codes and guards these tests hold."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

PY = sys.executable


def legvision(*args, cwd=None, timeout=300, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "legvision.cli.main", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd, **kw)


def one_line(proc, code: int, *words) -> str:
    lines = proc.stderr.strip().splitlines()
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.returncode == code, (proc.returncode, proc.stderr)
    assert len(lines) == 1, proc.stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _big_linear_campaign(out: Path) -> subprocess.Popen:
    """A linear campaign large enough to run on the process pool (3 million repetitions: an idle machine finishes 30 000 linear ones before the signal arrives)."""
    proc = subprocess.Popen([PY, "-m", "legvision.cli.main", "calibrate", "--reps", "3000000", "--workers", "2", "--quiet",
                             "--noise-deg", "0.05", "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    deadline = time.monotonic() + 240
    while len(list((out / "reps").glob("rep_*.json"))) < 1:  # the first bounded chunk is saved
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no repetition saved"
        time.sleep(0.1)
    return proc


def test_ctrl_c_stops_a_big_pool_campaign_in_one_line_keeping_its_chunks(tmp_path):
    proc = _big_linear_campaign(tmp_path / "o")
    workers = _children(proc.pid)
    assert len(workers) >= 2
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole process group
    _, err = proc.communicate(timeout=240)  # a loaded 2-core machine (CI beside other jobs) needs more than a minute
    lines = err.strip().splitlines()
    assert proc.returncode == 130 and len(lines) == 1 and "interrupted" in lines[0], err
    time.sleep(0.5)
    assert not any(_alive(w) for w in workers)
    kept = len(list((tmp_path / "o" / "reps").glob("rep_*.json")))
    assert 1 <= kept < 3000000


def test_no_pool_worker_outlives_a_killed_campaign(tmp_path):
    proc = _big_linear_campaign(tmp_path / "o")
    workers = _children(proc.pid)
    assert len(workers) >= 2
    proc.kill()
    proc.communicate(timeout=60)
    deadline = time.monotonic() + 10
    while any(_alive(w) for w in workers):
        assert time.monotonic() < deadline, f"orphaned workers {[w for w in workers if _alive(w)]}"
        time.sleep(0.1)


# --- input files that are not what they claim and implausible calibrations ---------------------------


def _calibration(p_CA, made_for=None) -> str:
    return json.dumps({"format": "legvision-calibration/1", "p_CA": p_CA, "made_for": made_for})


def _true_p_CA():
    from legvision.models.config import load_config

    return load_config().p_CA_true


def _input_files(root: Path) -> None:
    from legvision.models.calibration_file import made_for
    from legvision.models.config import load_config

    p = _true_p_CA()
    files = {
        "latin1.toml": "# réglage de l'atelier\n[noise]\namplitude_deg = 0.1\n".encode("latin-1"),
        "binary.bin": bytes(range(256)) * 8,
        "deep.json": b"[" * 100000 + b"]" * 100000,
        "deep.toml": b"a = " + b"[" * 100000 + b"]" * 100000 + b"\n",
        "latin1.json": '{"format": "legvision-calibration/1", "note": "é"}'.encode("latin-1"),
        "identical.json": _calibration([p[0].tolist()] * 6).encode(),
        "behind.json": _calibration((p * [1, 1, -1]).tolist()).encode(),
        "millimetres.json": _calibration((1e3 * p).tolist()).encode(),
        "other_camera.json": _calibration(p.tolist(), made_for(load_config(None, ["camera.position=[1.2, 0.0, 0.35]"]))).encode(),
        "good.json": _calibration(p.tolist(), made_for(load_config())).encode(),
    }
    for name, data in files.items():
        (root / name).write_bytes(data)


@pytest.mark.parametrize("args, words", [
    (["info", "--config", "@latin1.toml"], ["UTF-8"]),
    (["info", "--config", "@binary.bin"], ["UTF-8"]),
    (["info", "--config", "@deep.toml"], ["nested too deeply"]),
    (["simulate", "--calibration", "@binary.bin"], ["not UTF-8"]),
    (["simulate", "--calibration", "@latin1.json"], ["not UTF-8"]),
    (["simulate", "--calibration", "@deep.json"], ["nested too deeply"]),
    (["stability", "--calibration", "@deep.json"], ["nested too deeply"]),
    (["simulate", "--calibration", "@identical.json"], ["apart", "tolerance"]),
    (["simulate", "--calibration", "@behind.json"], ["behind the camera"]),
    (["simulate", "--calibration", "@millimetres.json"], ["metres expected"]),
    (["simulate", "--calibration", "@other_camera.json"], ["made for camera.position"]),
], ids=lambda v: "-".join(v) if isinstance(v, list) else None)
def test_input_files_that_cannot_be_used_are_refused_in_one_line(tmp_path, args, words):
    _input_files(tmp_path)
    argv = [a.replace("@", f"{tmp_path}/") for a in args]
    before = sorted(tmp_path.iterdir())
    one_line(legvision(*argv, "--out", tmp_path / "o") if argv[0] != "info" else legvision(*argv), 2, *words)
    assert sorted(tmp_path.iterdir()) == before


def test_a_calibration_made_for_this_robot_and_camera_is_accepted(tmp_path):
    from legvision.models.calibration_file import load_calibration
    from legvision.models.config import load_config

    _input_files(tmp_path)
    data = load_calibration(tmp_path / "good.json", load_config())
    assert abs(data["p_CA"] - _true_p_CA()).max() == 0.0


# --- one consistent set of results per output folder (item 8) --------------------------------------------


def test_a_rerun_replaces_the_whole_previous_set_or_is_refused(tmp_path):
    out = tmp_path / "o"
    assert legvision("simulate", "--duration", "0.1", "--out", out).returncode == 0
    assert (out / "meshcat_recording.html").exists()
    one_line(legvision("simulate", "--duration", "0.1", "--no-html", "--out", out), 2,
             "holds the results of another run (legvision simulate", "--replace")
    one_line(legvision("calibrate", "--out", out), 2, "legvision simulate")  # would overwrite summary.json
    proc = legvision("simulate", "--duration", "0.1", "--no-html", "--replace", "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert not (out / "meshcat_recording.html").exists()  # the earlier run's recording went with it


def test_replace_never_removes_files_legvision_did_not_write(tmp_path):
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "thesis.tex").write_text("mine")
    one_line(legvision("calibrate", "--replace", "--out", tmp_path / "o"), 2, "not written by legvision")
    assert (tmp_path / "o" / "thesis.tex").read_text() == "mine"


def test_a_folder_in_use_is_refused_and_stale_temp_files_are_cleaned(tmp_path):
    import fcntl

    out = tmp_path / "o"
    assert legvision("calibrate", "--out", out, "--quiet").returncode == 0
    stale = out / ".summary.json.k3j2.tmp"  # what a SIGKILL during models.io's atomic write leaves
    stale.write_text("{")
    with open(out / ".legvision.lock") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        one_line(legvision("calibrate", "--reps", "2", "--out", out, "--quiet"), 2, "in use by another legvision run")
    assert stale.exists()
    proc = legvision("calibrate", "--reps", "2", "--out", out, "--quiet", "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["repetitions_resumed"] == 1  # a campaign keeps resuming in its folder
    assert not stale.exists()


@pytest.mark.parametrize("args", [
    ["compare", "--quick"],
    ["calibrate", "--design-curve", "--reps", "1"],
    ["calibrate", "--config", str(Path(__file__).parents[2] / "examples/configs/two_cameras.toml")],
    ["track", "--input", "no_such.mcap"],
    ["calibrate", "--input", "no_such.mcap"],
    ["study", "pixel-claim"],
])
def test_every_command_locks_its_output_folder(tmp_path, args):
    """compare, --design-curve, several cameras and the --input commands claim --out as the others do: a folder
    another run holds is refused before any work (and before the input is even opened)."""
    import fcntl

    out = tmp_path / "o"
    out.mkdir()
    with open(out / ".legvision.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        one_line(legvision(*args, "--out", out), 2, "in use by another legvision run")


def test_a_refined_estimate_stopped_at_its_iteration_cap_says_so(tmp_path):
    """At 1 deg of noise the bundle adjustment uses all its iterations (issue 17: 20-34x above its bound)."""
    proc = legvision("calibrate", "--method", "refined", "--noise-deg", "1", "--quiet", "--json", "--out", tmp_path / "o")
    line = one_line(proc, 0, "warning", "iteration cap (50)")
    s = json.loads(proc.stdout)
    assert s["iteration_cap"] == 50 and s["repetitions_at_iteration_cap"] == 1, line
    rep = json.loads((tmp_path / "o" / "reps" / "rep_000000.json").read_text())
    assert rep["iterations"] == 50
