"""Atomic writing: the target is either the old file or the complete new one, never a part,
and no temporary file is left behind."""

import os
from pathlib import Path

import pytest

from pca_blend.core.io.atomic import check_writable, replace_atomic, staged_outputs, write_text_atomic
from pca_blend.core.io.messages import quote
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
    assert str(caught.value).startswith(quote(path))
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
    assert str(caught.value).startswith(quote(path))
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
    assert str(caught.value).startswith(quote(path))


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


def test_staged_outputs_replace_their_targets_together_and_leave_no_temporary_file(tmp_path):
    report, scene = tmp_path / "report.json", tmp_path / "scene.blend"
    report.write_text("old")
    with staged_outputs() as staged:
        staged.write_text(report, "new")
        fresh = Path(staged.fresh_path(scene))
        # In a private folder beside the target, under the target's own name.
        assert fresh.parent.parent == tmp_path and fresh.parent.name.startswith(f".pca_blend-{os.getpid()}-")
        assert fresh.name == "scene.blend" and (fresh.parent.stat().st_mode & 0o777) == 0o700
        assert not fresh.exists()  # so a writer such as Blender makes no backup of it
        fresh.write_text("saved")
        assert report.read_text() == "old"  # nothing replaced before the block ends
    assert report.read_text() == "new" and scene.read_text() == "saved"
    assert sorted(tmp_path.iterdir()) == [report, scene]


def test_a_failure_inside_the_block_keeps_every_target_and_removes_every_temporary_file(tmp_path):
    report = tmp_path / "report.json"
    report.write_text("old")
    with pytest.raises(RuntimeError):
        with staged_outputs() as staged:
            staged.write_text(report, "new")
            Path(staged.fresh_path(tmp_path / "scene.blend")).write_text("half")
            raise RuntimeError("writer failed")
    assert report.read_text() == "old"
    assert list(tmp_path.iterdir()) == [report]


def test_an_output_its_writer_never_wrote_is_an_error_and_nothing_is_replaced(tmp_path):
    report = tmp_path / "report.json"
    with pytest.raises(PcaBlendError, match="nothing was written"):
        with staged_outputs() as staged:
            staged.write_text(report, "new")
            staged.fresh_path(tmp_path / "scene.blend")
    assert list(tmp_path.iterdir()) == []
