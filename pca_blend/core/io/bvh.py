"""Strict BVH reading and writing: a file becomes a Clip and a Clip becomes a file.

The reader accepts any channel layout and rotation order per joint, CRLF or mixed line ends,
any whitespace between tokens and numbers in scientific notation, and rejects everything
else with a PcaBlendError naming the file and line ("walk.bvh:12: expected 'OFFSET', found
'OFSET'"). Rotation channels are converted from the file's degrees to radians; positions
are stored as read (never added to the OFFSET). The writer keeps the hierarchy, channel
layout and rotation orders as they are and writes the degrees back.
"""

from __future__ import annotations

import codecs
import itertools
import math
import os
import re
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

import numpy as np

from ..io.atomic import write_text_atomic
from ..motion.clip import JOINTS_NOTE, MAX_JOINT_DEPTH, MAX_JOINTS, MAX_VALUE, POSITION_CHANNELS, ROTATION_CHANNELS, Clip, \
    Joint, Skeleton
from ..errors import PcaBlendError

# Canonical spelling of every channel name, keyed by its lower-case form.
_CHANNEL_NAMES = {name.lower(): name for name in POSITION_CHANNELS + ROTATION_CHANNELS}
# A plain decimal number, optionally with an exponent; no nan, inf, hex or underscores, and
# ASCII digits only (float() and a Unicode \d also take '٣' or '３').
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\Z", re.ASCII)
_COUNT = re.compile(r"\d+\Z", re.ASCII)
# Only these characters can appear in a motion block of valid numbers: checking the whole
# block at once lets the common case skip the token-by-token check.
_MOTION_CHARACTERS = re.compile(r"[0-9eE+\-.\s]*\Z")
# Decimal places of rotation values written back: enough that degrees -> radians -> degrees
# rounds back to the file's own digits, and 5e-13 relative for computed values.
_ROTATION_FORMAT = "%.12g"
# Largest magnitude read for an OFFSET or a channel value (file units, degrees): see MAX_VALUE.
MAX_MAGNITUDE = MAX_VALUE
_OUT_OF_RANGE = f"is out of range (BVH values must lie within ±{MAX_MAGNITUDE:,.0f})"
# The file is read in chunks of this size, and the motion converted in blocks of about this
# many values: memory stays near the size of the motion itself.
_CHUNK_BYTES = 1 << 20
_BLOCK_VALUES = 1 << 18
# The longest line read: a frame line of MAX_JOINTS joints, 6 channels each, of 25-character
# numbers takes 300,000; a longer one is binary data or a file without line ends.
MAX_LINE_CHARACTERS = 16 << 20


def read_bvh(path: str | os.PathLike) -> Clip:
    """Read a BVH file into a Clip named after the file's stem.

    Raises PcaBlendError, starting with the path (and the line for parse errors), when the
    file is missing, unreadable or malformed. The file is read in chunks as the parser
    needs it, so a file that is not BVH (zeros, binary data, a hierarchy past the limits)
    is refused after its first chunk or its hierarchy, without reading the rest.
    """
    try:
        handle = open(path, "rb")
    except FileNotFoundError as error:
        raise PcaBlendError(f"{path}: no such file") from error
    except IsADirectoryError as error:
        raise PcaBlendError(f"{path}: is a folder, not a BVH file") from error
    except OSError as error:
        raise PcaBlendError(f"{path}: cannot read: {error.strerror or error}") from error
    with handle:
        lines = _lines(_decoded_chunks(handle, str(path)), str(path))
        return _parse(lines, source=str(path), name=Path(path).stem)


def parse_bvh(text: str, source: str = "<text>", name: str = "clip") -> Clip:
    """Parse the text of a BVH file; ``source`` starts every error message."""
    lines = text.lstrip("\ufeff").replace("\r\n", "\n").replace("\r", "\n").split("\n")
    return _parse(iter([lines]), source, name)


def _parse(lines: Iterator[list[str]], source: str, name: str) -> Clip:
    tokens = _Tokens(lines, source)
    skeleton = _parse_hierarchy(tokens)
    frame_count, frame_time = _parse_motion_header(tokens)
    motion = _parse_frames(tokens, skeleton, frame_count)
    return Clip(name=name, skeleton=skeleton, frame_time=frame_time, motion=motion, source=source)


