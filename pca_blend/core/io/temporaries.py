"""The temporary files and folders of a run: named so they are recognised, removed however
the run ends.

Every temporary path of pca_blend carries the process id in its name: ``.pca_blend-<pid>-<random>.tmp``
beside an output (a private folder the outputs are staged in), ``pca_blend_import_<pid>_<random>``
in the temporary folder (the importer's copies) and ``pca_blend_run_<pid>_<random>`` there (the
batch command's folder for Blender's own temporary files). While the run lives, each is registered here,
so a signal handler can remove them all (`remove_all`). A run killed with SIGKILL cannot
clean up; the next run that stages files in the same folder removes the temporary paths of
processes that no longer exist (`remove_stale`), never those of a live run.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import shutil
import tempfile
from collections.abc import Iterator

OUTPUT_PREFIX = ".pca_blend-"  # beside the outputs: hidden, like an editor's swap file
IMPORT_PREFIX = "pca_blend_import_"  # in the temporary folder
RUN_PREFIX = "pca_blend_run_"  # in the temporary folder
_STALE = re.compile(r"(?:\.pca_blend-|pca_blend_import_|pca_blend_run_)(\d+)[-_]")

_live: list[str] = []  # this process's temporary paths, newest last
_written: list[str] = []  # outputs this process put in place


def _new_name(prefix: str, separator: str, suffix: str) -> str:
    return f"{prefix}{os.getpid()}{separator}{secrets.token_hex(4)}{suffix}"


def make_private_folder(parent: str, *, prefix: str = OUTPUT_PREFIX, separator: str = "-",
                        suffix: str = ".tmp") -> str:
    """A new folder only this user can enter, in ``parent``, registered for removal.

    Registered before it is made, so a signal between the two leaves nothing behind; made
    with mkdir (which never follows a link and fails on any existing name).
    """
    for _ in range(100):
        path = os.path.join(parent, _new_name(prefix, separator, suffix))
        _live.append(path)
        try:
            os.mkdir(path, 0o700)
            return path
        except FileExistsError:
            _forget(path)
        except BaseException:
            _forget(path)
            raise
    raise FileExistsError(f"no free temporary name in {parent}")


def make_import_folder() -> str:
    """A private folder in the temporary folder for the importer's copies (see `make_private_folder`)."""
    folder = tempfile.gettempdir()
    remove_stale(folder)
    return make_private_folder(folder, prefix=IMPORT_PREFIX, separator="_", suffix="")


@contextlib.contextmanager
def blender_temporary_folder() -> Iterator[None]:
    """Inside the block, Blender (when it loads in it) keeps its session files in a private
    folder of this run, ``pca_blend_run_<pid>_<random>`` in the temporary folder: Blender
    names its own folder without a process id, so a killed run's could not be told from a
    live one's. The folder goes at the end of the block and on a signal."""
    folder = tempfile.gettempdir()  # read (and kept by tempfile) before TMPDIR changes below
    remove_stale(folder)
    run_folder = make_private_folder(folder, prefix=RUN_PREFIX, separator="_", suffix="")
    saved = os.environ.get("TMPDIR")
    os.environ["TMPDIR"] = run_folder
    try:
        yield
    finally:
        if saved is None:
            os.environ.pop("TMPDIR", None)
        else:
            os.environ["TMPDIR"] = saved
        remove(run_folder)


def _forget(path: str) -> None:
    with contextlib.suppress(ValueError):
        _live.remove(path)


def remove(path: str) -> None:
    """Remove a temporary file or folder of this run (quietly if it is gone) and forget it."""
    _remove_path(path)
    _forget(path)


def _remove_path(path: str) -> None:
    with contextlib.suppress(OSError):
        if os.path.isdir(path) and not os.path.islink(path):
            shutil.rmtree(path, ignore_errors=True)  # never follows links inside
        else:
            os.remove(path)


def remove_all() -> None:
    """Remove every temporary path this process still has (for a signal handler: no exceptions)."""
    for path in reversed(list(_live)):
        _remove_path(path)
    _live.clear()


def live() -> list[str]:
    """The temporary paths this process has now."""
    return list(_live)


def note_written(path: str) -> None:
    """Remember that ``path`` was put in place, so an interrupted run can say what it wrote."""
    _written.append(path)


def written() -> list[str]:
    """The outputs this process has put in place."""
    return list(_written)


@contextlib.contextmanager
def recording_written() -> Iterator[None]:
    """Start a run with nothing written; forget its outputs after it."""
    _written.clear()
    try:
        yield
    finally:
        _written.clear()


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):  # another user's process; a nonsense pid
        return True
    return True


def stale_entries(folder: str) -> list[str]:
    """The temporary paths of dead pca_blend processes in ``folder``."""
    try:
        entries = os.listdir(folder)
    except OSError:
        return []
    stale = []
    for name in entries:
        match = _STALE.match(name)
        if match and not _alive(int(match.group(1))):
            stale.append(os.path.join(folder, name))
    return stale


def remove_stale(folder: str) -> None:
    """Remove what killed pca_blend runs left in ``folder``; a live run's files stay."""
    for path in stale_entries(folder):
        _remove_path(path)
