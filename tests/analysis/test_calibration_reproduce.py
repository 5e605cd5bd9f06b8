"""`legvision reproduce --quick`: every section runs and the report puts the paper's numbers beside ours."""
import json

import numpy as np

from legvision.analysis.reproduce import PAPER, tail_position_errors
from legvision.cli.main import main


class _Run:
    def __init__(self, times, positions, goal):
        from legvision.models.pose import Pose

        self.times = np.asarray(times, dtype=float)
        self.platform_poses = [Pose(np.eye(3), p) for p in positions]
        self.goal = Pose(np.eye(3), goal)


def test_tail_statistics_use_only_the_last_part_of_the_run():
    times = np.arange(11.0)
    positions = [[0, 0, 1.0]] * 7 + [[0, 0, 0.001], [0, 0, 0.002], [0, 0, 0.003], [0, 0, 0.004]]
    tail = tail_position_errors(_Run(times, positions, [0, 0, 0]), fraction=0.3)
    assert tail["tail_start_s"] == 7.0
    assert np.isclose(tail["tail_median_mm"], 2.5) and np.isclose(tail["tail_max_mm"], 4.0)
    assert tail["tail_max_deg"] == 0.0
    from legvision.models.pose import Pose
    from legvision.models.so3 import rotation_from_rotvec

    run = _Run(times, positions, [0, 0, 0])
    run.platform_poses[-1] = Pose(rotation_from_rotvec(np.deg2rad([0.0, 0.3, 0.4])), run.platform_poses[-1].p)
    tail = tail_position_errors(run, fraction=0.3)
    assert np.isclose(tail["tail_max_deg"], 0.5) and tail["tail_median_deg"] == 0.0


def test_quick_reproduce_writes_report_json_and_figures(tmp_path, capsys):
    assert main(["reproduce", "--quick", "--quiet", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "reproduce.json").read_text())
    assert abs(data["B"]["decay_rate_ratio"] - 1.0) < 0.05  # noise-free: E^T E decays as exp(-2 lambda t)
    lin, ref = data["C"]["linear_0.05deg"], data["C"]["refined_0.05deg"]
    assert lin["configurations_used"] == 64 and lin["median_point_error_mm"] < 1.5
    assert ref["median_point_error_mm"] < 0.5 * lin["median_point_error_mm"]
    assert set(data["D"]) == {"0.01deg", "0.05deg", "0.1deg"}
    for noise in ("0.01deg", "0.05deg", "0.1deg"):
        over, first = data["D"][noise]["linear_over_repetitions"], data["D"][noise]["linear"]
        assert over["reps"] == lin["reps"]  # every calibration repetition, not repetition 0 alone
        assert over["calibration_max_component_error_mm_median"] == data["C"][f"linear_{noise}"]["median_max_component_error_mm"]
        assert over["tail_max_position_mm"] >= over["tail_median_position_mm"] > 0
        assert first["tail_max_deg"] >= first["tail_median_deg"] > 0
    for png in ("fig7_leg_errors.png", "fig8_joint_velocities.png", "fig9_trajectories.png", "fig10_robustness_to_noise.png", "calibration_errors.png"):
        assert (tmp_path / png).read_bytes()[:4] == b"\x89PNG"
    report = (tmp_path / "report.md").read_text()
    for paper_value in (PAPER["D_tail_max_mm"][0.05], PAPER["D_calibration_max_component_error_mm"][0.05]):
        assert f"{paper_value:g}" in report
    assert f"{lin['median_point_error_mm']:.3f}" in report
    assert "Not the paper's setup" in report and "radius" in report
    assert "median over repetitions" in report and "Which study cells match the paper" in report


def test_reproduce_bad_input_is_one_line(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["reproduce", "--quiet", "--reps", "0", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--reps" in err[0]
    assert not out.exists()
