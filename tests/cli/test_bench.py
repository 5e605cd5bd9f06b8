"""`legvision bench` runs and reports its numbers (no timing is asserted: speed belongs in the report)."""
import json

import pytest

from legvision.cli.main import main


def test_bench_reports_real_time_factors_and_step_times(tmp_path, capsys):
    assert main(["bench", "--duration", "0.2", "--steps", "5", "--json", "--out", str(tmp_path)]) == 0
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


def test_bench_rejects_bad_values(capsys):
    assert main(["bench", "--repeat", "0"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
