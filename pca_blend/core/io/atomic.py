"""Writing files so that a failure never leaves a partial file or clobbers an existing one.

Everything is written to a dot-prefixed temporary file in the target's own folder (so the
final rename never crosses file systems), flushed to disk, then renamed over the target with
``os.replace``, which is atomic on POSIX and Windows.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from ..errors import PcaBlendError

StrPath = str | os.PathLike


def check_writable(path: StrPath, *, force: bool) -> None:
    """Raise PcaBlendError unless ``path`` may be written: its folder exists and it does not,
    or ``force`` allows overwriting it."""
    target = Path(path)
    folder = target.parent
    if not folder.exists():
        raise PcaBlendError(f"{path}: cannot write: folder '{folder}' does not exist")
    if not folder.is_dir():
        raise PcaBlendError(f"{path}: cannot write: '{folder}' is not a folder")
    if target.is_dir():
        raise PcaBlendError(f"{path}: cannot write: it is a folder")
    if target.exists() and not force:
        raise PcaBlendError(f"{path}: file exists; use --force (force=True) to overwrite it")
    # Only trying tells whether the folder takes a new file (read-only mounts, /proc, full disks).
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".probe", dir=folder)
    except OSError as error:
        raise PcaBlendError(f"{path}: cannot write in '{folder}': {error.strerror or error}") from None
    os.close(fd)
    _remove_quietly(probe)


def _temp_name(path: Path, suffix: str) -> tuple[int, str]:
    """A new, empty, dot-prefixed temporary file next to ``path``: (open fd, its path)."""
    try:
        # ".tmp" then the suffix: writers that want an extension (".blend") find it last.
        fd, temp_path = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + suffix, dir=path.parent)
        # mkstemp makes the file private (0600); an output should get the usual permissions.
        os.chmod(temp_path, 0o666 & ~_current_umask())
        return fd, temp_path
    except OSError as error:
        raise PcaBlendError(f"{path}: cannot write: {error.strerror or error}") from error


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _remove_quietly(temp_path: StrPath) -> None:
    with contextlib.suppress(OSError):
        os.remove(temp_path)


def _fsync_folder(folder: Path) -> None:
    # Makes the rename itself durable; folders cannot be opened like this on Windows.
    if os.name != "posix":
        return
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def replace_atomic(temp_path: StrPath, path: StrPath) -> None:
    """Rename ``temp_path`` over ``path`` in one step; on failure remove ``temp_path``.

    Raises PcaBlendError naming ``path``; the previous ``path`` is then untouched.
    """
    try:
        os.replace(temp_path, path)
    except OSError as error:
        _remove_quietly(temp_path)
        raise PcaBlendError(f"{path}: cannot write: {error.strerror or error}") from error
    _fsync_folder(Path(path).parent)


def write_text_atomic(path: StrPath, text: str, *, force: bool = False) -> None:
    """Write ``text`` (UTF-8, line ends as given) to ``path`` atomically.

    Refuses an existing file unless ``force``; on any failure no temporary file remains and
    an existing ``path`` is untouched.
    """
    check_writable(path, force=force)
    target = Path(path)
    fd, temp_path = _temp_name(target, "")
    try:
        # newline="" writes the text's own line ends, so LF stays LF on Windows too.
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
    except OSError as error:
        _remove_quietly(temp_path)
        raise PcaBlendError(f"{path}: cannot write: {error.strerror or error}") from error
    except BaseException:
        _remove_quietly(temp_path)
        raise
    replace_atomic(temp_path, target)


class StagedOutputs:
    """Temporary files beside several outputs, written one by one, that replace their targets
    together (see `staged_outputs`)."""

    def __init__(self) -> None:
        self._temporary: dict[str, str] = {}

    def _add(self, path: StrPath) -> str:
        target = Path(path)
        fd, temp_path = _temp_name(target, target.suffix)  # created exclusively, never through a link
        os.close(fd)
        self._temporary[str(path)] = temp_path
        return temp_path

    def write_text(self, path: StrPath, text: str) -> None:
        """Write ``text`` (UTF-8, line ends as given) to the temporary file of ``path``."""
        temp_path = self._add(path)
        try:
            fd = os.open(temp_path, os.O_WRONLY | os.O_TRUNC | getattr(os, "O_NOFOLLOW", 0))
            with os.fdopen(fd, "w", encoding="utf-8", newline="") as handle:
                handle.write(text)
                handle.flush()
                os.fsync(handle.fileno())
        except OSError as error:
            raise PcaBlendError(f"{path}: cannot write: {error.strerror or error}") from error

    def fresh_path(self, path: StrPath) -> str:
        """A reserved temporary name for ``path`` that does not exist yet, for writers that
        create their file themselves (Blender's ``save_as_mainfile`` then makes no backup)."""
        temp_path = self._add(path)
        os.remove(temp_path)
        return temp_path

    def _commit(self) -> None:
        for path, temp_path in self._temporary.items():
            if not os.path.exists(temp_path):
                raise PcaBlendError(f"{path}: cannot write: nothing was written to the temporary file")
        for path, temp_path in self._temporary.items():
            replace_atomic(temp_path, path)

    def _discard(self) -> None:
        for temp_path in self._temporary.values():
            _remove_quietly(temp_path)


@contextlib.contextmanager
def staged_outputs() -> Iterator[StagedOutputs]:
    """Stage outputs beside their targets; all replace their targets only when the block
    succeeds (each with an atomic rename), and on any failure every temporary file goes."""
    staged = StagedOutputs()
    try:
        yield staged
        staged._commit()
    finally:
        staged._discard()  # after a commit nothing is left to remove
