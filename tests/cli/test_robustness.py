"""Bad input to every `legvision` command: one line on stderr, exit code 2, no traceback, no file left.

Each case runs the real command in a subprocess, in a fresh folder holding the fixture files below,
and must fail before any long computation. `@` in a case stands for that folder.
"""
from __future__ import annotations

import json
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

FIXTURES = {
    "bad.toml": "this is [not toml\n",
    "badval.toml": "[robot]\nstroke_min = -1.0\n",
    "badkey.toml": "[robot]\nbogus = 1\n",
    "negseed.toml": "[noise]\nseed = -1\n",
    "far.toml": "[scenario]\ngoal_translation = [0.0, 0.0, 5.0]\n",
    "afile": "a plain file where a folder or a calibration is expected\n",
    "corrupt.json": '{"format": "legvision-calibration/1", "p_CA": [',
    "empty.json": "",
    "wrong.json": '{"a": 1}\n',
    "shortcal.json": json.dumps({"format": "legvision-calibration/1", "p_CA": [[0, 0, 1]] * 5}),
    "nancal.json": '{"format": "legvision-calibration/1", "p_CA": [[NaN, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 1]]}',
    # resume files: a corrupt campaign manifest, and a repetition that is not one
    "camp/campaign.json": "{broken",
    "repro/campaigns/linear_0.01deg/campaign.json": "{broken",
    "repro2/campaigns/linear_0.01deg/campaign.json": '{"method": "linear"}',
    "repro2/campaigns/linear_0.01deg/reps/rep_000000.json": "[1, 2]",
}


