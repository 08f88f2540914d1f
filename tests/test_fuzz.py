"""Nothing lost under bad input: mutated BVH files give one clear error, never a crash or a hang.

A deterministic fuzzer (seeded numpy, no other dependency) damages the bundled samples and,
with $PCA_BLEND_MOCAP_DIR set, two short real clips: truncation, non-finite and huge values,
wrong value counts, junk tokens, empty or one-frame motion, no rotation channels, a wrong
frame count, lost braces, duplicate joints, unknown channels, binary garbage, UTF-16, and
random token and line edits. Level 1 runs the core in-process on many cases: reading and
blending either succeed with finite motion that writes and reads back, or raise PcaBlendError
naming the file. Level 2 runs the batch command on a few cases: exit status 2, one error line
naming the file, no traceback, and no file left in the output folder.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import zlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, SAMPLE_DIR, mocap_dir
from fuzz_generated import _byte_edit, clip_bytes, damaged, edit_word, extra_joints_pair, pick, random_pair
from pca_blend.core.method.blend import blend_clips
from pca_blend.core.io.bvh import MAX_MAGNITUDE, format_bvh, parse_bvh, read_bvh
from pca_blend.core.motion.clip import MAX_FRAME_TIME, MIN_FRAME_TIME, Clip
from pca_blend.core.errors import PcaBlendError

# Short real clips on one skeleton (README of the mocap set), so each can be the other's partner.
REAL_PAIR = ("137_33_EDIT_LOOP.bvh", "142_08_EDIT_LOOP.bvh")
# Hang guards, not speed claims: a case takes well under a second, a command a few seconds;
# one that runs past these is stuck in a loop (without them the suite would never end).
CASE_SECONDS = 60.0
JUNK = ("1.2.3", "abc", "--", "1e", "0x10", "1e+", ".", "+", "1,5", "e5", "1_0", "٣", "３", "NULL", "\x00",
        "9" * 5000)
NON_FINITE = ("nan", "NaN", "inf", "-inf", "+inf", "Infinity", "1e999", "-1e999")
HUGE = ("1e308", "-1e300", "1e39", "-3.5e38", "1e7")
# Tokens for random edits: the file's own keywords and numbers as well as junk, so that some
# edits leave a file that still parses and reaches the blend.
HAVOC = (*JUNK, *NON_FINITE, *HUGE, "{", "}", "ROOT", "JOINT", "End", "Site", "OFFSET", "CHANNELS", "MOTION",
         "Frames:", "Frame", "Time:", "0", "1", "3", "6", "-1", "0.0", "Xrotation", "Zposition", "Hips")


# --- the files and their anatomy ----------------------------------------------------------


class Anatomy:
    """A BVH text as lines (line ends kept), with the lines and columns a mutation aims at."""

    def __init__(self, path: Path):
        self.path = path
        self.text = path.read_bytes().decode("utf-8")
        self.lines = self.text.splitlines(keepends=True)
        self.clip = read_bvh(path)
        words = [line.split() for line in self.lines]
        first = [w[0].lower() if w else "" for w in words]
        self.motion_line = first.index("motion")
        self.frames_line = self.motion_line + 1
        self.frame_time_line = self.motion_line + 2
        self.frame_lines = [i for i in range(self.frame_time_line + 1, len(self.lines)) if words[i]]
        self.offset_lines = [i for i in range(self.motion_line) if first[i] == "offset"]
        self.channel_lines = [i for i in range(self.motion_line) if first[i] == "channels"]
        self.joint_lines = [i for i in range(self.motion_line) if first[i] in ("root", "joint")]
        self.brace_lines = [i for i in range(self.motion_line) if first[i] in ("{", "}")]
        skeleton = self.clip.skeleton
        self.rotation_columns = skeleton.rotation_columns()
        self.position_columns = skeleton.position_columns()

    def with_line(self, lines: list[str], index: int, content: str) -> None:
        """Replace the content of ``lines[index]``, keeping its line end."""
        old = lines[index]
        ending = old[len(old.rstrip("\r\n")):]
        lines[index] = content + ending

    def degrees(self) -> np.ndarray:
        """The motion as the file holds it: rotations in degrees."""
        motion = self.clip.motion.copy()
        motion[:, self.rotation_columns] = np.rad2deg(motion[:, self.rotation_columns])
        return motion

    def with_motion(self, motion: np.ndarray, frame_time: str | None = None) -> bytes:
        """The file with other frame lines (``motion`` as the file holds it) and frame time."""
        lines = self.lines[:self.frame_time_line + 1]
        self.with_line(lines, self.frames_line, f"Frames: {len(motion)}")
        if frame_time is not None:
            self.with_line(lines, self.frame_time_line, f"Frame Time: {frame_time}")
        ending = lines[-1][len(lines[-1].rstrip("\r\n")):] or "\n"
        rows = [" ".join(repr(float(v)) for v in row) + ending for row in motion]
        return "".join(lines + rows).encode()

    def edit_words(self, index: int, edit) -> str:
        """The text with line ``index`` split into words, passed through ``edit`` and rejoined."""
        lines = list(self.lines)
        words = lines[index].split()
        self.with_line(lines, index, " ".join(edit(words)))
        return "".join(lines)


def _rng(*key) -> np.random.Generator:
    """A generator seeded by the case's name, so every run makes the same cases."""
    return np.random.default_rng(zlib.crc32(repr(key).encode()))


