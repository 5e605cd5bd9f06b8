"""In-process runs of `legvision` commands for the analysis tests."""
from legvision.cli.main import main


def run(args, capsys):
    """(exit code, stdout, stderr) of `legvision *args`."""
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def assert_one_line_error(command, args, message, tmp_path, capsys):
    """Bad input: exit 2, one line naming the cause on stderr, no output folder written."""
    code, _, err = run([command, "--out", str(tmp_path / "o"), *args], capsys)
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
