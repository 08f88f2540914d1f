"""Outputs never touch inputs and are always regular files; names too long and full disks are
found before any work (issue 8, rows "outputs are never compared with the inputs", "-o newdir/",
"output names of 230-239 characters", "a full disk is not seen"). Each batch case: exit status,
one line, the inputs' hashes before and after, nothing left in the output and temporary folders."""

import contextlib
import json
import os
import subprocess
from pathlib import Path

import pytest

from pca_blend.core.errors import PcaBlendError
from pca_blend.core.io.atomic import check_free_space, check_writable, staged_outputs
from pca_blend.core.io.paths import check_outputs_apart, same_file
from safety_helpers import Workspace, assert_one_line_error

pytestmark = pytest.mark.blender

OUTPUT_FLAGS = ("-o", "--report", "--save-blend", "--preview")


@pytest.fixture
def work(tmp_path):
    return Workspace(tmp_path)


def _args(work, flag, target, *, output=None):
    """A run whose ``flag`` output is ``target`` (the BVH goes to the output folder otherwise)."""
    args = [work.a, work.b, "-o", output or work.out / "out.bvh", "--force"]
    if flag == "-o":
        args[3] = target
    else:
        args += [flag, target]
    return args


def _input_as_output(work, form):
    """B named as an output in one of the ways that reach the same file."""
    if form == "same":
        return work.b
    if form == "dot":
        return "./in/walk_b.bvh"  # relative to the command's folder
    if form == "dotdot":
        return work.inputs / ".." / "in" / "walk_b.bvh"
    if form == "symlink":
        (work.inputs / "link.bvh").symlink_to(work.b)
        return work.inputs / "link.bvh"
    if form == "hardlink":
        os.link(work.b, work.inputs / "hard.bvh")
        return work.inputs / "hard.bvh"
    raise ValueError(form)


@pytest.mark.parametrize("form", ["same", "dot", "dotdot", "symlink", "hardlink"])
@pytest.mark.parametrize("flag", OUTPUT_FLAGS)
def test_an_output_that_is_an_input_is_refused_before_any_work_even_with_force(work, flag, form):
    target = _input_as_output(work, form)
    before = work.hashes()
    result = work.run(_args(work, flag, target))
    assert_one_line_error(result, f"{flag} ", "is the input B", "must never replace an input")
    assert work.hashes() == before
    assert work.left_in_out() == [] and work.left_in_tmp() == []


def test_input_a_as_the_blend_output_is_refused(work):
    before = work.hashes()
    result = work.run(_args(work, "--save-blend", work.a))
    assert_one_line_error(result, "is the input A")
    assert work.hashes() == before and work.left_in_out() == [] and work.left_in_tmp() == []


def test_two_outputs_that_are_one_file_through_a_hard_link_are_refused(work):
    (work.out / "r.json").write_text("mine")
    os.link(work.out / "r.json", work.out / "p.svg")
    result = work.run(_args(work, "--report", work.out / "r.json") + ["--preview", work.out / "p.svg"])
    assert_one_line_error(result, "--report and --preview are one file")
    assert (work.out / "r.json").read_text() == "mine"
    assert work.left_in_out() == ["p.svg", "r.json"] and work.left_in_tmp() == []


@pytest.mark.parametrize("exists", [False, True])
def test_an_output_name_ending_in_a_slash_is_refused_and_writes_no_file_of_that_name(work, exists):
    if exists:
        (work.out / "newdir").mkdir()
    result = work.run([work.a, work.b, "-o", f"{work.out}/newdir/"])
    assert_one_line_error(result, "newdir/", "names a folder")
    assert work.left_in_out() == (["newdir"] if exists else [])
    assert not (work.out / "newdir").is_file()
    assert work.left_in_tmp() == []


@pytest.mark.parametrize("flag", OUTPUT_FLAGS)
def test_a_device_output_is_refused_even_with_force_and_stays_a_device(work, flag):
    result = work.run(_args(work, flag, "/dev/null"))
    assert_one_line_error(result, "'/dev/null'", "a device, not a regular file")
    assert Path("/dev/null").is_char_device()
    assert work.left_in_out() == [] and work.left_in_tmp() == []


def test_a_fifo_output_is_refused_without_opening_it(work):
    fifo = work.out / "pipe.bvh"
    os.mkfifo(fifo)
    result = work.run(_args(work, "-o", fifo), timeout=60)  # opening it would wait for a reader for ever
    assert_one_line_error(result, "a FIFO (named pipe), not a regular file")
    assert fifo.is_fifo() and work.left_in_out() == ["pipe.bvh"] and work.left_in_tmp() == []


@pytest.mark.parametrize("target", ["folder", "link to a folder", "link to a device"])
def test_an_output_that_is_or_leads_to_a_folder_or_device_is_refused(work, target):
    path = work.out / "out.bvh"
    if target == "folder":
        path.mkdir()
    elif target == "link to a folder":
        path.symlink_to(work.inputs)
    else:
        path.symlink_to("/dev/null")
    result = work.run(_args(work, "-o", path))
    assert_one_line_error(result, "out.bvh")
    assert os.path.lexists(path) and work.left_in_tmp() == []


