"""The atomic writers: a failed write leaves the previous file untouched and no temporary file behind."""
import os

import pytest

from legvision.models import io


@pytest.mark.parametrize("failing", ["replace", "fsync"])
def test_failed_write_keeps_the_old_file_and_removes_the_temporary(tmp_path, monkeypatch, failing):
    target = tmp_path / "summary.json"
    io.write_json_atomic(target, {"run": 1})
    before = target.read_text()

    def boom(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, failing, boom)
    with pytest.raises(OSError):
        io.write_json_atomic(target, {"run": 2})
    monkeypatch.undo()
    assert target.read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]


def test_written_file_has_normal_permissions(tmp_path):
    path = io.write_text_atomic(tmp_path / "a.txt", "x")
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def test_a_missing_nested_folder_is_created(tmp_path):
    target = tmp_path / "campaign" / "run 3" / "summary.json"
    io.write_json_atomic(target, {"run": 3})
    assert target.read_text() == io.to_json_text({"run": 3})
    assert sorted(p.name for p in target.parent.iterdir()) == ["summary.json"]  # no temporary left beside it
