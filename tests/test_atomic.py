"""Atomic writing: the target is either the old file or the complete new one, never a part,
and no temporary file is left behind."""

import os
from pathlib import Path

import pytest

from pca_blend.core.io.atomic import atomic_output, check_writable, replace_atomic, write_text_atomic
from pca_blend.core.errors import PcaBlendError


def _fail(*args, **kwargs):
    raise OSError(28, "No space left on device")


def test_write_text_atomic_writes_the_text_byte_for_byte(tmp_path):
    path = tmp_path / "out.txt"
    write_text_atomic(path, "line one\nline two é\n")
    assert path.read_bytes() == "line one\nline two é\n".encode("utf-8")


def test_write_text_atomic_leaves_only_the_target(tmp_path):
    path = tmp_path / "out.txt"
    write_text_atomic(path, "x")
    assert list(tmp_path.iterdir()) == [path]


def test_existing_file_is_refused_without_force_and_untouched(tmp_path):
    path = tmp_path / "out.txt"
    path.write_text("precious")
    with pytest.raises(PcaBlendError, match="force") as caught:
        write_text_atomic(path, "new")
    assert str(caught.value).startswith(str(path))
    assert path.read_text() == "precious"
    assert list(tmp_path.iterdir()) == [path]


def test_force_replaces_an_existing_file(tmp_path):
    path = tmp_path / "out.txt"
    path.write_text("old")
    write_text_atomic(path, "new", force=True)
    assert path.read_text() == "new"


def test_failing_rename_leaves_no_temp_file_and_the_original_untouched(tmp_path, monkeypatch):
    path = tmp_path / "out.txt"
    path.write_text("precious")
    monkeypatch.setattr(os, "replace", _fail)
    with pytest.raises(PcaBlendError, match="No space left") as caught:
        write_text_atomic(path, "new", force=True)
    assert str(caught.value).startswith(str(path))
    assert path.read_text() == "precious"
    assert list(tmp_path.iterdir()) == [path]


def test_failing_flush_to_disk_leaves_no_temp_file_and_no_target(tmp_path, monkeypatch):
    path = tmp_path / "out.txt"
    monkeypatch.setattr(os, "fsync", _fail)
    with pytest.raises(PcaBlendError, match="No space left"):
        write_text_atomic(path, "new")
    assert list(tmp_path.iterdir()) == []


def test_check_writable_refuses_a_missing_folder(tmp_path):
    path = tmp_path / "nowhere" / "out.txt"
    with pytest.raises(PcaBlendError, match="does not exist") as caught:
        check_writable(path, force=True)
    assert str(caught.value).startswith(str(path))


def test_check_writable_refuses_a_file_as_folder(tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(PcaBlendError, match="is not a folder"):
        check_writable(tmp_path / "file" / "out.txt", force=True)


def test_check_writable_refuses_a_folder_as_target_even_with_force(tmp_path):
    with pytest.raises(PcaBlendError, match="is a folder"):
        check_writable(tmp_path, force=True)


def test_check_writable_accepts_a_new_file_or_force(tmp_path):
    path = tmp_path / "out.txt"
    check_writable(path, force=False)
    path.write_text("")
    check_writable(path, force=True)


def test_replace_atomic_failure_removes_the_temp_file(tmp_path, monkeypatch):
    temp = tmp_path / ".out.tmp"
    temp.write_text("new")
    path = tmp_path / "out.txt"
    path.write_text("old")
    monkeypatch.setattr(os, "replace", _fail)
    with pytest.raises(PcaBlendError):
        replace_atomic(temp, path)
    assert path.read_text() == "old"
    assert not temp.exists()


def test_atomic_output_yields_a_fresh_hidden_path_in_the_same_folder(tmp_path):
    path = tmp_path / "scene.blend"
    with atomic_output(path, suffix=".blend") as temp:
        temp = Path(temp)
        assert temp.parent == tmp_path
        assert temp.name.startswith(".") and temp.name.endswith(".blend")
        assert not temp.exists()  # so a writer such as Blender makes no backup of it
        temp.write_text("saved")
    assert path.read_text() == "saved"
    assert list(tmp_path.iterdir()) == [path]


def test_atomic_output_on_exception_removes_the_temp_and_keeps_the_target(tmp_path):
    path = tmp_path / "report.txt"
    path.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_output(path, force=True) as temp:
            Path(temp).write_text("half")
            raise RuntimeError("writer failed")
    assert path.read_text() == "old"
    assert list(tmp_path.iterdir()) == [path]


def test_atomic_output_refuses_an_existing_file_before_yielding(tmp_path):
    path = tmp_path / "report.txt"
    path.write_text("old")
    with pytest.raises(PcaBlendError, match="force"):
        with atomic_output(path):
            pytest.fail("must not yield")
    assert path.read_text() == "old"


def test_atomic_output_with_nothing_written_is_an_error(tmp_path):
    path = tmp_path / "report.txt"
    with pytest.raises(PcaBlendError, match="nothing was written"):
        with atomic_output(path):
            pass
    assert list(tmp_path.iterdir()) == []

