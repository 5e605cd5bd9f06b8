"""The command-line entry point's contract: exit 130 and one line on Ctrl-C, exit 2 and one line on a user error."""
import pytest

from legvision.cli import info
from legvision.cli.main import main
from legvision.models.errors import CalibrationError


def test_ctrl_c_exits_130_with_one_line(monkeypatch, capsys):
    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(info, "run", interrupted)
    assert main(["info"]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("legvision info:") and "interrupted" in err[0]


@pytest.mark.parametrize("exc", [CalibrationError("six identical points"), FileNotFoundError(2, "No such file", "x.json")])
def test_user_errors_exit_2_with_one_line(monkeypatch, capsys, exc):
    def failing(args):
        raise exc

    monkeypatch.setattr(info, "run", failing)
    assert main(["info"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("legvision info: error: ")
