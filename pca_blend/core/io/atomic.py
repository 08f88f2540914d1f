"""The one way pca_blend writes a user's file: never a partial file, never through a link,
never over an existing file unless asked, and several outputs replaced together.

Each output is written into a private folder (mode 0700, named ``.pca_blend-<pid>-<random>.tmp``)
made in the target's own folder, so the final rename never crosses file systems and nobody
can plant a link in the way: files are created with ``O_CREAT | O_EXCL | O_NOFOLLOW``,
flushed to disk, then renamed over the target with ``os.replace`` (atomic on POSIX and
Windows). Writers that make their file themselves (Blender's save) get a fresh name in the
private folder. `check_writable` tries all of this once with the real name before any work,
so a name too long for the file system or a folder that takes no file is found at once;
`check_free_space` compares the free space with what the outputs will take.
"""

from __future__ import annotations

import contextlib
import os
import stat
from collections.abc import Iterator, Mapping
from pathlib import Path

from ..errors import PcaBlendError
from . import interrupts, temporaries
from .messages import file_kind, quote

StrPath = str | os.PathLike

_NEW_FILE = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)


def _reason(error: OSError) -> str:
    return error.strerror or str(error) or type(error).__name__


def _names_a_folder(path: StrPath) -> bool:
    text = os.fspath(path)
    text = text.decode("utf-8", "surrogateescape") if isinstance(text, bytes) else text
    return text.endswith(tuple(sep for sep in (os.sep, os.altsep) if sep))


def check_target(path: StrPath, *, force: bool) -> None:
    """Raise PcaBlendError unless ``path`` may become a regular file: not a name ending in '/',
    in a folder that exists, not an existing folder, device, FIFO or socket (nor a link to
    one), and not an existing file unless ``force``."""
    if not os.fspath(path):
        raise PcaBlendError("an output path is empty")
    if _names_a_folder(path):
        raise PcaBlendError(f"{quote(path)}: cannot write: the name ends in '/', so it names a folder, not a file")
    target = Path(path)
    folder = target.parent
    if not folder.exists():
        raise PcaBlendError(f"{quote(path)}: cannot write: folder {quote(folder)} does not exist")
    if not folder.is_dir():
        raise PcaBlendError(f"{quote(path)}: cannot write: {quote(folder)} is not a folder")
    try:
        own = os.lstat(target)
    except FileNotFoundError:
        return
    except OSError as error:
        raise PcaBlendError(f"{quote(path)}: cannot write: {_reason(error)}") from None
    try:
        pointed = os.stat(target).st_mode if stat.S_ISLNK(own.st_mode) else own.st_mode
    except OSError:  # a link to nothing: the rename replaces the link itself
        pointed = stat.S_IFREG
    kind = file_kind(pointed)
    if kind == "a folder":
        raise PcaBlendError(f"{quote(path)}: cannot write: it is a folder")
    if kind is not None:
        raise PcaBlendError(f"{quote(path)}: cannot write: it is {kind}, not a regular file")
    if not force:
        raise PcaBlendError(f"{quote(path)}: file exists; use --force (force=True) to overwrite it")


def check_writable(path: StrPath, *, force: bool, side_names: tuple[str, ...] = ()) -> None:
    """`check_target`, then try the write for real: make the private folder beside ``path``
    and a file in it with the output's own name (and each of ``side_names``, e.g. Blender's
    ``name@``), then remove them. Finds read-only folders, names too long for the file
    system and folders that take no file."""
    check_target(path, force=force)
    folder = str(Path(path).parent)
    temporaries.remove_stale(folder)
    try:
        staging = temporaries.make_private_folder(folder)
    except OSError as error:
        raise PcaBlendError(f"{quote(path)}: cannot write in {quote(folder)}: {_reason(error)}") from None
    try:
        for name in (Path(path).name, *(Path(path).name + side for side in side_names)):
            try:
                os.close(os.open(os.path.join(staging, name), _NEW_FILE, 0o600))
            except OSError as error:
                raise PcaBlendError(f"{quote(path)}: cannot write: {_reason(error)}") from None
    finally:
        temporaries.remove(staging)


def free_bytes(folder: StrPath) -> int | None:
    """Bytes an unprivileged user may still write in ``folder``'s file system (None if unknown)."""
    try:
        info = os.statvfs(folder)
    except (OSError, AttributeError):  # no statvfs on Windows
        return None
    return info.f_bavail * info.f_frsize


