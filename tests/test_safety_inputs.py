"""Inputs are checked before they are read, the same in batch and panel (issue 8, rows "the
Import operator accepts special files", "--frames has no upper bound", "a 1 GB sparse file of
zeros reached 2.3 GB before it was refused")."""

import json
import os

import pytest

from pca_blend.core.errors import PcaBlendError
from pca_blend.core.io.inputs import MAX_FRAMES, MAX_INPUT_BYTES, check_input_file
from safety_helpers import Workspace, assert_one_line_error

pytestmark = pytest.mark.blender


@pytest.fixture
def work(tmp_path):
    return Workspace(tmp_path)


def _special(work, kind):
    """A file that is no BVH text: the path, and the message's words."""
    if kind == "fifo":
        path = work.inputs / "pipe.bvh"
        os.mkfifo(path)
        return path, "is a FIFO (named pipe), not a regular file"
    if kind == "zero device":
        return "/dev/zero", "'/dev/zero': is a device, not a regular file"
    if kind == "folder":
        (work.inputs / "folder.bvh").mkdir()
        return work.inputs / "folder.bvh", "is a folder, not a BVH file"
    if kind == "over 2 GiB":
        path = work.inputs / "huge.bvh"
        with open(path, "wb") as handle:  # sparse: takes no room on the disk
            handle.truncate(MAX_INPUT_BYTES + 1)
        return path, "is 2,147,483,649 bytes; pca_blend reads BVH files of at most 2,147,483,648 bytes"
    if kind == "1 GB of zeros":
        path = work.inputs / "zeros.bvh"
        with open(path, "wb") as handle:
            handle.truncate(10**9)
        return path, "not a text file (it holds NUL characters"
    raise ValueError(kind)


SPECIAL = ["fifo", "zero device", "folder", "over 2 GiB", "1 GB of zeros"]


@pytest.mark.parametrize("kind", SPECIAL)
@pytest.mark.parametrize("label", ["A", "B"])
def test_the_batch_command_refuses_a_special_or_huge_input_before_reading_it(work, kind, label):
    path, words = _special(work, kind)
    inputs = [path, work.b] if label == "A" else [work.a, path]
    before = {p: os.stat(p).st_mtime_ns for p in (work.a, work.b)}
    result = work.run([*inputs, "-o", work.out / "out.bvh"], timeout=60)  # a FIFO read would block for ever
    assert_one_line_error(result, words)
    assert {p: os.stat(p).st_mtime_ns for p in (work.a, work.b)} == before
    assert work.left_in_out() == [] and work.left_in_tmp() == []


@pytest.mark.parametrize("kind", SPECIAL)
def test_the_import_operator_refuses_a_special_or_huge_file_and_adds_nothing(scene, work, kind, bpy_module):
    path, words = _special(work, kind)
    with pytest.raises(RuntimeError) as caught:
        bpy_module.ops.pca_blend.import_pair(filepath_a=str(path), filepath_b=str(work.b))
    assert words in str(caught.value) and "unexpectedly" not in str(caught.value)
    assert len(str(caught.value).strip().removeprefix("Error: ")) <= 300
    assert not bpy_module.data.objects and not bpy_module.data.armatures and not bpy_module.data.actions


def test_the_operators_report_is_cut_to_300_characters_keeping_what_went_wrong(scene, work, bpy_module):
    folder = work.inputs
    for _ in range(6):  # a path of about 600 characters
        folder = folder / ("d" * 99)
    folder.mkdir(parents=True)
    broken = folder / "broken.bvh"
    broken.write_text(work.b.read_text().replace("OFFSET", "OFSET", 1))
    with pytest.raises(RuntimeError) as caught:
        bpy_module.ops.pca_blend.import_pair(filepath_a=str(broken), filepath_b=str(work.b))
    message = str(caught.value).strip().removeprefix("Error: ")
    assert len(message) == 300 and "…" in message
    assert message.endswith("expected 'OFFSET', found 'OFSET'"), message


def test_check_input_file_accepts_a_link_to_a_regular_file(tmp_path, samples):
    (tmp_path / "link.bvh").symlink_to(samples[0])
    check_input_file(tmp_path / "link.bvh")
    with pytest.raises(PcaBlendError, match="no such file"):
        check_input_file(tmp_path / "missing.bvh")


@pytest.mark.parametrize("frames", ["100001", "1000000000", str(10**18)])
def test_frames_above_the_bound_are_one_line_before_any_work(work, frames):
    result = work.run([work.a, work.b, "-o", work.out / "out.bvh", "--frames", frames])
    assert_one_line_error(result, "--frames must be at most 100,000", f"got {int(frames):,}")
    assert work.left_in_out() == [] and work.left_in_tmp() == []


def test_frames_in_scientific_notation_are_one_line(work):
    result = work.run([work.a, work.b, "-o", work.out / "out.bvh", "--frames", "1e18"])
    assert_one_line_error(result, "--frames: invalid int value: '1e18'")


def test_frames_at_the_bound_blend(work):
    result = work.run([work.a, work.b, "-o", work.out / "out.bvh", "--report", work.out / "r.json",
                       "--frames", str(MAX_FRAMES), "--align", "resample", "--no-foot-lock"])
    assert result.returncode == 0, result.stderr
    report = json.loads((work.out / "r.json").read_text())
    assert report["frame_count"] == MAX_FRAMES and report["result_frame_count"] == 240
    assert work.left_in_tmp() == []


def test_the_panels_frames_stop_at_the_bound(scene):
    settings = scene.pca_blend
    settings.frame_count = 2_000_000
    assert settings.frame_count == MAX_FRAMES
