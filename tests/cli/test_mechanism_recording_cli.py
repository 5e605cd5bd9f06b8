"""`calibrate-mechanism --record` then `--input`, in subprocesses: the same calibration, and each defect of a
recorded mechanism calibration one line naming it, exit 2."""
import csv
import json
import subprocess
import sys

import pytest


def _legvision(*argv, cwd):
    proc = subprocess.run([sys.executable, "-m", "legvision.cli.main", "calibrate-mechanism", *map(str, argv)], cwd=cwd,
                          capture_output=True, text=True, timeout=180)
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc


def _one_line_error(proc, *words):
    lines = [line for line in proc.stderr.strip().splitlines() if not line.startswith("calibrate-mechanism:")]
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and lines[0].startswith("legvision calibrate-mechanism: error: "), proc.stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """An I4 calibration simulated with --record into a bag and a folder (same seed: the same views)."""
    root = tmp_path_factory.mktemp("mech")
    for rec, out in (("i4.mcap", "sim_bag"), ("i4_dir", "sim_dir")):
        proc = _legvision("--mechanism", "i4", "--record", rec, "--out", out, "--json", cwd=root)
        assert proc.returncode == 0, proc.stderr
    return root


@pytest.mark.parametrize("rec", ["i4.mcap", "i4_dir"])
def test_input_gives_the_recorded_simulations_calibration(recorded, rec):
    proc = _legvision("--mechanism", "i4", "--input", rec, "--out", f"in_{rec}", "--json", cwd=recorded)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    simulated = json.loads((recorded / "sim_bag" / "result.json").read_text())
    for name, p in simulated["parameters"].items():
        assert abs(result["parameters"][name]["identified"] - p["identified"]) < 1e-9, name
    assert json.loads((recorded / f"in_{rec}" / "result.json").read_text())["views"] == result["views"] == 40


def _copy(src, dst):
    import shutil

    shutil.copytree(src, dst)
    return dst


def test_a_view_without_its_joint_state(recorded, tmp_path):
    rec = _copy(recorded / "i4_dir", tmp_path / "r")
    rows = list(csv.reader(open(rec / "joint_states.csv")))
    with open(rec / "joint_states.csv", "w", newline="") as f:
        csv.writer(f).writerows(rows[:4] + rows[5:])  # the encoders of the 4th view (time 3 s) are missing
    _one_line_error(_legvision("--mechanism", "i4", "--input", rec, cwd=tmp_path),
                    "views.csv: view 3 at 3.000000 s has no encoder reading", "joint_states.csv")


def test_a_bag_without_the_views_topic(recorded, tmp_path):
    _one_line_error(_legvision("--mechanism", "i4", "--input", recorded / "i4.mcap", "--set", "recording.mechanism_views_topic=/bars",
                               cwd=tmp_path), "no topic /bars", "/mechanism/bar_edges")


def test_a_folder_without_its_views(recorded, tmp_path):
    rec = _copy(recorded / "i4_dir", tmp_path / "r")
    (rec / "bar_edges.csv").unlink()
    _one_line_error(_legvision("--mechanism", "i4", "--input", rec, cwd=tmp_path), "bar_edges.csv")


def _drop_views(rec, drop):
    """Remove the views for which drop(row of views.csv) holds, with their encoder readings."""
    rows = list(csv.reader(open(rec / "views.csv")))
    gone = {r[0] for r in rows[1:] if drop(r)}
    for name in ("views.csv", "joint_states.csv"):
        kept = [r for r in csv.reader(open(rec / name)) if r[0] not in gone]
        with open(rec / name, "w", newline="") as f:
            csv.writer(f).writerows(kept)


def test_a_leg_never_locked(recorded, tmp_path):
    rec = _copy(recorded / "i4_dir", tmp_path / "r")
    _drop_views(rec, lambda r: r[2] == "locked" and r[3] == "3")
    _one_line_error(_legvision("--mechanism", "i4", "--input", rec, cwd=tmp_path), "location 1: leg 3 has no step-1 view")


def test_an_unknown_step(recorded, tmp_path):
    rec = _copy(recorded / "i4_dir", tmp_path / "r")
    rows = list(csv.reader(open(rec / "views.csv")))
    rows[1][2] = "lockd"
    with open(rec / "views.csv", "w", newline="") as f:
        csv.writer(f).writerows(rows)
    _one_line_error(_legvision("--mechanism", "i4", "--input", rec, cwd=tmp_path), "view 0 at 0.000000 s", "'lockd'")


def test_too_few_orientations_per_locked_actuator(recorded, tmp_path):
    """One image per locked leg: eq. (4) needs two orientations at least (Section IV's counts)."""
    rec = _copy(recorded / "i4_dir", tmp_path / "r")
    seen = set()

    def second_and_later(r):
        first = r[2] == "locked" and r[3] not in seen
        seen.add(r[3]) if r[2] == "locked" else None
        return r[2] == "locked" and not first

    _drop_views(rec, second_and_later)
    _one_line_error(_legvision("--mechanism", "i4", "--input", rec, cwd=tmp_path), "orientation")
