"""What a run takes in, checked before anything is read: input files and the frame count.

An input must be a regular file (a FIFO would block the reader for ever, a device such as
/dev/zero never ends) of at most `MAX_INPUT_BYTES`; a BVH file that starts with NUL bytes is
no BVH text and is refused after reading one block, not the whole file (FBX, glTF binary and
.blend files are binary: Blender's importers read them). The analysis takes at
most `MAX_FRAMES` frames (README, "Safety").
"""

from __future__ import annotations

import os

from ..errors import PcaBlendError
from .messages import file_kind, quote
from ..align.modes import MAX_ANALYSIS_FRAMES

MAX_INPUT_BYTES = 2 * 1024**3  # 2 GiB: ten times the longest capture take; the reader holds a file in memory
# The largest frame count of the analysis: memory and time grow linearly with it (about 2.4 GB
# and 30 s at this bound for a 31-joint skeleton); 100,000 frames are 55 minutes at 30 fps.
# Gait-cycle alignment holds its cycles to the same total (align.modes).
MAX_FRAMES = MAX_ANALYSIS_FRAMES

_SNIFF_BYTES = 64 * 1024
_UTF16_MARKS = (b"\xff\xfe", b"\xfe\xff")


def check_input_file(path: str | os.PathLike, *, kind: str = "BVH") -> None:
    """Raise PcaBlendError naming ``path`` unless it is a readable regular file (or a link to
    one) of at most MAX_INPUT_BYTES and, for a BVH file (`kind`; else e.g. "FBX", "glTF",
    ".blend"), its first block holds no NUL byte. Never blocks: a FIFO is refused from its
    status, and the file is opened without waiting for a writer."""
    try:
        info = os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        raise PcaBlendError(f"{quote(path)}: no such file") from None
    except OSError as error:
        raise PcaBlendError(f"{quote(path)}: cannot read: {error.strerror or error}") from None
    _check_status(path, info, kind)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except OSError as error:
        raise PcaBlendError(f"{quote(path)}: cannot read: {error.strerror or error}") from None
    try:
        _check_status(path, os.fstat(fd), kind)  # the file opened is the file checked
        first = os.read(fd, _SNIFF_BYTES)
    except OSError as error:
        raise PcaBlendError(f"{quote(path)}: cannot read: {error.strerror or error}") from None
    finally:
        os.close(fd)
    if kind == "BVH" and b"\x00" in first and not first.startswith(_UTF16_MARKS):  # UTF-16 gets its own message from the reader
        raise PcaBlendError(f"{quote(path)}: not a text file (it holds NUL characters; save UTF-16 files as UTF-8)")


def _check_status(path, info: os.stat_result, kind: str) -> None:
    special = file_kind(info.st_mode)
    if special == "a folder":
        raise PcaBlendError(f"{quote(path)}: is a folder, not a {kind} file")
    if special is not None:
        raise PcaBlendError(f"{quote(path)}: is {special}, not a regular file; pca_blend reads regular files only")
    if info.st_size > MAX_INPUT_BYTES:
        raise PcaBlendError(f"{quote(path)}: is {info.st_size:,} bytes; pca_blend reads {kind} files of at most "
                            f"{MAX_INPUT_BYTES:,} bytes (2 GiB)")


def check_frames(frame_count: int | None) -> None:
    """Raise PcaBlendError unless the requested frame count is None or 2..MAX_FRAMES."""
    if frame_count is None:
        return
    if frame_count < 2:
        raise PcaBlendError(f"--frames must be at least 2, got {frame_count}")
    if frame_count > MAX_FRAMES:
        raise PcaBlendError(f"--frames must be at most {MAX_FRAMES:,} (memory and time grow with it), "
                            f"got {frame_count:,}")