def check_free_space(needs: Mapping[str, int]) -> None:
    """Raise PcaBlendError naming the output when its file system lacks the space the outputs
    on it will take (``needs``: output path -> estimated bytes, generous)."""
    by_device: dict[int, list[tuple[str, int]]] = {}
    for path, size in needs.items():
        folder = str(Path(path).parent)
        try:
            device = os.stat(folder).st_dev
        except OSError:
            continue
        by_device.setdefault(device, []).append((path, size))
    for outputs in by_device.values():
        free = free_bytes(Path(outputs[0][0]).parent)
        total = sum(size for _, size in outputs)
        if free is not None and free < total:
            named = ", ".join(quote(path) for path, _ in outputs)
            raise PcaBlendError(
                f"{named}: not enough free space: {free / 1e6:,.1f} MB free, the outputs need about "
                f"{total / 1e6:,.1f} MB")


def _fsync_folder(folder: StrPath) -> None:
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
        with contextlib.suppress(OSError):
            os.remove(temp_path)
        raise PcaBlendError(f"{quote(path)}: cannot write: {_reason(error)}") from error
    temporaries.note_written(os.fspath(path))
    _fsync_folder(Path(path).parent)


def write_new_file(path: StrPath, data: bytes, *, name: StrPath | None = None) -> None:
    """Create ``path``, which must not exist (``O_CREAT | O_EXCL | O_NOFOLLOW``), write ``data``
    and flush it to disk. Meant for files in a private folder; an error names ``name`` (the
    file the temporary one stands for), else ``path``."""
    try:
        fd = os.open(path, _NEW_FILE, 0o666)  # the umask applies, as for any new file
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
    except OSError as error:
        raise PcaBlendError(f"{quote(name or path)}: cannot write: {_reason(error)}") from error


def write_text_atomic(path: StrPath, text: str, *, force: bool = False) -> None:
    """Write ``text`` (UTF-8, line ends as given) to ``path`` atomically.

    Refuses an existing file unless ``force``; on any failure no temporary file remains and
    an existing ``path`` is untouched.
    """
    check_target(path, force=force)
    with staged_outputs() as staged:
        staged.write_text(path, text)


class StagedOutputs:
    """Temporary files beside several outputs, written one by one, that replace their targets
    together (see `staged_outputs`)."""

    def __init__(self) -> None:
        self._temporary: dict[str, str] = {}  # output -> its file in a private folder
        self._folders: dict[str, str] = {}  # the outputs' folder -> the private folder in it

    def _add(self, path: StrPath) -> str:
        target = Path(path)
        folder = str(target.parent)
        if folder not in self._folders:
            temporaries.remove_stale(folder)
            try:
                self._folders[folder] = temporaries.make_private_folder(folder)
            except OSError as error:
                raise PcaBlendError(f"{quote(path)}: cannot write in {quote(folder)}: {_reason(error)}") from None
        temp_path = os.path.join(self._folders[folder], target.name)
        if temp_path in self._temporary.values():
            raise PcaBlendError(f"{quote(path)}: staged twice")
        self._temporary[os.fspath(path)] = temp_path
        return temp_path

    def write_text(self, path: StrPath, text: str) -> None:
        """Write ``text`` (UTF-8, line ends as given) to the temporary file of ``path``."""
        self.write_bytes(path, text.encode("utf-8", "surrogateescape"))

    def write_bytes(self, path: StrPath, data: bytes) -> None:
        """Write ``data`` to the temporary file of ``path``, created new and flushed to disk."""
        write_new_file(self._add(path), data, name=path)

    def fresh_path(self, path: StrPath) -> str:
        """A reserved temporary name for ``path`` that does not exist yet, for writers that
        create their file themselves (Blender's ``save_as_mainfile`` then makes no backup).
        It lies in a folder only this user can enter, so nothing can be planted there."""
        return self._add(path)

    def _commit(self) -> None:
        for path, temp_path in self._temporary.items():
            if not os.path.isfile(temp_path) or os.path.islink(temp_path):
                raise PcaBlendError(f"{quote(path)}: cannot write: nothing was written to the temporary file")
        with interrupts.deferred():  # a signal now waits until every output is in place
            for path, temp_path in self._temporary.items():
                replace_atomic(temp_path, path)

    def _discard(self) -> None:
        for folder in self._folders.values():
            temporaries.remove(folder)
        self._folders.clear()


@contextlib.contextmanager
def staged_outputs() -> Iterator[StagedOutputs]:
    """Stage outputs beside their targets; all replace their targets only when the block
    succeeds (each with an atomic rename), and on any failure every temporary file goes."""
    staged = StagedOutputs()
    try:
        yield staged
        staged._commit()
    finally:
        staged._discard()  # after a commit only the emptied private folders are left to remove
