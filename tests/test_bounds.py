"""The limits on input size: 2,000 joints, 256 deep, and the reader's early refusals.

At each bound the core reads and blends; just past it, the reader refuses while it reads the
hierarchy (naming the file and line, before the motion is read) and the blend refuses a clip
made any other way before any work. A file that is not BVH is refused at its first chunk.
The blends at the bounds run in a subprocess that reports its time and peak memory.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import pca_blend.core.io.bvh as bvh
import pca_blend.core.method.pair as pair_module
from bounds_rigs import big_rig, flat_hierarchy, many_legs, nested_hierarchy
from conftest import ROOT, SAMPLE_DIR
from fuzz_generated import random_skeleton
from pca_blend.core.errors import PcaBlendError
from pca_blend.core.io.bvh import format_bvh, parse_bvh, read_bvh
from pca_blend.core.method.blend import BlendSettings, blend_clips
from pca_blend.core.motion.clip import MAX_JOINT_DEPTH, MAX_JOINTS, MAX_VALUE, Skeleton, check_skeleton_bounds
from pca_blend.core.motion.roots import ancestors

JOINTS_MESSAGE = (r"joint 'J2000' is joint number 2,001: pca_blend reads at most 2,000 joints "
                  r"\(a full body-and-face game rig has about 1,100\)")
DEPTH_MESSAGE = r"joint 'J256' is nested 257 joints deep \(in joint 'J255'\): pca_blend reads hierarchies at most 256"
# The promise of the README: at the bounds, a blend within these (README, "Safety").
SECONDS_AT_THE_BOUND = 60.0
MEGABYTES_AT_THE_BOUND = 4096.0


@pytest.fixture(scope="module")
def walks():
    return read_bvh(SAMPLE_DIR / "walk_a.bvh"), read_bvh(SAMPLE_DIR / "walk_b.bvh")


def _write(tmp_path, name: str, text: str):
    path = tmp_path / name
    path.write_text(text)
    return path


# --- the reader at and past the bounds -----------------------------------------------------


def test_the_bounds_are_as_documented():
    assert (MAX_JOINTS, MAX_JOINT_DEPTH) == (2000, 256)


def test_the_reader_takes_2000_joints_and_256_deep(tmp_path):
    flat = read_bvh(_write(tmp_path, "flat.bvh", flat_hierarchy(MAX_JOINTS)))
    assert len(flat.skeleton.joints) == MAX_JOINTS and flat.skeleton.nesting() == (2, "J1")
    deep = read_bvh(_write(tmp_path, "deep.bvh", nested_hierarchy(MAX_JOINT_DEPTH)))
    assert deep.skeleton.nesting() == (MAX_JOINT_DEPTH, f"J{MAX_JOINT_DEPTH - 1}")


def test_joint_2001_is_refused_naming_the_file_and_its_line(tmp_path):
    text = flat_hierarchy(MAX_JOINTS + 1)
    path = _write(tmp_path, "wide.bvh", text)
    line = next(i for i, row in enumerate(text.split("\n"), start=1) if row == "JOINT J2000")
    with pytest.raises(PcaBlendError) as caught:
        read_bvh(path)
    assert re.fullmatch(rf"{re.escape(str(path))}:{line}: {JOINTS_MESSAGE}", str(caught.value))


def test_nesting_257_deep_is_refused_naming_the_file_and_its_line(tmp_path):
    text = nested_hierarchy(MAX_JOINT_DEPTH + 1)
    path = _write(tmp_path, "deep.bvh", text)
    line = next(i for i, row in enumerate(text.split("\n"), start=1) if row == "JOINT J256")
    with pytest.raises(PcaBlendError, match=rf"^{re.escape(str(path))}:{line}: {DEPTH_MESSAGE} joints deep$"):
        read_bvh(path)


@pytest.mark.parametrize("text", [flat_hierarchy(10_001), nested_hierarchy(2000)], ids=["10,001 joints", "2,000 deep"])
def test_the_files_of_the_issue_are_refused_in_their_hierarchy(text, tmp_path, monkeypatch):
    """The issue's 1.45 MB file of 10,001 joints ran 8 minutes; 2,000 nested joints 2.4."""
    read = _count_bytes_read(monkeypatch)
    with pytest.raises(PcaBlendError, match="pca_blend reads"):
        read_bvh(_write(tmp_path, "big.bvh", text))
    assert read[0] < len(text.encode()) // 2  # refused before the rest of the hierarchy was read


def _count_bytes_read(monkeypatch) -> list[int]:
    """Count the bytes the reader takes from its files (a one-item list, updated)."""
    read = [0]
    real_open = open

    class Counting:
        def __init__(self, handle):
            self.handle = handle

        def read(self, size=-1):
            data = self.handle.read(size)
            read[0] += len(data)
            return data

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.handle.close()

    monkeypatch.setattr(bvh, "open", lambda path, mode="r", *a, **k: Counting(real_open(path, mode, *a, **k)),
                        raising=False)
    monkeypatch.setattr(bvh, "_CHUNK_BYTES", 4096)
    return read