def format_bvh(clip: Clip) -> str:
    """The text of a BVH file holding ``clip``: same hierarchy, channel layout, rotation
    orders, offsets and End Sites; rotations in degrees; tabs for indentation, LF line ends."""
    _check_writable_clip(clip)
    joints = clip.skeleton.joints
    children: list[list[int]] = [[] for _ in joints]
    for index, joint in enumerate(joints[1:], start=1):
        children[joint.parent].append(index)

    lines = ["HIERARCHY"]
    # Depth-first without recursion, so a deep chain of joints cannot hit the recursion limit.
    stack: list[tuple[bool, int, int]] = [(True, 0, 0)]  # (opening?, joint index, depth)
    while stack:
        opening, index, depth = stack.pop()
        joint = joints[index]
        indent = "\t" * depth
        if opening:
            keyword = "ROOT" if index == 0 else "JOINT"
            lines.append(f"{indent}{keyword} {joint.name}")
            lines.append(f"{indent}{{")
            lines.append(f"{indent}\tOFFSET {_format_triple(joint.offset)}")
            lines.append(f"{indent}\tCHANNELS {' '.join([str(len(joint.channels)), *joint.channels])}")
            stack.append((False, index, depth))
            stack.extend((True, child, depth + 1) for child in reversed(children[index]))
        else:
            if joint.end_site is not None:
                lines.append(f"{indent}\tEnd Site")
                lines.append(f"{indent}\t{{")
                lines.append(f"{indent}\t\tOFFSET {_format_triple(joint.end_site)}")
                lines.append(f"{indent}\t}}")
            lines.append(f"{indent}}}")

    lines.append("MOTION")
    lines.append(f"Frames: {clip.frame_count}")
    lines.append(f"Frame Time: {float(clip.frame_time)!r}")
    values = np.array(clip.motion, dtype=np.float64)
    rotation_columns = clip.skeleton.rotation_columns()
    values[:, rotation_columns] = np.rad2deg(values[:, rotation_columns])
    # Positions were never converted, so repr gives back exactly the numbers that were read.
    is_rotation = np.zeros(values.shape[1], dtype=bool)
    is_rotation[rotation_columns] = True
    row_format = " ".join(_ROTATION_FORMAT if rotation else "%r" for rotation in is_rotation)
    lines.extend(row_format % tuple(row) for row in values.tolist())
    return "\n".join(lines) + "\n"


def write_bvh(clip: Clip, path: str | os.PathLike, *, force: bool = False) -> None:
    """Write ``clip`` to a BVH file atomically; refuses an existing file unless ``force``."""
    text = format_bvh(clip)  # a clip that cannot be written fails before the disk is touched
    write_text_atomic(path, text, force=force)


# --- reading -----------------------------------------------------------------------------


def _decoded_chunks(handle: BinaryIO, path: str) -> Iterator[str]:
    """The file's text, chunk by chunk, as UTF-8.

    Each chunk is checked as it arrives, so that binary data, UTF-16 and NUL characters are
    refused at the first chunk that holds them rather than after reading the whole file; the
    text before the first bad byte or NUL is given first, so that the parser finds any error
    there first (errors come in the order of the file).
    """
    decoder = codecs.getincrementaldecoder("utf-8")("strict")
    offset = 0  # bytes read before the current chunk
    first = True
    while True:
        try:
            data = handle.read(_CHUNK_BYTES)
        except OSError as error:
            raise PcaBlendError(f"{path}: cannot read: {error.strerror or error}") from error
        if first and data[:2] in (b"\xff\xfe", b"\xfe\xff"):  # the byte order mark of UTF-16
            raise PcaBlendError(f"{path}: the file is UTF-16; save it as UTF-8")
        first = False
        pending = len(decoder.getstate()[0])  # bytes of a character split over two chunks
        try:
            text = decoder.decode(data, final=not data)
            bad_byte = None
        except UnicodeDecodeError as error:
            # error.object is the pending bytes and this chunk: what precedes the bad byte is valid.
            text = error.object[: error.start].decode("utf-8")
            bad_byte = PcaBlendError(f"{path}: not a text file (bad byte at offset {offset - pending + error.start})")
        nul = text.find("\x00")
        if nul >= 0:  # e.g. UTF-16 without a BOM, which decodes as UTF-8 with a NUL per letter
            yield text[:nul]
            raise PcaBlendError(
                f"{path}: not a text file (it holds NUL characters; save UTF-16 files as UTF-8)")
        if bad_byte is not None:
            yield text
            raise bad_byte
        offset += len(data)
        if not data:
            return
        yield text


