"""Which files a run may write: never one of its inputs, never one file twice.

Two names are the same file when they resolve to the same path (``./B.bvh``, ``dir/../B.bvh``,
a symbolic link) or, for files that exist, when they have the same device and inode (a hard
link). Outputs are checked against every input and against one another before any work.
"""

from __future__ import annotations

import os
from collections.abc import Mapping

from ..errors import PcaBlendError
from .messages import quote


def _identities(path: str | os.PathLike) -> set:
    """Everything that makes two names one file: the resolved path, and (device, inode) if it exists."""
    found: set = {("path", os.path.realpath(path))}
    try:
        info = os.stat(path)
    except OSError:
        return found
    found.add(("inode", info.st_dev, info.st_ino))
    return found


def same_file(first: str | os.PathLike, second: str | os.PathLike) -> bool:
    """Do the two names lead to one file (same resolved path, or same device and inode)?"""
    return bool(_identities(first) & _identities(second))


def check_outputs_apart(inputs: Mapping[str, str | os.PathLike], outputs: Mapping[str, str | os.PathLike]) -> None:
    """Raise PcaBlendError (one line) if an output is one of the inputs or two outputs are one file.

    ``inputs`` and ``outputs`` map a label for messages (``A``, ``-o``, ``--report``) to a path.
    """
    inputs_seen = {label: _identities(path) for label, path in inputs.items()}
    outputs_seen: dict[str, set] = {}
    for flag, path in outputs.items():
        mine = _identities(path)
        for label, theirs in inputs_seen.items():
            if mine & theirs:
                raise PcaBlendError(f"{flag} {quote(path)} is the input {label} ({quote(inputs[label])}): "
                                    "an output must never replace an input")
        for other, theirs in outputs_seen.items():
            if mine & theirs:
                raise PcaBlendError(f"{other} and {flag} are one file ({quote(path)}): the outputs -o, "
                                    "--report, --save-blend and --preview must be different files")
        outputs_seen[flag] = mine