def test_a_hierarchy_past_the_limit_is_refused_before_the_motion_is_read(tmp_path, monkeypatch):
    """A 1 GB file whose hierarchy passes the limit: the rest (zeros, never written to disk)
    is never read; had it been, it would be refused for its NUL characters."""
    path = _write(tmp_path, "huge.bvh", flat_hierarchy(MAX_JOINTS + 1).split("MOTION")[0])
    size = path.stat().st_size
    with open(path, "r+b") as handle:
        handle.truncate(1 << 30)
    read = _count_bytes_read(monkeypatch)
    with pytest.raises(PcaBlendError, match=JOINTS_MESSAGE):
        read_bvh(path)
    assert read[0] <= size + 4096


def test_a_file_of_zeros_is_refused_at_its_first_chunk(tmp_path, monkeypatch):
    path = tmp_path / "zeros.bvh"
    with open(path, "wb") as handle:
        handle.truncate(1 << 30)  # 1 GB, sparse
    read = _count_bytes_read(monkeypatch)
    with pytest.raises(PcaBlendError, match=r"not a text file \(it holds NUL characters"):
        read_bvh(path)
    assert read[0] == 4096


@pytest.mark.parametrize("start, message", [
    (b"", r"not a text file \(it holds NUL characters"),
    (b"\xff" * 4096, r"not a text file \(bad byte at offset 0\)"),
], ids=["zeros", "0xff bytes"])
def test_a_1_gb_file_that_is_not_bvh_is_refused_with_little_memory(start, message, tmp_path):
    """In a subprocess, for its peak memory: the issue's 1 GB of zeros reached 2.3 GB."""
    path = tmp_path / "junk.bvh"
    with open(path, "wb") as handle:
        handle.write(start)
        handle.truncate(1 << 30)  # the rest zeros, sparse on disk
    report = _run_measured(f"""
        try:
            read_bvh({str(path)!r})
            outcome = "read"
        except PcaBlendError as error:
            outcome = str(error)
    """)
    assert re.search(message, report["outcome"])
    assert report["peak_mb"] - report["start_mb"] < 64, report


def test_a_line_longer_than_any_bvh_line_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(bvh, "MAX_LINE_CHARACTERS", 10_000)
    monkeypatch.setattr(bvh, "_CHUNK_BYTES", 1024)
    path = tmp_path / "one_line.bvh"
    path.write_text("HIERARCHY\n" + "x" * 50_000)
    with pytest.raises(PcaBlendError, match=rf"^{re.escape(str(path))}:2: the line is longer than 10,000 characters"):
        read_bvh(path)


# --- reading in chunks and blocks gives the same as reading whole ---------------------------


@pytest.mark.parametrize("chunk", [1, 2, 3, 7, 64, 1 << 20])
def test_any_chunk_size_reads_the_same_clip(chunk, tmp_path, monkeypatch):
    text = (SAMPLE_DIR / "walk_a.bvh").read_text()
    # CRLF, CR and LF mixed, and a byte order mark: each line end may fall across chunks.
    lines = text.split("\n")
    mixed = "\ufeff" + "".join(line + ("\r\n", "\r", "\n")[i % 3] for i, line in enumerate(lines))
    path = tmp_path / "mixed.bvh"
    path.write_bytes(mixed.encode())
    expected = parse_bvh(text)
    monkeypatch.setattr(bvh, "_CHUNK_BYTES", chunk)
    clip = read_bvh(path)
    np.testing.assert_array_equal(clip.motion, expected.motion)
    assert clip.skeleton.joint_names == expected.skeleton.joint_names


@pytest.mark.parametrize("chunk", [1, 5, 64])
def test_a_bad_byte_is_placed_by_its_offset_in_the_file_across_chunks(chunk, tmp_path, monkeypatch):
    data = (SAMPLE_DIR / "walk_a.bvh").read_bytes()
    rng = np.random.default_rng(chunk)
    monkeypatch.setattr(bvh, "_CHUNK_BYTES", chunk)
    for at in rng.integers(0, 3000, 20):
        # After a two-byte character, so that a chunk may end inside it.
        damaged = data[:at] + "é".encode() + b"\xe9" + data[at:]
        path = tmp_path / "latin1.bvh"
        path.write_bytes(damaged)
        with pytest.raises(PcaBlendError, match=rf"bad byte at offset {at + 2}\)$"):
            read_bvh(path)


