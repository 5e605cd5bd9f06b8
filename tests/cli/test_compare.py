"""`legvision compare`: the --json rows, and bad input."""
import json

from tests.cli.helpers import assert_one_line_error, run


def test_json_rows_one_per_controller_and_setting(tmp_path, capsys):
    out = tmp_path / "c"
    code, stdout, _ = run(["compare", "--quick", "--json", "--duration", "0.1", "--controllers", "joint_space,pbvs",
                           "--out", str(out)], capsys)
    assert code == 0
    rows = json.loads(stdout)["rows"]
    assert [(r["controller"], r["noise_deg"], r["model_error_mm"]) for r in rows] == [
        (c, n, m) for n, m in ((0.0, 0.0), (0.05, 0.0), (0.0, 2.0)) for c in ("joint_space", "pbvs")]
    for r in rows:
        assert {"final_position_error_mm", "final_orientation_error_deg", "tail_mean_position_error_mm"} <= set(r)
    assert {p.name for p in out.iterdir() if not p.name.startswith(".")} == {"compare.json", "compare.md", "compare_sweeps.png", "compare_errors.png"}


def test_unknown_controller(tmp_path, capsys):
    assert_one_line_error("compare", ["--controllers", "leg_servo,bogus"], "unknown controller 'bogus'", tmp_path, capsys)


def test_target_the_camera_cannot_see(tmp_path, capsys):
    far = "target.points=[5.0,0,0, 5.0,0.1,0, 5.0,0,0.1, 5.0,0.1,0.1]"
    assert_one_line_error("compare", ["--set", far], "cannot see target points", tmp_path, capsys)


def test_fewer_than_four_target_points(tmp_path, capsys):
    assert_one_line_error("compare", ["--set", "target.points=[0,0,0.1, 0,0.1,0.1, 0.1,0,0.1]"],
                          "at least 4 target points", tmp_path, capsys)
