"""`legvision calibrate-mechanism`: result files, bad input as one line and exit code 2, nothing half-written."""
import json

import pytest

from legvision.cli.main import main

REQUIRED = [
    "parameters", "max_parameter_error_mm", "joint_centre_rms_mm",
    "displacement_gap_mean_um_before", "displacement_gap_mean_um_after",
    "displacement_gap_std_mm_before", "displacement_gap_std_mm_after",
]


def test_i4_writes_result_json_and_report(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["calibrate-mechanism", "--mechanism", "i4", "--noise-deg", "0", "--seed", "3", "--json", "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    saved = json.loads((out / "result.json").read_text())
    assert printed == saved
    for key in REQUIRED:
        assert key in saved
    assert set(saved["parameters"]["L"]) == {"a_priori", "identified", "truth"}
    assert saved["max_parameter_error_mm"] < 1e-3
    report = (out / "report.md").read_text()
    assert "Table II" in report and "1.0213" in report and "-63.0" in report


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--mechanism", "stewart"], "unknown mechanism 'stewart'"),
        (["--mechanism", "hexaglide", "--legs", "1,2,3,4,5;2,3,4,5"], "leg(s) [6] never observed"),
        (["--images-per-actuator", "1"], "N_I >= 2"),
        (["--noise-deg", "-0.1"], "non-negative"),
        (["--camera-locations", "0"], "at least 1"),
        (["--mechanism", "hexaglide", "--legs", "1,x"], "not a list of leg numbers"),
        (["--mechanism", "planar", "--legs", "1,2,3;3,4"], "(eq. 18, planar)"),
        (["--mechanism", "planar", "--legs", "1;2;3;4"], "(eq. 10, planar)"),
        (["--mechanism", "hexaglide", "--camera", "rendered"], "for --mechanism i4 only"),
        (["--distortion", "-0.1,0.02"], "for --mechanism i4 only"),
        (["--camera", "rendered", "--distortion", "-0.1,0.02"], "five plumb-bob coefficients"),
        (["--camera", "rendered", "--distortion", "a,b"], "not a list of numbers"),
        (["--camera", "rendered", "--checkerboard-views", "2"], "at least 3"),
        (["--design", "e-optimal", "--poses", "3"], "unknown design criterion 'e-optimal'"),
        (["--design", "a-optimal", "--poses", "1"], "below the identifiability minimum of eq. (4)"),
        (["--design", "d-optimal", "--poses", "41"], "more than the 40 candidate poses"),
        (["--design", "a-optimal", "--poses", "5", "--candidates", "4"], "more than the 4 candidate poses"),
        (["--poses", "3"], "--design and --poses go together"),
        (["--design", "a-optimal", "--design-curve", "2,x"], "not a list of pose counts"),
        (["--design", "a-optimal", "--design-curve", "2,1"], "below the identifiability minimum"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, argv, message):
    out = tmp_path / "run"
    assert main(["calibrate-mechanism", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert message in err[-1] and err[-1].startswith("legvision calibrate-mechanism: error:")
    assert not out.exists()


def test_planar_end_to_end_writes_its_report(tmp_path, capsys):
    out = tmp_path / "planar"
    assert main(["calibrate-mechanism", "--mechanism", "planar", "--noise-deg", "0", "--seed", "2", "--json", "--out", str(out)]) == 0
    saved = json.loads((out / "result.json").read_text())
    assert saved == json.loads(capsys.readouterr().out)
    assert saved["max_parameter_error_mm"] < 1e-3 and saved["max_B_axis_error_mrad"] < 1e-3
    assert "planar frames" in (out / "report.md").read_text()



def test_design_curve_writes_designed_and_random_rows(tmp_path, capsys):
    out = tmp_path / "curve"
    argv = ["calibrate-mechanism", "--mechanism", "i4", "--design", "d-optimal", "--design-curve", "2,3", "--curve-seeds", "1",
            "--candidates", "10", "--pose-set", "6", "--seed", "0", "--json", "--out", str(out)]
    assert main(argv) == 0
    curve = json.loads((out / "design_curve.json").read_text())
    assert curve == json.loads(capsys.readouterr().out)
    assert [(r["criterion"], r["poses"]) for r in curve["rows"]] == [("d-optimal", 2), ("d-optimal", 3), ("random", 2), ("random", 3)]
    assert all(r["joint_centre_error_rms_mm"] > 0 for r in curve["rows"])


def test_the_weighted_joint_centre_fit_is_chosen_and_recorded(capsys):
    """--joint-centre-fit weighted: result.json says which fit ran, and on the same images (same seed) step 1's true
    joint-centre error falls well below eq. (4)'s (measured 0.53 against 3.81 mm for the I4 at seed 0)."""
    out = {}
    for fit in ("eq4", "weighted"):
        assert main(["calibrate-mechanism", "--mechanism", "i4", "--joint-centre-fit", fit, "--seed", "0", "--json"]) == 0
        out[fit] = json.loads(capsys.readouterr().out)
        assert out[fit]["joint_centre_fit"] == fit
    assert out["weighted"]["joint_centre_error_rms_mm"] < out["eq4"]["joint_centre_error_rms_mm"] / 3
    assert out["weighted"]["parameters"]["H"]["truth"] == out["eq4"]["parameters"]["H"]["truth"]  # the same mechanism
