"""The configuration loader and the CLI's one-line errors (through a subprocess)."""
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from legvision.models.config import DEFAULT_CONFIG_TEXT, load_config, merge_and_validate
from legvision.models.errors import ConfigError


def test_defaults_round_trip(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(DEFAULT_CONFIG_TEXT)
    cfg = load_config(path)
    assert cfg.settings == load_config().settings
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


def test_print_config_is_the_schema_and_reads_back(tmp_path):
    """The template printed by `info --print-config` holds every field with a comment and reads back to the defaults."""
    from legvision.models.config import Settings, config_template

    text = config_template()
    path = tmp_path / "template.toml"
    path.write_text(text)
    assert load_config(path).settings == Settings()
    assert "gain = 1.0" in text and "# lambda of eq. (28)" in text


def test_overrides_change_one_field_and_are_checked():
    cfg = load_config(None, ["controller.gain=2", "camera.position=[1.2, 0.1, 0.4]", "controller.legs=[0, 2, 4]"])
    assert cfg.controller.gain == 2.0 and isinstance(cfg.controller.gain, float)
    assert cfg.camera_settings.position == (1.2, 0.1, 0.4)
    np.testing.assert_allclose(cfg.camera.X_WC.p, [1.2, 0.1, 0.4])
    assert cfg.controller.legs == (0, 2, 4)
    assert cfg.with_overrides([("noise", "seed", 7)]).seed == 7 and cfg.seed == 0
    for bad, message in [("controller.bogus=1", "unknown key controller.bogus"),
                         ("controller.gain=abc", "controller.gain: expected a number, got 'abc'"),
                         ("controller.gain", "expected SECTION.KEY=VALUE"),
                         ("gain=2", "expected SECTION.KEY=VALUE"),
                         ("noise.amplitude_deg=-1", "noise.amplitude_deg: must be non-negative"),
                         ("camera.min_visible_fraction=1.5", "camera.min_visible_fraction: must be at most 1.0")]:
        with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)").replace(".", r"\.")):
            load_config(None, [bad])


def test_cli_set_reaches_the_run_and_bad_keys_exit_2(tmp_path):
    r = run_cli("simulate", "--set", "controller.gain=2", "--duration", "0.2", "--no-html", "--json", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    import json

    assert json.loads((tmp_path / "summary.json").read_text())["gain"] == 2.0
    for bad, key in (("controller.bogus=1", "controller.bogus"), ("controller.gain=abc", "controller.gain")):
        r = run_cli("simulate", "--set", bad, "--out", str(tmp_path / "x"))
        assert r.returncode == 2 and key in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_latin1_configuration_gives_one_line(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes("# caméra\n[noise]\nseed = 1\n".encode("latin-1"))
    r = run_cli("info", "--config", str(path))
    assert r.returncode == 2 and "not UTF-8 text" in r.stderr and len(r.stderr.strip().splitlines()) == 1


EXAMPLES = __import__("pathlib").Path(__file__).resolve().parents[2] / "examples" / "configs"


def test_a_single_camera_table_is_a_list_of_one_and_camera_tables_a_list():
    one = merge_and_validate({"camera": {"fx": 900.0}})
    assert len(one.cameras) == 1 and one.camera_settings.fx == 900.0 and one.camera_names == ("camera0",)
    assert one.camera_models == (one.camera,)
    two = load_config(EXAMPLES / "two_cameras.toml")
    assert two.camera_names == ("front", "side") and two.camera is two.camera_models[0]
    np.testing.assert_allclose(two.camera.X_WC.R, load_config().camera.X_WC.R)  # the first is today's default
    # 120 deg apart around the robot: the angle between the optical axes' horizontal parts.
    z0, z1 = (m.X_WC.R[:2, 2] / np.linalg.norm(m.X_WC.R[:2, 2]) for m in two.camera_models)
    assert np.degrees(np.arccos(z0 @ z1)) == pytest.approx(120.0)
    # --set camera.KEY changes camera 0, camera.K.KEY camera K; the template prints [[camera]] and reads back.
    moved = two.with_overrides(["camera.1.fx=800", "camera.rate_hz=25"])
    assert moved.cameras[1].fx == 800.0 and moved.cameras[0].rate_hz == 25.0 and moved.cameras[1].rate_hz == 50.0
    from legvision.models.config import config_template

    text = config_template(two.settings)
    assert text.splitlines().count("[[camera]]") == 2
    path = __import__("pathlib").Path(__import__("tempfile").mkdtemp()) / "two.toml"
    path.write_text(text)
    assert load_config(path).settings == two.settings


def test_explicit_rotation_between_the_legs():
    cfg = load_config(EXAMPLES / "between_legs.toml")
    np.testing.assert_allclose(cfg.camera.X_WC.R, np.eye(3))
    assert cfg.camera.X_WC.p[2] < 0


@pytest.mark.parametrize(
    "user, message",
    [
        ({"camera": []}, "at least one camera"),
        ({"camera": [{"name": "a"}, {"name": "a", "position": [0.0, 1.0, 0.35]}]}, "two cameras are named 'a'"),
        ({"camera": [{}, {"name": "camera0"}]}, "two cameras are named 'camera0'"),
        ({"camera": {"rotation": [1, 0, 0, 0, 1, 0, 0, 0, 1.1], "position": [0, 0, -0.15]}}, "camera.rotation: not a rotation"),
        ({"camera": {"rotation": [1, 0, 0, 0, 1, 0, 0, 0, -1], "position": [0, 0, -0.15]}}, "camera.rotation: not a rotation"),
        ({"camera": [{}, {"fx": "x"}]}, "camera[1].fx: expected a number"),
        ({"camera": [{}, {"phase_s": 0.03}]}, "phase_s (0.03 s) must be less than one period"),
        ({"camera": {"2.fx": 3.0}}, "camera.2.fx: there are 1 camera(s)"),
    ],
)
def test_bad_camera_lists_name_the_cause(user, message):
    with pytest.raises(ConfigError) as exc:
        merge_and_validate(user)
    assert message in str(exc.value)


def test_cli_duplicate_camera_names_give_one_line(tmp_path):
    path = tmp_path / "dup.toml"
    path.write_text('[[camera]]\nname = "a"\n[[camera]]\nname = "a"\nposition = [0.0, 1.0, 0.35]\n')
    r = run_cli("info", "--config", str(path))
    assert r.returncode == 2 and "two cameras are named 'a'" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_trajectory_and_qp_law_settings_are_read_and_checked():
    from legvision.models.config import load_config as load

    cfg = load(overrides=["controller.law=qp", "trajectory.path=geodesic",
                          "trajectory.via_points=[[0, 0, 0.05, 0, 0, 0]]", "trajectory.times=[2.0, 5.0]"])
    assert cfg.controller.law == "qp" and cfg.trajectory.via_points == ((0.0, 0.0, 0.05, 0.0, 0.0, 0.0),)
    with pytest.raises(ConfigError, match=r"trajectory.via_points\[0\]: expected \[x, y, z, roll, pitch, yaw\]"):
        load(overrides=["trajectory.via_points=[[0, 0, 0.05]]"])
    with pytest.raises(ConfigError, match="trajectory.times: expected 2 times"):
        load(overrides=["trajectory.via_points=[[0, 0, 0.05, 0, 0, 0]]", "trajectory.times=[5.0]"])
    with pytest.raises(ConfigError, match="controller.law: expected one of"):
        load(overrides=["controller.law=fast"])
    with pytest.raises(ConfigError, match="controller.stroke_margin"):
        load(overrides=["controller.stroke_margin=0.08"])