def _lines(chunks: Iterator[str], source: str) -> Iterator[list[str]]:
    """The lines of chunked text (CRLF, CR and mixed line ends all end a line), without
    their line ends, a list of them per chunk; a line longer than MAX_LINE_CHARACTERS is refused."""
    pending = ""
    line_number = 1
    at_start = True
    for chunk in chunks:
        if at_start:  # as parse_bvh: every byte order mark at the start goes
            chunk = chunk.lstrip("\ufeff")
            at_start = not chunk
        text = pending + chunk
        # A CR at the end of a chunk may be the first half of a CRLF: decide with the next.
        held = text.endswith("\r")
        if held:
            text = text[:-1]
        if "\r" in text:
            text = text.replace("\r\n", "\n").replace("\r", "\n")
        parts = text.split("\n")
        pending = parts.pop() + ("\r" if held else "")
        yield parts
        line_number += len(parts)
        if len(pending) > MAX_LINE_CHARACTERS:
            raise PcaBlendError(f"{source}:{line_number}: the line is longer than {MAX_LINE_CHARACTERS:,} "
                                "characters: not a BVH file")
    pending = pending.replace("\r", "\n")
    yield pending.split("\n")


class _Tokens:
    """Whitespace-separated words of the header, read lazily (line by line, as the lines
    arrive) so that the motion block is left as lines for the fast frame parser; knows the
    line of the current word."""

    def __init__(self, lines: Iterator[list[str]], source: str) -> None:
        self.chunks = lines  # lists of lines
        self.lines: list[str] = []  # the current list ...
        self.next_line = 0  # ... and the position in it of the first line not split yet
        self.source = source
        self.next_row = 0  # index of the first line not split into words yet
        self.words: list[str] = []
        self.position = 0
        self.line_number = 1  # 1-based line of the words being read

    def peek(self) -> str | None:
        while self.position >= len(self.words):
            while self.next_line >= len(self.lines):
                self.lines = next(self.chunks, None)
                self.next_line = 0
                if self.lines is None:
                    self.lines = []
                    return None
            line = self.lines[self.next_line]
            self.next_line += 1
            self.words = line.split()
            self.position = 0
            self.next_row += 1
            self.line_number = self.next_row
        return self.words[self.position]

    def word_on_line(self) -> str | None:
        """The next word if it is on the current line (not consumed), else None."""
        return self.words[self.position] if self.position < len(self.words) else None

    def remaining_lines(self) -> Iterator[tuple[int, list[str]]]:
        """(0-based index of the first, texts) of the lines not split into words yet, some at
        a time (consumed)."""
        rest, self.lines = self.lines[self.next_line:], []
        while True:
            if rest:
                self.next_row += len(rest)
                yield self.next_row - len(rest), rest
            rest = next(self.chunks, None)
            if rest is None:
                return

    def next(self) -> str | None:
        word = self.peek()
        if word is not None:
            self.position += 1
        return word

    def rest_of_line(self) -> list[str]:
        """Words after the current one on its line (consumed)."""
        rest = self.words[self.position :]
        self.position = len(self.words)
        return rest

    def error(self, message: str, line_number: int | None = None) -> PcaBlendError:
        if line_number is None:
            line_number = self.line_number
        return PcaBlendError(f"{self.source}:{line_number}: {message}")

    def expect(self, keyword: str) -> str:
        """The next word, which must be ``keyword`` (any case)."""
        word = self.next()
        if word is None or word.lower() != keyword.lower():
            raise self.error(f"expected '{keyword}', found {_describe(word)}")
        return word

    def number(self, what: str) -> float:
        """The next word as a finite number."""
        word = self.next()
        if word is None or not _NUMBER.match(word):
            raise self.error(f"expected a number for {what}, found {_describe(word)}")
        value = float(word)
        if not math.isfinite(value):
            raise self.error(f"{what}: {_describe(word)} is not a finite number")
        if abs(value) > MAX_MAGNITUDE:
            raise self.error(f"{what}: {_describe(word)} {_OUT_OF_RANGE}")
        return value


