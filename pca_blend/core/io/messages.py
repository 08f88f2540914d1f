"""How names and messages are shown to a user: quoted, on one line, valid UTF-8, not too long.

A file name is any bytes but '/' and NUL: non-UTF-8 bytes (Python keeps them as lone
surrogates), newlines, control characters. Messages quote names with `quote` so every byte
is visible and the message stays one line; Blender, whose strings are UTF-8, gets
`blender_text`; the JSON report gets `json_text`. `cut_message` holds a message to
`MAX_MESSAGE_CHARS`.
"""

from __future__ import annotations

import os
import re
import stat

# Longer messages are cut (a 200,000-character recipe once made a 200,000-character line).
MAX_MESSAGE_CHARS = 300

_COLUMN = re.compile(r"at column \d+")
_SURROGATES = range(0xDC80, 0xDD00)  # how os.fsdecode keeps the bytes 0x80..0xff of a bad name


def _text(name: str | bytes | os.PathLike) -> str:
    """The name as a str, bytes that are not UTF-8 kept as lone surrogates."""
    name = os.fspath(name)
    if isinstance(name, bytes):
        return name.decode("utf-8", "surrogateescape")
    return name


def quote(name: str | bytes | os.PathLike) -> str:
    """The name in single quotes, every character visible: repr-style escapes for quotes,
    backslashes, newlines and other unprintable characters, and ``\\xNN`` for each byte that
    is not UTF-8 (so ``b'bad\\xff.bvh'`` shows as ``'bad\\xff.bvh'``)."""
    shown = []
    for char in _text(name):
        if ord(char) in _SURROGATES:
            shown.append(f"\\x{ord(char) - 0xDC00:02x}")
        elif char in "'\\":
            shown.append("\\" + char)
        elif char.isprintable():
            shown.append(char)
        else:
            shown.append(repr(char)[1:-1])  # \n, \t, \x00, \u2028, a lone surrogate
    return "'" + "".join(shown) + "'"


def blender_text(name: str | bytes | os.PathLike) -> str:
    """The name as valid UTF-8 for Blender (object, action and property names): each byte
    that is not UTF-8 becomes U+FFFD, so ``bad\\xff`` is named ``bad\ufffd``."""
    return _text(name).encode("utf-8", "surrogateescape").decode("utf-8", "replace")


def json_text(name: str | bytes | os.PathLike) -> str:
    """The name as valid Unicode for a JSON report: bytes that are not UTF-8 as ``\\xNN``."""
    return _text(name).encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")


def file_kind(mode: int) -> str | None:
    """What a file that is not a regular file is ('a folder', 'a device', ...), for messages;
    None for a regular file."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def cut_message(text: str, limit: int = MAX_MESSAGE_CHARS) -> str:
    """The message in at most ``limit`` characters: whole when it fits, else its first line,
    cut in the middle so that its end and the 'at column N' it names stay."""
    if len(text) <= limit:
        return text
    lines = text.splitlines()
    line = lines[0] if lines else ""
    if len(line) <= limit:
        return line
    columns = list(_COLUMN.finditer(line))
    if columns and columns[-1].end() < limit:  # the column is in the part that fits
        return line[: limit - 1] + "…"
    tail_start = len(line) - limit // 3
    if columns:  # keep the column and a little of what leads up to it ("unmatched ')' at column 801")
        tail_start = min(tail_start, columns[-1].start() - limit // 5)
    tail = line[tail_start:]
    if len(tail) > limit // 2:
        tail = tail[: limit // 2 - 1] + "…"
    return line[: limit - len(tail) - 1] + "…" + tail


class QuotedPath(os.PathLike):
    """A path that opens as itself and prints quoted: messages that format it with ``{path}``
    name it the way `quote` does, while ``open`` and ``pathlib`` see the real name."""

    def __init__(self, path: str | bytes | os.PathLike) -> None:
        self.path = os.fspath(path)

    def __fspath__(self):
        return self.path

    def __str__(self) -> str:
        return quote(self.path)

    __repr__ = __str__