def test_a_truncated_character_at_the_end_is_a_bad_byte(tmp_path, monkeypatch):
    monkeypatch.setattr(bvh, "_CHUNK_BYTES", 3)
    path = tmp_path / "cut.bvh"
    path.write_bytes(b"HIERARCHY\n\xc3")
    with pytest.raises(PcaBlendError, match=r"bad byte at offset 10\)$"):
        read_bvh(path)


def test_motion_in_small_blocks_reads_the_same_and_names_a_bad_value_on_its_line(monkeypatch):
    text = (SAMPLE_DIR / "walk_b.bvh").read_text()
    whole = parse_bvh(text)
    monkeypatch.setattr(bvh, "_BLOCK_VALUES", 7 * whole.skeleton.channel_count)
    np.testing.assert_array_equal(parse_bvh(text).motion, whole.motion)
    lines = text.split("\n")
    first_frame = next(i for i, line in enumerate(lines) if line.startswith("Frame Time")) + 1
    line = first_frame + 200  # in the 29th block
    words = lines[line].split()
    words[7] = "nan"
    lines[line] = " ".join(words)
    with pytest.raises(PcaBlendError, match=rf"^<text>:{line + 1}: .*expected a finite number, found 'nan'"):
        parse_bvh("\n".join(lines))


# --- the skeleton's tables ---------------------------------------------------------------------


def test_skeleton_tables_agree_with_searching_the_joints():
    rng = np.random.default_rng(4)
    for _ in range(40):
        skeleton = random_skeleton(rng)
        joints = skeleton.joints
        for index, joint in enumerate(joints):
            assert skeleton.joint_index(joint.name) == index
            start = sum(len(j.channels) for j in joints[:index])
            assert skeleton.channel_columns(index) == list(range(start, start + len(joint.channels)))
            assert skeleton.children_of(index) == tuple(i for i, j in enumerate(joints) if j.parent == index)
            assert skeleton.depth_of(index) == len(ancestors(skeleton, index))
        deepest = max(range(len(joints)), key=lambda i: (len(ancestors(skeleton, i)), -i))
        assert skeleton.nesting() == (len(ancestors(skeleton, deepest)) + 1, joints[deepest].name)
        kinds = [c for j in joints for c in j.channels]
        assert skeleton.rotation_columns().tolist() == [i for i, c in enumerate(kinds) if c.endswith("rotation")]
    with pytest.raises(KeyError):
        skeleton.joint_index("no such joint")
    assert Skeleton(()).nesting() == (0, "")


def test_the_first_of_two_joints_of_one_name_is_found():
    skeleton = parse_bvh(flat_hierarchy(3)).skeleton
    twice = Skeleton(skeleton.joints + (skeleton.joints[1],))
    assert twice.joint_index("J1") == 1


def test_columns_returned_are_the_callers_to_change():
    skeleton = parse_bvh(flat_hierarchy(3)).skeleton
    skeleton.rotation_columns()[0] = 99
    assert skeleton.rotation_columns()[0] == 0


# --- the blend at and past the bounds ---------------------------------------------------------


@pytest.mark.parametrize("shape", ["wide", "deep"])
def test_a_clip_past_the_bounds_is_refused_before_any_work(shape, walks, monkeypatch):
    walk_a, walk_b = walks
    if shape == "wide":
        clip_a, clip_b = big_rig(walk_a, MAX_JOINTS + 1), big_rig(walk_b, MAX_JOINTS + 1)
        message = r"^clip A \(.*walk_a\.bvh\): the skeleton has 2,001 joints: pca_blend takes at most 2,000"
    else:
        clip_a, clip_b = big_rig(walk_a, 400, MAX_JOINT_DEPTH + 1), big_rig(walk_b, 400, MAX_JOINT_DEPTH + 1)
        message = r"^clip A \(.*walk_a\.bvh\): joint 'Extra0252' is nested 257 joints deep: .* at most 256 joints deep"

    def no_work(*args, **kwargs):
        raise AssertionError("the blend started work on a clip past the bounds")

    monkeypatch.setattr(pair_module, "layout_of", no_work)
    monkeypatch.setattr(pair_module, "check_same_layout", no_work)
    with pytest.raises(PcaBlendError, match=message):
        blend_clips(clip_a, clip_b)
    with pytest.raises(PcaBlendError, match=message.replace("A", "B", 1).replace("walk_a", "walk_b")):
        blend_clips(big_rig(walk_a, 30), clip_b)


def test_check_skeleton_bounds_passes_at_the_bounds(walks):
    check_skeleton_bounds(big_rig(walks[0], MAX_JOINTS).skeleton, "flat")
    check_skeleton_bounds(big_rig(walks[0], 300, MAX_JOINT_DEPTH).skeleton, "deep")


