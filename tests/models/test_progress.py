"""The progress bar is drawn on stderr only when it is a terminal and progress is wanted."""
import io

import pytest

from legvision.models import progress


class _Terminal(io.StringIO):
    def isatty(self):
        return True


@pytest.mark.parametrize("tty, enabled, drawn", [(True, True, True), (True, False, False), (False, True, False)])
def test_drawn_only_on_a_terminal_when_enabled(monkeypatch, tty, enabled, drawn):
    err = _Terminal() if tty else io.StringIO()
    monkeypatch.setattr(progress.sys, "stderr", err)
    bar = progress.progress_bar(4, "runs", enabled)
    assert bar.disable is (not drawn)
    bar.update(2)
    bar.close()
    assert ("runs" in err.getvalue()) is drawn
    if drawn:
        assert "2/4" in err.getvalue()


def test_enabled_by_default_on_a_terminal(monkeypatch):
    monkeypatch.setattr(progress.sys, "stderr", _Terminal())
    assert not progress.progress_bar(3, "x").disable