def _describe(word: str | None) -> str:
    if word is None:
        return "end of file"
    # Control characters escaped, so that a message stays one printable line.
    shown = word if word.isprintable() else word.encode("unicode_escape").decode("ascii")
    return f"'{shown}'" if len(shown) <= 40 else f"'{shown[:40]}...' ({len(word)} characters)"


def _count_value(word: str) -> int | None:
    """The value of a count matching _COUNT, or None past 12 digits: no file holds 10^12 of
    anything, and int() refuses more than 4300 digits with a ValueError."""
    return int(word) if len(word.lstrip("0")) <= 12 else None


class _JointDraft:
    """A joint while its block is still open (Joint is frozen)."""

    def __init__(self, name: str, parent: int) -> None:
        self.name = name
        self.parent = parent
        self.offset = np.zeros(3)
        self.channels: tuple[str, ...] = ()
        self.end_site: np.ndarray | None = None

    def freeze(self) -> Joint:
        return Joint(self.name, self.parent, self.offset, self.channels, self.end_site)


def _parse_hierarchy(tokens: _Tokens) -> Skeleton:
    tokens.expect("HIERARCHY")
    tokens.expect("ROOT")
    drafts: list[_JointDraft] = []
    first_line: dict[str, int] = {}  # joint name -> line it was declared on
    open_joints = [_parse_joint_head(tokens, drafts, first_line, parent=-1)]
    while open_joints:
        word = tokens.next()
        keyword = None if word is None else word.lower()
        current = drafts[open_joints[-1]]
        if keyword == "joint":
            _check_room(tokens, drafts, open_joints)
            open_joints.append(_parse_joint_head(tokens, drafts, first_line, parent=open_joints[-1]))
        elif keyword == "end":
            _parse_end_site(tokens, current)
        elif keyword == "}":
            open_joints.pop()
        elif keyword == "root":
            raise tokens.error(f"a second ROOT inside joint '{current.name}': a BVH file has one ROOT")
        else:
            raise tokens.error(
                f"expected 'JOINT', 'End Site' or '}}' in joint '{current.name}', found {_describe(word)}"
            )
    word = tokens.next()
    if word is not None and word.lower() == "root":
        raise tokens.error("a second ROOT: a BVH file has exactly one ROOT")
    if word is None or word.lower() != "motion":
        raise tokens.error(f"expected 'MOTION' after the hierarchy, found {_describe(word)}")
    skeleton = Skeleton(tuple(draft.freeze() for draft in drafts))
    if skeleton.channel_count == 0:
        raise tokens.error("the hierarchy declares no channels")
    return skeleton


def _check_room(tokens: _Tokens, drafts: list[_JointDraft], open_joints: list[int]) -> None:
    """Refuse a JOINT past the limits on joints and nesting, as soon as its keyword is read."""
    name = tokens.word_on_line()
    joint = "a joint" if name is None else f"joint {_describe(name)}"
    if len(drafts) >= MAX_JOINTS:
        raise tokens.error(f"{joint} is joint number {len(drafts) + 1:,}: pca_blend reads at most "
                           f"{MAX_JOINTS:,} joints ({JOINTS_NOTE})")
    if len(open_joints) >= MAX_JOINT_DEPTH:
        raise tokens.error(f"{joint} is nested {len(open_joints) + 1} joints deep (in joint "
                           f"'{drafts[open_joints[-1]].name}'): pca_blend reads hierarchies at most "
                           f"{MAX_JOINT_DEPTH} joints deep")


