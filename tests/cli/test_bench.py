"""`legvision bench` runs and reports its numbers (no timing is asserted: speed belongs in the report)."""
import json

import pytest

from legvision.cli.main import main


def test_bench_reports_real_time_factors_and_step_times(tmp_path, capsys):
    assert main(["bench", "--duration", "0.2", "--steps", "5", "--refined-reps", "1", "--scan-resolution", "3",
                 "--batched-runs", "3", "--agreement-seeds", "1", "--json", "--out", str(tmp_path)]) == 0
    out = tmp_path / "bench.json"
    printed = json.loads(capsys.readouterr().out)
    assert printed == json.loads(out.read_text())
    for key in ("closed_loop_real_time_factor", "bare_plant_real_time_factor", "camera_sample_ms",
                "direction_estimate_ms", "servo_update_ms", "control_step_ms"):
        assert printed[key] > 0
    # The real-time factor is the simulated time over the wall time inside AdvanceTo (two controller latencies
    # beyond --duration), so the two printed figures must agree.
    simulated = 0.2 + 2e-3
    assert printed["closed_loop_real_time_factor"] == pytest.approx(simulated / printed["closed_loop_wall_time_s"], rel=1e-6)
    assert printed["bare_plant_real_time_factor"] == pytest.approx(0.2 / printed["bare_plant_wall_time_s"], rel=1e-6)
    # the issue-16 ratios are those of the figures printed beside them (same run)
    assert printed["closed_loop_over_bare_plant"] == pytest.approx(printed["closed_loop_wall_time_s"] / printed["bare_plant_wall_time_s"])
    assert printed["bare_plant_over_plant_only"] == pytest.approx(printed["bare_plant_wall_time_s"] / printed["plant_only_wall_time_s"])
    assert printed["control_step_over_plant_step"] == pytest.approx(printed["control_step_ms"] / printed["plant_step_ms"])
    assert printed["plant_step_ms"] == pytest.approx(1e3 * printed["plant_only_wall_time_s"] / 40)  # 0.2 s / 5 ms
    r = printed["refined_calibration"]
    assert printed["refined_speedup"] == pytest.approx(r["reference_ms_per_rep"] / r["fast_ms_per_rep"])
    assert r["rms_over_crlb_fast"] == pytest.approx(r["rms_over_crlb_reference"], rel=1e-6)
    assert printed["batched_runs_per_s"] == pytest.approx(3 / printed["batched_loop"]["wall_time_s"])
    for key in ("scan_dinv_poses_per_s", "scan_n_poses_per_s", "scan_dinv_poses_per_s_cpu", "scan_n_poses_per_s_cpu"):
        assert printed[key] > 0, key
    # the CPU-time versions of the ratios (the machine may be shared), from the CPU times printed beside them
    assert printed["closed_loop_over_bare_plant_cpu"] == pytest.approx(printed["closed_loop_cpu_time_s"] / printed["bare_plant_cpu_time_s"])
    assert printed["bare_plant_over_plant_only_cpu"] == pytest.approx(printed["bare_plant_cpu_time_s"] / printed["plant_only_cpu_time_s"])
    assert printed["control_step_over_plant_step_cpu"] == pytest.approx(
        printed["control_step_cpu_ms"] / (1e3 * printed["plant_only_cpu_time_s"] / 40))
    assert printed["refined_calibration"]["max_estimate_difference_m"] < 1e-8
    assert printed["batched_agreement_tail_E_sq_max_rel_diff"] < 1e-2
    assert printed["scans"]["poses"] == 3**6 and printed["batched_loop"]["runs"] == 3


def test_bench_rejects_bad_values(capsys):
    for bad in (["--repeat", "0"], ["--batched-runs", "0"], ["--noise-deg", "-1"]):
        assert main(["bench", *bad]) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