def test_the_rig_generator_builds_what_it_says(walks):
    flat = big_rig(walks[0], 50)
    assert len(flat.skeleton.joints) == 50 and flat.skeleton.nesting() == walks[0].skeleton.nesting()  # an arm
    deep = big_rig(walks[0], 300, 40)
    assert len(deep.skeleton.joints) == 300 and deep.skeleton.nesting() == (40, "Extra0035")
    again = parse_bvh(format_bvh(deep))
    np.testing.assert_allclose(again.motion, deep.motion, atol=1e-12)
    # The walk's own channels keep their values.
    for name in walks[0].skeleton.joint_names:
        own = walks[0].skeleton.channel_columns(walks[0].skeleton.joint_index(name))
        moved = deep.skeleton.channel_columns(deep.skeleton.joint_index(name))
        np.testing.assert_array_equal(deep.motion[:, moved], walks[0].motion[:, own])


def test_rotations_near_the_value_limit_blend_into_a_file_that_reads_back(walks):
    """B is put on A's branch and the result on the base's: next to the limit, a result could
    land a fraction of a turn past it, in a file the reader refuses."""
    walk_a, walk_b = walks
    motion = walk_b.motion.copy()
    column = int(walk_b.skeleton.rotation_columns()[7])
    motion[:, column] += np.deg2rad(MAX_VALUE - 200.0)  # the same rotations, 2,777 turns on
    near = walk_b.with_motion(motion)
    result = blend_clips(walk_a, near, BlendSettings(recipe="eq9"))
    degrees = np.rad2deg(result.clip.rotations)
    assert np.abs(degrees).max() <= MAX_VALUE
    again = parse_bvh(format_bvh(result.clip), source="result.bvh")
    assert np.isfinite(again.motion).all()


@pytest.mark.slow
def test_a_creature_of_many_legs_at_the_joint_bound_blends():
    """285 pairs of legs (1,996 joints): the feet search pairs ends without trying every pair."""
    clip_a, clip_b = many_legs(285, frame_count=40, seed=1), many_legs(285, frame_count=40, seed=2)
    result = blend_clips(clip_a, clip_b, BlendSettings(foot_lock=False))
    assert np.isfinite(result.clip.motion).all()


def _run_measured(code: str, timeout: float = 600.0) -> dict:
    """Run ``code`` in a fresh interpreter; its variable ``outcome`` and the process's time
    and peak memory (resource.getrusage) come back as a dict."""
    script = textwrap.dedent("""
        import json, resource, sys, time
        sys.path[:0] = [{root!r}, {tests!r}]
        import numpy
        from pca_blend.core.errors import PcaBlendError
        from pca_blend.core.io.bvh import read_bvh
        from pca_blend.core.method.blend import blend_clips
        start_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        clock = time.perf_counter()
    """).format(root=str(ROOT), tests=str(ROOT / "tests")) + textwrap.dedent(code) + textwrap.dedent("""
        print(json.dumps({"outcome": outcome, "seconds": time.perf_counter() - clock, "start_mb": start_mb,
                          "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
    """)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=timeout,
                            cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])


BLEND_AT_THE_BOUND = """
    import numpy as np
    from pathlib import Path
    from bounds_rigs import big_rig_text
    from pca_blend.core.io.bvh import format_bvh, parse_bvh, read_bvh
    from pca_blend.core.method.blend import blend_clips
    folder = Path({folder!r})
    walks = [read_bvh(Path({samples!r}) / name) for name in ("walk_a.bvh", "walk_b.bvh")]
    for seed, (walk, name) in enumerate(zip(walks, ("a.bvh", "b.bvh"))):
        (folder / name).write_text(big_rig_text(walk, {joints}, {depth}, seed=seed))
    del walks
    clock = time.perf_counter()  # from here: read, blend, write
    clip_a, clip_b = read_bvh(folder / "a.bvh"), read_bvh(folder / "b.bvh")
    result = blend_clips(clip_a, clip_b)
    again = parse_bvh(format_bvh(result.clip), source="result.bvh")
    outcome = dict(joints=len(clip_a.skeleton.joints), nesting=clip_a.skeleton.nesting()[0],
                   K=result.analysis.channel_count, finite=bool(np.isfinite(again.motion).all()))
"""


@pytest.mark.slow
@pytest.mark.parametrize("depth", [None, MAX_JOINT_DEPTH], ids=["2,000 joints", "2,000 joints 256 deep"])
def test_a_rig_at_the_bounds_reads_and_blends_within_the_promised_time_and_memory(depth, tmp_path):
    report = _run_measured(BLEND_AT_THE_BOUND.format(folder=str(tmp_path), samples=str(SAMPLE_DIR),
                                                     joints=MAX_JOINTS, depth=depth))
    outcome = report["outcome"]
    assert outcome == dict(joints=MAX_JOINTS, nesting=depth or 6, K=3 * MAX_JOINTS, finite=True)  # 6: an arm
    assert report["seconds"] < SECONDS_AT_THE_BOUND, report
    assert report["peak_mb"] < MEGABYTES_AT_THE_BOUND, report