def _parse_joint_head(
    tokens: _Tokens, drafts: list[_JointDraft], first_line: dict[str, int], parent: int
) -> int:
    """After ROOT or JOINT: name, '{', OFFSET and CHANNELS. Returns the new joint's index."""
    keyword_line = tokens.line_number
    name = tokens.next()
    if name is None or name in ("{", "}") or tokens.line_number != keyword_line:
        raise tokens.error(f"expected a joint name, found {_describe(name)}")
    if name in first_line:
        raise tokens.error(f"duplicate joint name '{name}' (first declared on line {first_line[name]})")
    first_line[name] = tokens.line_number
    draft = _JointDraft(name, parent)
    drafts.append(draft)
    tokens.expect("{")
    tokens.expect("OFFSET")
    draft.offset = np.array([tokens.number(f"the OFFSET of joint '{name}'") for _ in range(3)])
    tokens.expect("CHANNELS")
    draft.channels = _parse_channels(tokens, name)
    return len(drafts) - 1


def _parse_channels(tokens: _Tokens, joint_name: str) -> tuple[str, ...]:
    word = tokens.next()
    if word is None or not _COUNT.match(word):
        raise tokens.error(f"joint '{joint_name}': expected a channel count, found {_describe(word)}")
    count = _count_value(word)
    if count is None or count > len(_CHANNEL_NAMES):
        raise tokens.error(
            f"joint '{joint_name}': {_describe(word)} channels, but a joint has at most "
            f"{len(_CHANNEL_NAMES)} (each channel once)"
        )
    channels: list[str] = []
    for _ in range(count):
        word = tokens.next()
        channel = None if word is None else _CHANNEL_NAMES.get(word.lower())
        if channel is None:
            raise tokens.error(
                f"joint '{joint_name}': unknown channel name {_describe(word)} "
                f"(expected one of {', '.join(_CHANNEL_NAMES.values())})"
            )
        if channel in channels:
            raise tokens.error(f"joint '{joint_name}': channel '{channel}' listed twice")
        channels.append(channel)
    return tuple(channels)


def _parse_end_site(tokens: _Tokens, joint: _JointDraft) -> None:
    tokens.expect("Site")
    if joint.end_site is not None:
        raise tokens.error(f"joint '{joint.name}' has a second End Site")
    tokens.expect("{")
    tokens.expect("OFFSET")
    what = f"the End Site OFFSET of joint '{joint.name}'"
    joint.end_site = np.array([tokens.number(what) for _ in range(3)])
    tokens.expect("}")


def _parse_label(tokens: _Tokens, words: tuple[str, ...]) -> None:
    """Consume a label such as ('frame', 'time') followed by ':', the colon either attached
    to the last word or a word of its own (any case)."""
    label = " ".join(word.capitalize() for word in words) + ":"
    for index, expected in enumerate(words):
        word = tokens.next()
        last = index == len(words) - 1
        lowered = None if word is None else word.lower()
        if last and lowered == expected + ":":
            return
        if lowered != expected:
            raise tokens.error(f"expected '{label}', found {_describe(word)}")
    word = tokens.next()
    if word != ":":
        raise tokens.error(f"expected '{label}', found {_describe(word)}")


def _parse_motion_header(tokens: _Tokens) -> tuple[int, float]:
    _parse_label(tokens, ("frames",))
    word = tokens.next()
    if word is None or not _COUNT.match(word):
        raise tokens.error(f"the frame count must be a non-negative integer, found {_describe(word)}")
    frame_count = _count_value(word)
    if frame_count is None:
        raise tokens.error(f"the frame count {_describe(word)} is too large")
    _parse_label(tokens, ("frame", "time"))
    word = tokens.next()
    if word is None or not _NUMBER.match(word) or not (0 < float(word) < math.inf):
        raise tokens.error(f"the frame time must be a positive number of seconds, found {_describe(word)}")
    rest = tokens.rest_of_line()
    if rest:
        raise tokens.error(f"unexpected '{rest[0]}' after the frame time")
    return frame_count, float(word)