CASES = [
    # configuration file (shared by every command; one command each is enough after info)
    "info --config @nope.toml",
    "info --config @bad.toml",
    "info --config @badval.toml",
    "info --config @badkey.toml",
    "info --config @",
    "info --config @afile",
    "info --demo --config @far.toml",
    "singularity --config @bad.toml --out @o",
    "calibrate-mechanism --config @badkey.toml --out @o",
    "image-noise --config @badval.toml --out @o",
    "reproduce --config @bad.toml --out @o",
    "bench --config @bad.toml",
    # singularity (and the box flags shared with stability)
    "singularity --resolution 0 --out @o",
    "singularity --resolution -3 --out @o",
    "singularity --resolution 13 --out @o",
    "singularity --resolution abc --out @o",
    "singularity --threshold nan --out @o",
    "singularity --threshold inf --out @o",
    "singularity --threshold 0 --out @o",
    "singularity --slice-resolution 1 --out @o",
    "singularity --ambiguity-targets -1 --out @o",
    "singularity --ambiguity-starts 0 --out @o",
    "singularity --x 0.1 -0.1 --out @o",
    "singularity --x nan 0.1 --out @o",
    "singularity --yaw-deg 0 inf --out @o",
    "singularity --z 5 6 --resolution 3 --out @o",
    "singularity --seed -1 --out @o",
    "singularity --config @negseed.toml --out @o",
    "singularity --out @afile",
    "singularity --out @afile/sub",
    "singularity --out /proc/legvision/x",
    # stability
    "stability --calib-error-mm -1 --out @o",
    "stability --calib-error-mm nan --out @o",
    "stability --calibration @nope.json --out @o",
    "stability --calibration @corrupt.json --out @o",
    "stability --calibration @shortcal.json --out @o",
    "stability --calibration @nancal.json --out @o",
    "stability --noise-deg inf --out @o",
    "stability --samples 0 --out @o",
    "stability --directions -1 --out @o",
    "stability --desired bogus --out @o",
    "stability --pitch-deg 30 -30 --out @o",
    "stability --z 5 6 --out @o",
    "stability --seed -1 --out @o",
    "stability --out @afile",
    "stability --out /proc/legvision/x",
    # calibrate-mechanism
    "calibrate-mechanism --mechanism bogus --out @o",
    "calibrate-mechanism --noise-deg -1 --out @o",
    "calibrate-mechanism --noise-deg nan --out @o",
    "calibrate-mechanism --camera-locations 0 --out @o",
    "calibrate-mechanism --mechanism hexaglide --legs a,b --out @o",
    "calibrate-mechanism --mechanism hexaglide --legs 0,1 --out @o",
    "calibrate-mechanism --mechanism hexaglide --legs 1,9 --out @o",
    "calibrate-mechanism --mechanism hexaglide --legs '1,2;' --out @o",
    "calibrate-mechanism --mechanism hexaglide --legs 1,2,3,4,5 --camera-locations 2 --out @o",
    "calibrate-mechanism --mechanism hexaglide --legs 1,1,2,3 --out @o",
    "calibrate-mechanism --mechanism i4 --legs 1,2,3 --out @o",
    "calibrate-mechanism --images-per-actuator 1 --out @o",
    "calibrate-mechanism --pose-set 1 --out @o",
    "calibrate-mechanism --seed -1 --out @o",
    "calibrate-mechanism --out @afile",
    "calibrate-mechanism --out /proc/legvision/x",
    "calibrate-mechanism --joint-centre-fit bogus --out @o",
    "calibrate-mechanism --design-locations e-optimal --out @o",
    "calibrate-mechanism --mechanism planar --design-locations a-optimal --out @o",
    "calibrate-mechanism --mechanism hexaglide --design-locations a-optimal --out @o",
    "calibrate-mechanism --mechanism delta --design-locations random --camera-locations 46 --out @o",
    "calibrate-mechanism --design-locations a-optimal --input @nothing.mcap --out @o",
    # image-noise
    "image-noise --frames 0 --out @o",
    "image-noise --annotated -1 --out @o",
    "image-noise --seed -1 --out @o",
    "image-noise --config @negseed.toml --out @o",
    "image-noise --out @afile",
    "image-noise --out /proc/legvision/x",
    # reproduce
    "reproduce --reps 0 --out @o",
    "reproduce --refined-reps -1 --out @o",
    "reproduce --duration 0 --out @o",
    "reproduce --duration nan --out @o",
    "reproduce --duration inf --out @o",
    "reproduce --workers 0 --out @o",
    "reproduce --seed -1 --out @o",
    "reproduce --quick --out @afile",
    "reproduce --quick --out /proc/legvision/x",
    "reproduce --quick --out @repro",
    "reproduce --quick --out @repro2",
    # bench
    "bench --duration 0",
    "bench --duration nan",
    "bench --rendered -1",
    "bench --duration inf",
    "bench --repeat 0",
    "bench --steps -1",
    "bench --out @afile",
    "bench --out /proc/legvision",
    "bench --out @afile/x",
    # simulate
    "simulate --noise-deg -1 --out @o",
    "simulate --duration inf --out @o",
    "simulate --gain nan --out @o",
    "simulate --legs 0,1 --out @o",
    "simulate --legs 0,9 --out @o",
    "simulate --legs a,b --out @o",
    "simulate --legs 0,0,1 --out @o",
    "simulate --seed -1 --out @o",
    "simulate --config @negseed.toml --out @o",
    "simulate --calibration @nope.json --out @o",
    "simulate --calibration @empty.json --out @o",
    "simulate --calibration @wrong.json --out @o",
    "simulate --calibration @shortcal.json --out @o",
    "simulate --camera-rate 0 --out @o",
    "simulate --goal-translation 1,2 --out @o",
    "simulate --goal-translation 0,0,5 --out @o",
    "simulate --goal-rotation-deg nan,0,0 --out @o",
    "simulate --camera bogus --out @o",
    "simulate --out @afile",
    "simulate --out /proc/legvision/x",
    # compare
    "compare --controllers leg_servo,bogus --out @o",
    "compare --noise-deg -1 --out @o",
    "compare --model-error-mm a,b --out @o",
    "compare --duration 0 --out @o",
    "compare --seed -1 --out @o",
    "compare --out @afile",
    # calibrate
    "calibrate --method bogus --out @o",
    "calibrate --path bogus --out @o",
    "calibrate --noise-deg -1 --out @o",
    "calibrate --noise-deg inf --out @o",
    "calibrate --reps 0 --out @o",
    "calibrate --workers 0 --out @o",
    "calibrate --out @afile",
    "calibrate --out /proc/legvision/x",
    "calibrate --out @camp",
    "calibrate --dask-timeout -1 --out @o",
    "calibrate --dask-timeout nan --out @o",
    "calibrate --seed -1 --out @o",
    "calibrate --config @negseed.toml --out @o",
]


def _files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def _case_id(case) -> str:
    text = case.values[0] if hasattr(case, "values") else case
    return text.replace("@", "")


@pytest.mark.parametrize("case", CASES, ids=_case_id)
def test_bad_input_gives_one_line_and_exit_2(case, tmp_path):
    for name, text in FIXTURES.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    before = _files(tmp_path)
    argv = shlex.split(case.replace("@", f"{tmp_path}/"))
    proc = subprocess.run([sys.executable, "-m", "legvision.cli.main", *argv], cwd=tmp_path, capture_output=True,
                          text=True, timeout=60)
    err = proc.stderr.strip().splitlines()
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.returncode == 2, proc.stderr
    assert len(err) == 1 and err[0].startswith(f"legvision {argv[0]}: error: "), proc.stderr
    assert _files(tmp_path) == before, f"left behind: {sorted(_files(tmp_path) - before)}"
