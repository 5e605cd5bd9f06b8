"""The configuration loader and the CLI's one-line errors (through a subprocess)."""
import subprocess
import sys
import textwrap

import pytest

from legvision.models.config import DEFAULT_CONFIG_TEXT, load_config, merge_and_validate
from legvision.models.errors import ConfigError


def test_defaults_round_trip(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(DEFAULT_CONFIG_TEXT)
    cfg = load_config(path)
    assert cfg.raw == load_config().raw
    assert cfg.geometry.leg_radius == 0.02


@pytest.mark.parametrize(
    "user, message",
    [
        ({"robot": {"legradius": 0.02}}, "unknown key robot.legradius"),
        ({"robots": {}}, "unknown section [robots]"),
        ({"robot": {"leg_radius": "big"}}, "robot.leg_radius: expected a number"),
        ({"robot": {"leg_radius": -0.02}}, "robot.leg_radius: must be positive"),
        ({"robot": {"stroke_min": 0.5}}, "robot.stroke_min (0.5) must be smaller than robot.stroke_max"),
        ({"camera": {"target": [2.0, 0.0, 0.35]}}, "camera: sees only 0 of the six legs"),
        ({"camera": {"width": 10.5}}, "camera.width: expected an integer"),
        ({"controller": {"legs": [0, 1]}}, "at least three legs"),
        ({"controller": {"adaptive": 1}}, "controller.adaptive: expected true or false"),
        ({"camera": {"position": [1.0, 0.0]}}, "camera.position: expected a list of 3 numbers"),
    ],
)
def test_bad_configurations_name_the_key(user, message):
    with pytest.raises(ConfigError) as exc:
        merge_and_validate(user)
    assert message in str(exc.value)


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "legvision.cli.main", *args], capture_output=True, text=True, timeout=120)


def test_cli_info_prints_the_model():
    r = run_cli("info", "--demo")
    assert r.returncode == 0, r.stderr
    assert "0.2756 m above the base" in r.stdout
    assert "1024x768" in r.stdout
    assert "legs visible at home: 6/6" in r.stdout


@pytest.mark.parametrize(
    "text, message",
    [
        ("[robot]\nleg_radius = -1\n", "robot.leg_radius: must be positive"),
        ("[robot]\nstroke_min = 0.6\n", "must be smaller than robot.stroke_max"),
        ("[camera]\ncolour = 3\n", "unknown key camera.colour"),
        ("[noise]\nseed = 'x'\n", "noise.seed: expected a number"),
        ("[camera]\ntarget = [1.0, 5.0, 0.35]\n", "camera: sees only"),
        ("not toml at all = = \n", "not valid TOML"),
    ],
)
def test_cli_bad_config_gives_one_line_and_exit_2(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(textwrap.dedent(text))
    r = run_cli("info", "--config", str(path))
    assert r.returncode == 2
    assert message in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert "Traceback" not in r.stderr


def test_cli_missing_config_file(tmp_path):
    r = run_cli("info", "--config", str(tmp_path / "nope.toml"))
    assert r.returncode == 2 and "cannot read configuration" in r.stderr