def _name(length: int, suffix: str) -> str:
    return "n" * (length - len(suffix)) + suffix


@pytest.mark.parametrize("length", [230, 239, 255])
def test_long_output_names_up_to_the_file_systems_limit_are_written(work, length):
    bvh, report = work.out / _name(length, ".bvh"), work.out / _name(length, ".json")
    result = work.run([work.a, work.b, "-o", bvh, "--report", report])
    assert result.returncode == 0, result.stderr
    assert json.loads(report.read_text())["K"] == 60
    assert work.left_in_out() == sorted([bvh.name, report.name]) and work.left_in_tmp() == []


@pytest.mark.parametrize("flag, length", [("-o", 256), ("--report", 256), ("--preview", 300),
                                          ("--save-blend", 255)])  # Blender saves through "NAME@"
def test_an_output_name_too_long_for_the_file_system_is_refused_before_any_work(work, flag, length):
    target = work.out / _name(length, ".blend" if flag == "--save-blend" else ".out")
    before = work.hashes()
    result = work.run(_args(work, flag, target))
    assert_one_line_error(result, "File name too long", target.name[-20:])
    assert work.hashes() == before and work.left_in_out() == [] and work.left_in_tmp() == []


def test_a_blend_name_one_byte_shorter_is_saved(work):
    blend = work.out / _name(254, ".blend")
    result = work.run([work.a, work.b, "-o", work.out / "out.bvh", "--save-blend", blend])
    assert result.returncode == 0, result.stderr
    assert blend.stat().st_size > 0 and work.left_in_out() == sorted(["out.bvh", blend.name])


@contextlib.contextmanager
def small_disk(folder: Path, size: str):
    """A tmpfs of ``size`` mounted at ``folder`` (skips where this user cannot mount)."""
    folder.mkdir(exist_ok=True)
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)],
                             capture_output=True, text=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a small file system here: {mounted.stderr.strip()}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=True)


def test_a_disk_too_full_for_the_outputs_is_found_before_the_import(work):
    with small_disk(work.root / "small", "600k") as disk:
        before = work.hashes()
        result = work.run([work.a, work.b, "-o", disk / "out.bvh", "--report", disk / "r.json"])
        line = assert_one_line_error(result, "out.bvh", "r.json", "not enough free space", before_any_work=False)
        assert "] import" not in result.stderr, line  # after reading the inputs, before Blender's work
        assert work.hashes() == before and sorted(os.listdir(disk)) == [] and work.left_in_tmp() == []


def test_a_disk_that_fills_up_while_writing_gives_a_message_naming_the_file(tmp_path):
    with small_disk(tmp_path / "small", "64k") as disk:
        with pytest.raises(PcaBlendError) as caught:
            with staged_outputs() as staged:
                staged.write_text(disk / "big.json", "x" * 1_000_000)
        assert str(caught.value) == f"'{disk}/big.json': cannot write: No space left on device"
        assert os.listdir(disk) == []


def test_free_space_is_checked_per_file_system_against_the_sum_of_its_outputs(tmp_path):
    with small_disk(tmp_path / "small", "1m") as disk:
        check_free_space({str(disk / "a.bvh"): 400_000, str(disk / "b.json"): 400_000})
        with pytest.raises(PcaBlendError, match=r"'.*a\.bvh', '.*b\.json': not enough free space"):
            check_free_space({str(disk / "a.bvh"): 600_000, str(disk / "b.json"): 600_000})
        check_free_space({str(disk / "a.bvh"): 600_000, str(tmp_path / "b.json"): 600_000})


def test_an_oserror_without_a_file_name_makes_a_message_without_an_empty_name():
    from pca_blend.cli import error_line

    assert error_line(OSError(28, "No space left on device")) == "No space left on device"
    assert error_line(OSError(28, "No space left on device", "r.json")) == "'r.json': No space left on device"


def test_same_file_sees_links_and_spellings_of_one_path(tmp_path):
    original = tmp_path / "a.bvh"
    original.write_text("x")
    os.link(original, tmp_path / "hard.bvh")
    (tmp_path / "soft.bvh").symlink_to(original)
    assert same_file(original, tmp_path / "hard.bvh") and same_file(original, tmp_path / "soft.bvh")
    assert same_file(original, tmp_path / "sub" / ".." / "a.bvh")
    assert not same_file(original, tmp_path / "b.bvh")
    check_outputs_apart({"A": original}, {"-o": tmp_path / "b.bvh"})


@pytest.mark.parametrize("length, ok", [(255, True), (256, False)])
def test_check_writable_tries_the_real_name_and_leaves_nothing(tmp_path, length, ok):
    path = tmp_path / ("x" * length)
    if ok:
        check_writable(path, force=False)
    else:
        with pytest.raises(PcaBlendError, match="File name too long"):
            check_writable(path, force=False)
    assert list(tmp_path.iterdir()) == []