def _parse_frames(tokens: _Tokens, skeleton: Skeleton, frame_count: int) -> np.ndarray:
    """The frame lines after 'Frame Time:' as a (frame_count, channel_count) float64 array,
    rotations in radians. Blank lines are skipped.

    Lines are converted in blocks of about _BLOCK_VALUES values as they arrive, so the text
    of the motion never has to be held whole, and a bad line stops the reading there.
    """
    channel_count = skeleton.channel_count
    frames = _Frames(tokens, skeleton, frame_count)
    block_lines = max(1, _BLOCK_VALUES // max(channel_count, 1))
    lines: list[str] = []
    first_index = 0
    for row_index, some in tokens.remaining_lines():
        if not lines:
            first_index = row_index
        lines.extend(some)
        if len(lines) >= block_lines:
            frames.add(lines, first_index)
            lines = []
    if lines:
        frames.add(lines, first_index)
    if frames.row_total < frame_count:
        raise tokens.error(f"truncated: expected {frame_count} frames, found {frames.row_total}", frames.last_line)
    if not frames.blocks:
        frames.blocks.append(np.empty((0, channel_count)))
    motion = frames.blocks[0] if len(frames.blocks) == 1 else np.concatenate(frames.blocks)
    # Degrees to radians in place, as np.deg2rad does it (x · π/180); positions times 1.
    scale = np.ones(channel_count)
    scale[skeleton.rotation_columns()] = math.pi / 180.0
    np.multiply(motion, scale, out=motion)
    return motion


class _Frames:
    """The frame lines read so far, as blocks of values; knows the frame count reached and the
    last line holding anything (for the truncation message)."""

    def __init__(self, tokens: _Tokens, skeleton: Skeleton, frame_count: int) -> None:
        self.tokens = tokens
        self.skeleton = skeleton
        self.frame_count = frame_count
        self.blocks: list[np.ndarray] = []
        self.row_total = 0
        self.last_line = tokens.next_row

    def add(self, lines: list[str], first_index: int) -> None:
        """Convert consecutive lines, the first of them at 0-based index `first_index`."""
        block = _fast_block(lines, self.skeleton.channel_count)
        if block is not None and self.row_total + block.shape[0] <= self.frame_count:
            if block.shape[0]:
                self.row_total += block.shape[0]
                self.last_line = first_index + next(i for i in range(len(lines) - 1, -1, -1) if lines[i].strip()) + 1
                self.blocks.append(block)
            return
        self._add_checked(lines, first_index)

    def _add_checked(self, lines: list[str], first_index: int) -> None:
        """The slow path, word by word, which names the first bad line or value."""
        tokens, channel_count = self.tokens, self.skeleton.channel_count
        rows: list[list[str]] = []
        line_numbers: list[int] = []
        for offset, line in enumerate(lines):
            words = line.split()
            if not words:
                continue
            line_number = first_index + offset + 1
            self.last_line = line_number
            if self.row_total == self.frame_count:
                raise tokens.error(f"more frame lines than 'Frames: {self.frame_count}' declares", line_number)
            if len(words) != channel_count:
                raise tokens.error(
                    f"frame line has {len(words)} values, expected {channel_count} (one per channel)",
                    line_number,
                )
            rows.append(words)
            line_numbers.append(line_number)
            self.row_total += 1
        if rows:
            self.blocks.append(_frame_block(tokens, self.skeleton, rows, line_numbers))


# The bytes a block of valid frame lines can hold (joined by LF): anything else takes the slow path.
_FAST_MOTION_BYTES = b"0123456789eE+-. \t\n"


def _fast_block(lines: list[str], channel_count: int) -> np.ndarray | None:
    """(rows, channel_count) the values of some lines by numpy's own text reader (blank lines
    skipped), or None where anything may be wrong: a character no number has, a line of
    another length, a word that is not one number (the slow path then says which).

    Within these characters numpy's reader takes exactly the words _NUMBER takes (each word
    whole, as Python's float does); the range check is the slow path's own.
    """
    text = "\n".join(lines)
    try:
        data = text.encode("ascii")
    except UnicodeEncodeError:
        return None
    if data.translate(None, _FAST_MOTION_BYTES):
        return None
    if not data.strip():
        return np.empty((0, channel_count))
    try:
        values = np.loadtxt(lines, dtype=np.float64, comments=None, ndmin=2)
    except ValueError:
        return None
    if values.shape[1] != channel_count or not (np.abs(values) <= MAX_MAGNITUDE).all():
        return None
    return values


def _frame_block(tokens: _Tokens, skeleton: Skeleton, rows: list[list[str]], line_numbers: list[int]) -> np.ndarray:
    """(len(rows), channel_count) the values of some frame lines, each checked to be a
    finite number in range (else PcaBlendError naming the first bad one)."""
    flat = list(itertools.chain.from_iterable(rows))
    motion = None
    if _MOTION_CHARACTERS.match(" ".join(flat)):
        try:
            motion = np.array(flat, dtype=np.float64).reshape(len(rows), skeleton.channel_count)
        except ValueError:
            motion = None  # e.g. '1.2.3': found and reported below
    if motion is None or not (np.abs(motion) <= MAX_MAGNITUDE).all():  # also false for NaN
        _raise_bad_value(tokens, skeleton, rows, line_numbers)
    return motion


def _raise_bad_value(
    tokens: _Tokens, skeleton: Skeleton, rows: list[list[str]], line_numbers: list[int]
) -> None:
    """The slow path: find the first value that is not a finite number in range and name it."""
    labels = skeleton.channel_labels()
    for words, line_number in zip(rows, line_numbers):
        for label, word in zip(labels, words):
            if not _NUMBER.match(word) or not math.isfinite(float(word)):
                raise tokens.error(f"{label}: expected a finite number, found {_describe(word)}", line_number)
            if abs(float(word)) > MAX_MAGNITUDE:
                raise tokens.error(f"{label}: {_describe(word)} {_OUT_OF_RANGE}", line_number)
    raise tokens.error("the motion could not be read as numbers")  # not reached for valid rows


# --- writing -----------------------------------------------------------------------------


def _format_triple(values: np.ndarray) -> str:
    return " ".join(repr(float(value)) for value in values)


def _check_writable_clip(clip: Clip) -> None:
    """Raise PcaBlendError if ``clip`` cannot be written as a BVH file that reads back the same."""
    where = f"clip '{clip.name}'"
    joints = clip.skeleton.joints
    if not joints or joints[0].parent != -1:
        raise PcaBlendError(f"{where}: the first joint must be the root (parent -1)")
    seen: set[str] = set()
    for index, joint in enumerate(joints):
        if not joint.name or any(c.isspace() for c in joint.name) or joint.name in ("{", "}"):
            raise PcaBlendError(f"{where}: joint name {joint.name!r} cannot be written to BVH")
        if joint.name in seen:
            raise PcaBlendError(f"{where}: duplicate joint name '{joint.name}'")
        seen.add(joint.name)
        # BVH lists joints depth-first, so a parent always comes before its children.
        if index > 0 and not 0 <= joint.parent < index:
            raise PcaBlendError(f"{where}: joint '{joint.name}' must come after its parent")
        if len(set(joint.channels)) != len(joint.channels) or any(
            channel not in _CHANNEL_NAMES.values() for channel in joint.channels
        ):
            raise PcaBlendError(f"{where}: joint '{joint.name}' has bad channels {joint.channels}")
        for what, triple in (("OFFSET", joint.offset), ("End Site", joint.end_site)):
            if triple is None:
                continue
            triple = np.asarray(triple, dtype=float)
            if triple.shape != (3,) or not np.isfinite(triple).all():
                raise PcaBlendError(f"{where}: joint '{joint.name}' has a bad {what} {triple}")
    if _depth_first_order(clip.skeleton) != list(range(len(joints))):
        raise PcaBlendError(f"{where}: joints are not in depth-first order, so channels would move")
    motion = np.asarray(clip.motion)
    if motion.ndim != 2 or motion.shape[1] != clip.skeleton.channel_count:
        raise PcaBlendError(
            f"{where}: motion has shape {motion.shape}, expected (frames, {clip.skeleton.channel_count})"
        )
    if not np.isfinite(motion).all():
        frame, column = np.argwhere(~np.isfinite(motion))[0]
        label = clip.skeleton.channel_labels()[column]
        raise PcaBlendError(f"{where}: frame {frame} (counting from 0), {label} is not a finite number")
    if not (0 < clip.frame_time < math.inf):
        raise PcaBlendError(f"{where}: the frame time must be positive, not {clip.frame_time}")


def _depth_first_order(skeleton: Skeleton) -> list[int]:
    children: list[list[int]] = [[] for _ in skeleton.joints]
    for index, joint in enumerate(skeleton.joints[1:], start=1):
        children[joint.parent].append(index)
    order: list[int] = []
    stack = [0]
    while stack:
        index = stack.pop()
        order.append(index)
        stack.extend(reversed(children[index]))
    return order