def truncate_bytes(anatomy: Anatomy, rng, count=10):
    data = anatomy.text.encode()
    cuts = sorted({int(c) for c in rng.integers(0, len(data), count)})
    return [(f"cut at byte {c}", data[:c]) for c in cuts]


def truncate_lines(anatomy: Anatomy, rng, count=8):
    # Half in the hierarchy, half in the motion, and the motion without its last frame.
    cuts = {*rng.integers(0, anatomy.motion_line + 3, count // 2),
            *rng.integers(anatomy.frame_lines[0], anatomy.frame_lines[-1], count // 2), anatomy.frame_lines[-1]}
    return [(f"first {c} lines", "".join(anatomy.lines[:c]).encode()) for c in sorted(int(c) for c in cuts)]


def _frame_value(anatomy: Anatomy, rng, value: str, columns=None):
    line = int(pick(rng, anatomy.frame_lines))
    column = int(pick(rng, columns if columns is not None else np.arange(anatomy.clip.skeleton.channel_count)))

    def edit(words):
        words[column] = value
        return words

    label = anatomy.clip.skeleton.channel_labels()[column]
    return f"{label} = {value!r} on line {line + 1}", anatomy.edit_words(line, edit).encode()


def _offset_value(anatomy: Anatomy, rng, value: str):
    line = int(pick(rng, anatomy.offset_lines))
    axis = int(rng.integers(1, 4))

    def edit(words):
        words[axis] = value
        return words

    return f"OFFSET[{axis - 1}] = {value!r} on line {line + 1}", anatomy.edit_words(line, edit).encode()


def non_finite_values(anatomy: Anatomy, rng):
    cases = [_frame_value(anatomy, rng, value) for value in NON_FINITE]
    return cases + [_offset_value(anatomy, rng, value) for value in ("nan", "-inf")]


def huge_values(anatomy: Anatomy, rng):
    cases = []
    for value in HUGE:
        cases.append(_frame_value(anatomy, rng, value, anatomy.rotation_columns))
        cases.append(_frame_value(anatomy, rng, value, anatomy.position_columns))
        cases.append(_offset_value(anatomy, rng, value))
    return cases


def wrong_value_counts(anatomy: Anatomy, rng, count=6):
    cases = []
    for index in range(count):
        line = int(pick(rng, anatomy.frame_lines))
        if index % 2:
            text = anatomy.edit_words(line, lambda words: words[:-1])
            cases.append((f"one value less on line {line + 1}", text.encode()))
        else:
            text = anatomy.edit_words(line, lambda words: [*words, "0.5"])
            cases.append((f"one value more on line {line + 1}", text.encode()))
    return cases


def junk_tokens(anatomy: Anatomy, rng):
    cases = [_frame_value(anatomy, rng, token) for token in JUNK]
    cases += [_offset_value(anatomy, rng, token) for token in JUNK[:6]]
    for token in ("abc", "-3", "2.5", "1e3", "9" * 5000):
        text = anatomy.edit_words(anatomy.frames_line, lambda words: [*words[:-1], token])
        cases.append((f"Frames: {token[:10]!r}", text.encode()))
    for token in ("abc", "0", "-0.01", "nan", "inf", "0x10", "1e", "1e-320", "1e300"):
        text = anatomy.edit_words(anatomy.frame_time_line, lambda words: [*words[:-1], token])
        cases.append((f"Frame Time: {token!r}", text.encode()))
    return cases


def _with_frames(anatomy: Anatomy, frame_lines: list[int], declared: int) -> str:
    lines = anatomy.lines[:anatomy.frame_time_line + 1] + [anatomy.lines[i] for i in frame_lines]
    anatomy.with_line(lines, anatomy.frames_line, f"Frames: {declared}")
    return "".join(lines)


def empty_and_one_frame(anatomy: Anatomy, rng):
    one = [int(pick(rng, anatomy.frame_lines))]
    return [("Frames: 0", _with_frames(anatomy, [], 0).encode()),
            ("exactly one frame", _with_frames(anatomy, one, 1).encode()),
            ("Frames: 0 but frame lines follow", _with_frames(anatomy, anatomy.frame_lines, 0).encode())]


def disagreeing_frame_counts(anatomy: Anatomy, rng):
    frames = len(anatomy.frame_lines)
    counts = {frames + 1, frames - 1, frames * 2, 1, int(rng.integers(2, frames - 1))}
    return [(f"Frames: {c} over {frames} lines", _with_frames(anatomy, anatomy.frame_lines, c).encode())
            for c in sorted(counts)]


def no_rotation_channels(anatomy: Anatomy, rng):
    """Every CHANNELS line keeps only its positions; frame lines keep only position columns."""
    lines = list(anatomy.lines)
    for index in anatomy.channel_lines:
        positions = [w for w in lines[index].split()[2:] if w.lower().endswith("position")]
        anatomy.with_line(lines, index, " ".join(["CHANNELS", str(len(positions)), *positions]))
    keep = anatomy.position_columns
    for index in anatomy.frame_lines:
        words = lines[index].split()
        anatomy.with_line(lines, index, " ".join(words[i] for i in keep))
    return [("positions only", "".join(lines).encode())]


def deleted_braces(anatomy: Anatomy, rng, count=6):
    cases = []
    for line in sorted({int(i) for i in rng.choice(anatomy.brace_lines, count, replace=False)}):
        lines = list(anatomy.lines)
        del lines[line]
        cases.append((f"line {line + 1} {anatomy.lines[line].strip()!r} deleted", "".join(lines).encode()))
    return cases


def duplicate_joint_names(anatomy: Anatomy, rng, count=3):
    names = anatomy.clip.skeleton.joint_names
    cases = []
    for _ in range(count):
        line = int(pick(rng, anatomy.joint_lines[1:]))
        own = anatomy.lines[line].split()[1]
        other = pick(rng, [n for n in names if n != own])
        text = anatomy.edit_words(line, lambda words: [words[0], other])
        cases.append((f"joint '{own}' renamed '{other}'", text.encode()))
    return cases


def unknown_channels(anatomy: Anatomy, rng):
    cases = []
    for name in ("Wrotation", "Xrot", "rotation", "Xposition2", "Xrotation,"):
        line = int(pick(rng, anatomy.channel_lines))

        def edit(words):
            words[int(rng.integers(2, len(words)))] = name
            return words

        cases.append((f"channel {name!r} on line {line + 1}", anatomy.edit_words(line, edit).encode()))
    text = anatomy.edit_words(anatomy.channel_lines[0], lambda words: ["CHANNELS", "7", *words[2:], "Xrotation"])
    cases.append(("seven channels", text.encode()))
    return cases


def encodings_and_garbage(anatomy: Anatomy, rng):
    data = anatomy.text.encode()
    at = int(rng.integers(len(data)))
    return [
        ("empty file", b""),
        ("only whitespace", b" \r\n\t\n"),
        ("UTF-16 with BOM", anatomy.text.encode("utf-16")),
        ("UTF-16-LE without BOM", anatomy.text.encode("utf-16-le")),
        ("Latin-1 byte", data[:at] + b"\xe9" + data[at:]),
        ("random bytes", rng.integers(0, 256, 4096, dtype=np.uint8).tobytes()),
        ("random bytes after the header", data[:len(data) // 3] + rng.integers(0, 256, 512, dtype=np.uint8).tobytes()),
        ("printable noise", bytes(rng.integers(32, 127, 2048, dtype=np.uint8))),
        ("NUL in a frame line", data[:at] + b"\x00" + data[at:]),
    ]


def token_havoc(anatomy: Anatomy, rng, count=30):
    """Random words replaced, deleted or inserted anywhere: many shapes of damage at once."""
    cases = []
    for case in range(count):
        lines = list(anatomy.lines)
        edits = int(rng.integers(1, 4))
        for _ in range(edits):
            # Half the edits land in the hierarchy, where they change the structure.
            index = int(rng.integers(anatomy.frame_time_line + 1) if rng.random() < 0.5
                        else pick(rng, anatomy.frame_lines))
            anatomy.with_line(lines, index, edit_word(rng, lines[index], HAVOC)[0])
        cases.append((f"havoc {case}", "".join(lines).encode()))
    return cases


def line_havoc(anatomy: Anatomy, rng, count=12):
    """Whole lines deleted, repeated or swapped."""
    cases = []
    for case in range(count):
        lines = list(anatomy.lines)
        i, j = (int(v) for v in rng.integers(0, len(lines), 2))
        action = case % 3
        if action == 0:
            del lines[i]
        elif action == 1:
            lines.insert(i, lines[j])
        else:
            lines[i], lines[j] = lines[j], lines[i]
        cases.append((f"{('delete', 'repeat', 'swap')[action]} lines {i + 1}, {j + 1}", "".join(lines).encode()))
    return cases


def valid_but_extreme(anatomy: Anatomy, rng):
    """Files the reader accepts that push the blend: values at the limit, no variance at all,
    gimbal lock, ±180° flips, two frames, extreme frame times, frames dropped."""
    motion, rotations = anatomy.degrees(), anatomy.rotation_columns
    column = int(pick(rng, rotations))
    cases = []

    def case(label, values, frame_time=None):
        cases.append((label, anatomy.with_motion(values, frame_time)))

    # Two turns inside the limit: B is put on A's branch, so a blend can pass the limit by a
    # fraction of a turn, and its file would not read back.
    near_limit = motion.copy()
    near_limit[:, column] = MAX_MAGNITUDE - 720.0
    case("a rotation two turns inside the limit throughout", near_limit)
    spike = motion.copy()
    spike[int(rng.integers(len(spike))), column] = -MAX_MAGNITUDE
    case("one rotation at -1e6 degrees", spike)
    positions = motion.copy()
    positions[:, anatomy.position_columns] = MAX_MAGNITUDE
    case("every position at 1e6", positions)
    still = np.repeat(motion[:1], len(motion), axis=0)
    case("every frame the same", still)
    zeros = motion.copy()
    zeros[:, rotations] = 0.0
    case("every rotation zero", zeros)
    locked = motion.copy()
    locked[:, rotations[1::3]] = 90.0  # the middle angle of every triple
    case("gimbal lock on every joint", locked)
    flips = motion.copy()
    flips[:, column] = np.where(np.arange(len(flips)) % 2, 180.0, -180.0)
    case("a channel flipping between +180 and -180", flips)
    noise = motion.copy()
    noise[:, rotations] = rng.uniform(-180.0, 180.0, (len(noise), rotations.size))
    case("uniform noise rotations", noise)
    case("two frames", motion[:2])
    keep = np.sort(rng.choice(len(motion), len(motion) // 3, replace=False))
    case("a third of the frames, at random", motion[keep])
    case("the shortest frame time supported", motion, repr(MIN_FRAME_TIME))
    case("the longest frame time supported", motion, repr(MAX_FRAME_TIME))
    return cases


MUTATIONS = {
    "truncated bytes": truncate_bytes,
    "truncated lines": truncate_lines,
    "NaN and inf": non_finite_values,
    "huge numbers": huge_values,
    "wrong value counts": wrong_value_counts,
    "junk tokens": junk_tokens,
    "empty and one frame": empty_and_one_frame,
    "Frames disagrees": disagreeing_frame_counts,
    "no rotation channels": no_rotation_channels,
    "deleted braces": deleted_braces,
    "duplicate joint names": duplicate_joint_names,
    "unknown channels": unknown_channels,
    "encodings and garbage": encodings_and_garbage,
    "token havoc": token_havoc,
    "line havoc": line_havoc,
    "valid but extreme": valid_but_extreme,
}


# --- level 1: the core, in-process --------------------------------------------------------


@contextlib.contextmanager
def time_limit(seconds: float, what: str):
    """Fail instead of hanging: an alarm interrupts a case that runs past ``seconds``."""
    if not hasattr(signal, "setitimer"):
        yield
        return

    def alarm(signum, frame):
        raise TimeoutError(f"{what} ran longer than {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def outcome(path: Path, partner, roles=("a", "b")) -> str:
    """'ok' or 'refused'; raises AssertionError on anything a user should never see.

    The mutated clip is blended as A and as B (``roles``) against the partner, and a result
    must be finite and write out as a BVH that reads back.
    """
    try:
        clip = read_bvh(path)
        for clip_a, clip_b in [(clip, partner) if role == "a" else (partner, clip) for role in roles]:
            result = blend_clips(clip_a, clip_b)
            assert np.isfinite(result.clip.motion).all(), "the blend is not finite"
            again = parse_bvh(format_bvh(result.clip), source="result.bvh")
            assert again.motion.shape == result.clip.motion.shape
    except PcaBlendError as error:
        message = str(error)
        assert path.name in message, f"the message does not name the file: {message}"
        assert message.strip(), "empty message"
        return "refused"
    return "ok"


def fuzz_sources() -> list[tuple[str, Path, Path]]:
    """(id, file, partner): the samples, and the short real clips when they are available."""
    a, b = SAMPLE_DIR / "walk_a.bvh", SAMPLE_DIR / "walk_b.bvh"
    sources = [("walk_a", a, b), ("walk_b", b, a)]
    folder = mocap_dir()
    if folder is not None:
        first, second = (folder / name for name in REAL_PAIR)
        sources += [(first.stem, first, second), (second.stem, second, first)]
    return sources


_ANATOMY: dict[Path, Anatomy] = {}


def anatomy_of(path: Path) -> Anatomy:
    if path not in _ANATOMY:
        _ANATOMY[path] = Anatomy(path)
    return _ANATOMY[path]


@pytest.mark.filterwarnings("error::RuntimeWarning")  # an overflow inside the core is a bug too
@pytest.mark.parametrize("kind", list(MUTATIONS))
@pytest.mark.parametrize("source_id, source, partner_path", fuzz_sources(), ids=[s[0] for s in fuzz_sources()])
def test_mutated_files_read_and_blend_or_fail_with_an_error_naming_the_file(kind, source_id, source,
                                                                            partner_path, tmp_path):
    anatomy = anatomy_of(source)
    partner = anatomy_of(partner_path).clip
    cases = MUTATIONS[kind](anatomy, _rng(source_id, kind))
    assert cases
    problems, tally = [], {"ok": 0, "refused": 0}
    for index, (label, data) in enumerate(cases):
        path = tmp_path / f"{source.stem}_mutated_{index}.bvh"
        path.write_bytes(data)
        try:
            with time_limit(CASE_SECONDS, label):
                tally[outcome(path, partner)] += 1
        except Exception as error:  # anything but PcaBlendError is the bug this test looks for
            problems.append(f"{label}: {type(error).__name__}: {str(error)[:300]}")
    assert not problems, f"{len(problems)} of {len(cases)} cases:\n" + "\n".join(problems)
    if kind == "valid but extreme":
        assert tally["ok"] >= len(cases) // 2  # most of these are fine files
    elif kind not in ("token havoc", "line havoc", "Frames disagrees"):
        assert tally["refused"] >= 1  # the mutation damages the file: not a test that cannot fail


# --- level 1 at scale: generated files -----------------------------------------------------
#
# At least 1,500 more cases, each read and blended once (as A or as B, by turns): whole files
# from random numbers (skeletons of any shape and layout, motions of any kind) and those files
# damaged, the sample walk with random extra joints, and the sources damaged byte by byte or
# by many edits at once. Cases come in chunks of CHUNK, each chunk a test of its own.

CHUNK = 50
SCALE_FAMILIES = {  # family -> number of cases
    "random skeletons": 450,
    "random skeletons, damaged": 650,
    "extra joints on the walk": 100,  # the slowest: a whole gait of up to 60 joints each
    "sources, damaged bytes": 300,
    "sources, many edits": 300,
}


def scale_case(family: str, index: int) -> tuple[str, bytes, Clip, bool]:
    """(label, the file's bytes, the partner clip, whether the file is clip A) of one case."""
    rng = _rng("scale", family, index)
    as_a = bool(index % 2)
    if family in ("random skeletons", "random skeletons, damaged"):
        clip, partner = random_pair(rng)
        data = clip_bytes(clip)
        label = f"{len(clip.skeleton.joints)} joints, {clip.frame_count} frames"
        if family.endswith("damaged"):
            edits, data = damaged(rng, data, int(rng.integers(1, 4)))
            label += f", {edits}"
        return label, data, partner, as_a
    sources = fuzz_sources()
    _, source, partner_path = sources[index % len(sources)]
    if family == "extra joints on the walk":
        walk_a, walk_b = anatomy_of(SAMPLE_DIR / "walk_a.bvh").clip, anatomy_of(SAMPLE_DIR / "walk_b.bvh").clip
        clip, partner = extra_joints_pair(rng, walk_a, walk_b)
        return f"{len(clip.skeleton.joints)} joints", clip_bytes(clip), partner, as_a
    data = anatomy_of(source).text.encode()
    edits = int(rng.integers(1, 5)) if family == "sources, damaged bytes" else int(rng.integers(2, 9))
    if family == "sources, damaged bytes":
        labels = []
        for _ in range(edits):
            data, label = _byte_edit(rng, data)
            labels.append(label)
        label = "; ".join(labels)
    else:
        label, data = damaged(rng, data, edits)
    return f"{source.name}: {label}", data, anatomy_of(partner_path).clip, as_a


SCALE_CHUNKS = [(family, start) for family, count in SCALE_FAMILIES.items() for start in range(0, count, CHUNK)]


def test_the_scale_tier_has_at_least_1500_cases():
    assert sum(SCALE_FAMILIES.values()) >= 1500
    assert sum(min(CHUNK, SCALE_FAMILIES[family] - start) for family, start in SCALE_CHUNKS) == sum(SCALE_FAMILIES.values())


@pytest.mark.filterwarnings("error::RuntimeWarning")
@pytest.mark.parametrize("family, start", SCALE_CHUNKS, ids=[f"{f}-{s}" for f, s in SCALE_CHUNKS])
def test_generated_files_read_and_blend_or_fail_with_an_error_naming_the_file(family, start, tmp_path):
    problems, tally = [], {"ok": 0, "refused": 0}
    count = min(CHUNK, SCALE_FAMILIES[family] - start)
    for index in range(start, start + count):
        label, data, partner, as_a = scale_case(family, index)
        path = tmp_path / f"case_{index}.bvh"
        path.write_bytes(data)
        try:
            with time_limit(CASE_SECONDS, label):
                tally[outcome(path, partner, roles=("a",) if as_a else ("b",))] += 1
        except Exception as error:  # anything but PcaBlendError is the bug this test looks for
            problems.append(f"case {index} ({label}): {type(error).__name__}: {str(error)[:300]}")
    assert not problems, f"{len(problems)} of {count} cases:\n" + "\n".join(problems)
    if family in ("random skeletons", "extra joints on the walk"):
        assert tally["ok"] >= count // 3, tally  # valid files: most of them blend
    elif family in ("sources, damaged bytes", "random skeletons, damaged"):
        assert tally["refused"] >= 1, tally  # not a test that cannot fail


def test_the_unmutated_sources_read_and_blend():
    """The fuzzer's baseline: every source reads and blends with its partner."""
    for _, source, partner in fuzz_sources():
        assert outcome(source, read_bvh(partner)) == "ok"


def test_the_real_clips_are_fuzzed_too(mocap):
    assert {source.name for _, source, _ in fuzz_sources()} >= set(REAL_PAIR)


# What each kind of damage must say (the reader's messages name the file and line).
REFUSALS = [
    ("huge rotation", lambda a: _frame_value(a, _rng("r"), "1e308", a.rotation_columns)[1],
     r"rotation: '1e308' is out of range \(BVH values must lie within ±1,000,000\)"),
    ("huge position", lambda a: _frame_value(a, _rng("p"), "1e39", a.position_columns)[1],
     r"position: '1e39' is out of range"),
    ("huge OFFSET", lambda a: _offset_value(a, _rng("o"), "-1e300")[1],
     r"OFFSET of joint '.+': '-1e300' is out of range"),
    ("just past the limit", lambda a: _frame_value(a, _rng("l"), "1000000.5", a.rotation_columns)[1],
     "is out of range"),
    ("NaN", lambda a: _frame_value(a, _rng("n"), "nan")[1], r"expected a finite number, found 'nan'"),
    ("Arabic-Indic digit", lambda a: _frame_value(a, _rng("d"), "٣")[1], r"expected a finite number, found '٣'"),
    ("full-width digit in an OFFSET", lambda a: _offset_value(a, _rng("w"), "３")[1],
     r"expected a number for the OFFSET of joint '.+', found '３'"),
    ("5000-digit frame count", lambda a: a.edit_words(a.frames_line, lambda w: ["Frames:", "9" * 5000]).encode(),
     r"the frame count '9{40}\.\.\.' \(5000 characters\) is too large"),
    ("5000-digit channel count",
     lambda a: a.edit_words(a.channel_lines[1], lambda w: ["CHANNELS", "9" * 5000]).encode(),
     r"channels, but a joint has at most 6"),
    ("one value less", lambda a: a.edit_words(a.frame_lines[3], lambda w: w[:-1]).encode(),
     r"frame line has \d+ values, expected \d+"),
    ("UTF-16", lambda a: a.text.encode("utf-16"), r"the file is UTF-16; save it as UTF-8"),
    ("UTF-16 without its byte order mark", lambda a: a.text.encode("utf-16-le"), r"it holds NUL characters"),
    ("a control character", lambda a: a.edit_words(a.brace_lines[0], lambda w: ["\x1b[2J"]).encode(),
     r"expected '\{', found '\\x1b\[2J'"),
    ("empty file", lambda a: b"", r"expected 'HIERARCHY', found end of file"),
]


@pytest.mark.parametrize("damage, message", [(r[1], r[2]) for r in REFUSALS], ids=[r[0] for r in REFUSALS])
def test_the_reader_refuses_damage_naming_file_line_and_what_is_wrong(damage, message, samples, tmp_path):
    path = tmp_path / "damaged.bvh"
    path.write_bytes(damage(anatomy_of(samples[1])))
    with pytest.raises(PcaBlendError, match=rf"^{re.escape(str(path))}(:\d+)?: .*{message}") as caught:
        read_bvh(path)
    assert len(str(caught.value)) < 300  # one readable line, whatever the size of the bad token


def test_values_at_the_limit_are_read_exactly(samples, tmp_path):
    anatomy = anatomy_of(samples[1])
    column = int(anatomy.position_columns[0])
    line = anatomy.frame_lines[0]

    def edit(words):
        words[column] = f"-{MAX_MAGNITUDE:.0f}"
        return words

    path = tmp_path / "at_the_limit.bvh"
    path.write_text(anatomy.edit_words(line, edit))
    assert read_bvh(path).motion[0, column] == -MAX_MAGNITUDE


# --- level 2: the batch command -----------------------------------------------------------

COMMAND_TIMEOUT = 300  # a hang guard, as CASE_SECONDS


def _anatomy_b() -> Anatomy:
    return anatomy_of(SAMPLE_DIR / "walk_b.bvh")


def _real_clip(name: str) -> Anatomy:
    folder = mocap_dir()
    if folder is None:
        pytest.skip("PCA_BLEND_MOCAP_DIR is not set to a folder of real clips")
    return anatomy_of(folder / name)


SAMPLE_A = lambda: SAMPLE_DIR / "walk_a.bvh"  # noqa: E731 - partners are looked up when a case runs
SAMPLE_B = lambda: SAMPLE_DIR / "walk_b.bvh"  # noqa: E731

# (id, bytes of the mutated file, its argument (a or b), the good clip beside it)
COMMAND_CASES = [
    ("truncated mid-frame", lambda: _anatomy_b().text.encode()[:-777], "b", SAMPLE_A),
    ("truncated, as clip A", lambda: _anatomy_b().text.encode()[:-777], "a", SAMPLE_B),
    ("NaN value", lambda: _frame_value(_anatomy_b(), _rng("cli", 1), "nan")[1], "b", SAMPLE_A),
    ("junk token", lambda: _frame_value(_anatomy_b(), _rng("cli", 2), "1.2.3")[1], "b", SAMPLE_A),
    ("one value less", lambda: wrong_value_counts(_anatomy_b(), _rng("cli", 3), 2)[1][1], "b", SAMPLE_A),
    ("huge rotation", lambda: _frame_value(_anatomy_b(), _rng("cli", 4), "1e308", _anatomy_b().rotation_columns)[1],
     "b", SAMPLE_A),
    ("huge root position", lambda: _frame_value(_anatomy_b(), _rng("cli", 5), "1e39", [0, 1, 2])[1], "b", SAMPLE_A),
    ("huge OFFSET", lambda: _offset_value(_anatomy_b(), _rng("cli", 6), "1e20")[1], "b", SAMPLE_A),
    ("empty MOTION", lambda: empty_and_one_frame(_anatomy_b(), _rng("cli", 7))[0][1], "b", SAMPLE_A),
    ("exactly one frame", lambda: empty_and_one_frame(_anatomy_b(), _rng("cli", 8))[1][1], "b", SAMPLE_A),
    ("no rotation channels", lambda: no_rotation_channels(_anatomy_b(), _rng("cli", 9))[0][1], "b", SAMPLE_A),
    ("UTF-16", lambda: _anatomy_b().text.encode("utf-16"), "b", SAMPLE_A),
    ("frame time too small for Blender", lambda: _anatomy_b().edit_words(
        _anatomy_b().frame_time_line, lambda words: ["Frame", "Time:", "1e-300"]).encode(), "b", SAMPLE_A),
    ("real clip truncated", lambda: _real_clip(REAL_PAIR[1]).text.encode()[:-5000], "b",
     lambda: _real_clip(REAL_PAIR[0]).path),
]


def run_batch(args: list, tmp_path: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    """`python -m pca_blend ARGS` as a user runs it, with Blender's user folders in ``tmp_path``
    (and ``env`` added to the environment)."""
    pytest.importorskip("bpy")
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "blender_user"), PYTHONPATH=str(ROOT), **(env or {}))
    return subprocess.run([sys.executable, "-m", "pca_blend", *map(str, args)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=COMMAND_TIMEOUT)


def assert_refused_cleanly(result: subprocess.CompletedProcess, mutated: Path, out_folder: Path) -> None:
    """Exit 2, one error line naming the file, no traceback, nothing left in the output folder."""
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr, result.stderr
    errors = [line for line in result.stderr.splitlines() if line.startswith("pca_blend: error:")]
    assert len(errors) == 1 and mutated.name in errors[0], result.stderr
    assert result.stderr.strip().splitlines()[-1] == errors[0]
    assert sorted(p.name for p in out_folder.iterdir()) == [], "files left in the output folder"


def _command_for(case, tmp_path: Path):
    _, make, which, partner = case
    mutated = tmp_path / "mutated.bvh"
    mutated.write_bytes(make())
    out = tmp_path / "out"
    out.mkdir()
    good = partner()
    pair = [good, mutated] if which == "b" else [mutated, good]
    args = [*pair, "-o", out / "out.bvh", "--report", out / "r.json", "--save-blend", out / "o.blend"]
    return mutated, out, args


@pytest.mark.blender
def test_the_batch_command_refuses_every_mutated_file_cleanly(tmp_path):
    """A handful of representative cases, two at a time (the command is a subprocess)."""
    pytest.importorskip("bpy")  # here, on the main thread: bpy must not be imported by a worker
    runs = []
    for index, case in enumerate(COMMAND_CASES):
        folder = tmp_path / f"case{index}"
        folder.mkdir()
        try:
            runs.append((case[0], *_command_for(case, folder), folder))
        except pytest.skip.Exception:
            continue
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(lambda run: run_batch(run[3], run[4]), runs))
    problems = []
    for (name, mutated, out, _, _), result in zip(runs, results):
        try:
            assert_refused_cleanly(result, mutated, out)
        except AssertionError as error:
            problems.append(f"{name}: {error}")
    assert not problems, "\n\n".join(problems)


@pytest.mark.blender
def test_the_batch_command_blends_huge_values_in_range_into_a_finite_file(tmp_path):
    """Just inside the limit (so that Blender's float32 rounding keeps the output inside it too):
    every position at 999,000 units and a rotation spike of -999,000 degrees."""
    huge = MAX_MAGNITUDE - 1000.0
    anatomy = _anatomy_b()
    motion = anatomy.degrees()
    motion[:, anatomy.position_columns] = huge
    motion[17, anatomy.rotation_columns[5]] = -huge
    mutated = tmp_path / "huge.bvh"
    mutated.write_bytes(anatomy.with_motion(motion))
    out = tmp_path / "out"
    out.mkdir()
    result = run_batch([SAMPLE_DIR / "walk_a.bvh", mutated, "-o", out / "out.bvh"], tmp_path)
    assert result.returncode == 0, result.stderr
    written = read_bvh(out / "out.bvh")
    assert np.isfinite(written.motion).all()
    # The base clip's root path comes through (float32 keys in Blender resolve 0.06 units there;
    # the blend's clean-up may move the root a little, never by orders of magnitude).
    np.testing.assert_allclose(written.motion[:, anatomy.position_columns], huge, rtol=1e-5)


@pytest.mark.blender
def test_a_file_with_a_utf8_byte_order_mark_blends(tmp_path):
    """Windows editors start UTF-8 files with a byte order mark; Blender's importer alone cannot
    read it."""
    mutated = tmp_path / "with_bom.bvh"
    mutated.write_bytes(b"\xef\xbb\xbf" + _anatomy_b().text.encode())
    out = tmp_path / "out"
    out.mkdir()
    result = run_batch([SAMPLE_DIR / "walk_a.bvh", mutated, "-o", out / "out.bvh"], tmp_path)
    assert result.returncode == 0, result.stderr
    written = read_bvh(out / "out.bvh")
    assert written.frame_count == read_bvh(mutated).frame_count and np.isfinite(written.motion).all()


@pytest.mark.blender
def test_a_layout_only_the_reader_understands_does_not_crash_the_command(tmp_path):
    mutated = tmp_path / "split_offset.bvh"
    mutated.write_text(_anatomy_b().text.replace("OFFSET 0.0 10.0 0.0", "OFFSET\n0.0 10.0 0.0", 1))
    read_bvh(mutated)  # a valid file
    out = tmp_path / "out"
    out.mkdir()
    result = run_batch([SAMPLE_DIR / "walk_a.bvh", mutated, "-o", out / "out.bvh"], tmp_path)
    assert "Traceback" not in result.stderr, result.stderr
    assert result.returncode == 0, result.stderr


# --- level 2 at scale: a sample of the generated cases through the batch command ----------

BATCH_SAMPLE = 100


def batch_sample(importable) -> list[tuple[str, int]]:
    """(family, index): BATCH_SAMPLE cases spread evenly over the generated families, each
    with a partner the batch command takes (``importable(clip)`` raises PcaBlendError for one
    it refuses: Blender's importer takes 0 or 3 rotation channels a joint), so that a refusal
    is the case's own."""
    per_family = BATCH_SAMPLE // len(SCALE_FAMILIES)
    sample = []
    for family, count in SCALE_FAMILIES.items():
        index = 0
        for start in np.linspace(0, count - 1, per_family).round().astype(int):
            index = max(index, int(start))
            while True:
                try:
                    importable(scale_case(family, index)[2])
                    break
                except PcaBlendError:
                    index += 1
            sample.append((family, index))
            index += 1
    return sample


def _digest(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def _batch_case(family: str, index: int, folder: Path) -> dict:
    """Write one generated case's files into ``folder``; what the command must do with them."""
    label, data, partner, as_a = scale_case(family, index)
    mutated = folder / f"case_{index}.bvh"
    mutated.write_bytes(data)
    if family.startswith("sources"):
        partner_path = Path(partner.source)
    else:
        partner_path = folder / "partner.bvh"
        partner_path.write_text(format_bvh(partner))
    out, temp = folder / "out", folder / "tmp"
    out.mkdir()
    temp.mkdir()
    expected = outcome(mutated, partner, roles=("a",) if as_a else ("b",))  # what the core says
    pair = [mutated, partner_path] if as_a else [partner_path, mutated]
    return dict(label=f"{family} {index} ({label})", mutated=mutated, inputs=pair, out=out, temp=temp,
                expected=expected, digests=[_digest(path) for path in pair],
                args=[*pair, "-o", out / "out.bvh", "--report", out / "r.json"])


def _check_batch_case(case: dict, result: subprocess.CompletedProcess) -> str:
    """Exit 0 with the outputs, or exit 2 with one line naming the file (always when the core
    refuses the case; the batch command refuses more, e.g. layouts Blender's importer cannot
    take, then naming either input: both share the layout); never a traceback; the inputs
    unchanged; no other file left in the output or temporary folders. Returns 'ok' or
    'refused'."""
    assert "Traceback" not in result.stderr, result.stderr
    assert [_digest(path) for path in case["inputs"]] == case["digests"], "an input changed"
    assert sorted(p.name for p in case["temp"].iterdir()) == [], "files left in the temporary folder"
    if case["expected"] == "refused":
        assert_refused_cleanly(result, case["mutated"], case["out"])
        return "refused"
    if result.returncode == 2:
        assert_refused_cleanly(result, case["inputs"][0] if case["inputs"][0].name in result.stderr
                               else case["inputs"][1], case["out"])
        return "refused"
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in case["out"].iterdir()) == ["out.bvh", "r.json"]
    assert np.isfinite(read_bvh(case["out"] / "out.bvh").motion).all()
    return "ok"


@pytest.mark.blender
@pytest.mark.slow
def test_a_sample_of_the_generated_cases_through_the_batch_command(tmp_path):
    """BATCH_SAMPLE of the generated cases as a user meets them: `python -m pca_blend`, two at
    a time, each with its own temporary folder."""
    pytest.importorskip("bpy")  # here, on the main thread: bpy must not be imported by a worker
    from pca_blend.blender.pipeline import check_importable

    cases = []
    for family, index in batch_sample(check_importable):
        folder = tmp_path / f"{family.replace(' ', '_').replace(',', '')}_{index}"
        folder.mkdir()
        cases.append(_batch_case(family, index, folder))
    assert len(cases) == BATCH_SAMPLE
    assert {case["expected"] for case in cases} == {"ok", "refused"}

    def run(case):
        return run_batch(case["args"], case["out"].parent, env={"TMPDIR": str(case["temp"])})

    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(run, cases))
    problems, tally = [], {"ok": 0, "refused": 0}
    for case, result in zip(cases, results):
        try:
            tally[_check_batch_case(case, result)] += 1
        except AssertionError as error:
            problems.append(f"{case['label']}: {str(error)[:600]}")
    assert not problems, f"{len(problems)} of {len(cases)} cases:\n\n" + "\n\n".join(problems)
    assert tally["ok"] >= 10 and tally["refused"] >= 10, tally  # both ways are taken
