"""Ctrl-C, SIGTERM and SIGHUP in the batch command: every temporary file goes, one line says so.

The handler does not raise into the work (an exception raised inside a Blender operator comes
back as that operator's failure, which once made a Ctrl-C read as bad input); it removes the
run's temporary paths (`temporaries.remove_all`), writes one line to the terminal's stderr
(kept aside at install time, since Blender's output may be silenced at that moment) and ends
the process with 128 + the signal's number: 130, 143, 129. While outputs are being put in
place (`deferred`) a signal waits until the last one is, so a run ends with all of its outputs
or none. SIGKILL cannot be caught: see `temporaries.remove_stale`.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import sys
import threading
from collections.abc import Iterator

from . import temporaries
from .messages import quote

SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))

_stderr_fd: int | None = None
_deferring = 0
_pending: int | None = None


def exit_code(signum: int) -> int:
    """The shell's status for a run ended by signal ``signum`` (130 for SIGINT, 143 for SIGTERM)."""
    return 128 + signum


def message(signum: int) -> str:
    """The one line an interrupted run ends with."""
    name = signal.Signals(signum).name
    written = temporaries.written()
    if written:
        return f"pca_blend: interrupted ({name}) after writing {', '.join(quote(path) for path in written)}"
    return f"pca_blend: interrupted ({name}): nothing written"


def _remove_blender_session_folder() -> None:
    """Blender's own temporary folder, which it removes only when it exits normally."""
    bpy = sys.modules.get("bpy")
    with contextlib.suppress(Exception):
        folder = os.path.normpath(bpy.app.tempdir)
        if os.path.basename(folder).startswith("blender_"):
            shutil.rmtree(folder, ignore_errors=True)


def _end(signum: int) -> None:
    temporaries.remove_all()
    _remove_blender_session_folder()
    line = (message(signum) + "\n").encode("utf-8", "backslashreplace")
    with contextlib.suppress(OSError, ValueError):
        sys.stderr.flush()
    if _stderr_fd is not None:
        with contextlib.suppress(OSError):
            os.write(_stderr_fd, line)
    os._exit(exit_code(signum))


def _handle(signum: int, frame) -> None:
    global _pending
    if _deferring:
        _pending = _pending or signum
        return
    _end(signum)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Hold a signal that arrives inside the block until it ends (then the run ends)."""
    global _deferring
    _deferring += 1
    try:
        yield
    finally:
        _deferring -= 1
        if not _deferring and _pending is not None:
            _end(_pending)


@contextlib.contextmanager
def ending_cleanly() -> Iterator[None]:
    """Inside the block, SIGINT, SIGTERM and SIGHUP end the process cleanly (see the module).

    Only in the main thread (where Python runs signal handlers); the previous handlers come
    back after the block.
    """
    global _stderr_fd
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {signum: signal.getsignal(signum) for signum in SIGNALS}
    if _stderr_fd is None:
        with contextlib.suppress(OSError):
            _stderr_fd = os.dup(2)
    for signum in SIGNALS:
        signal.signal(signum, _handle)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler if handler is not None else signal.SIG_DFL)


def install() -> None:
    """Make SIGINT, SIGTERM and SIGHUP end the process cleanly from now on (for `__main__`,
    before the slow imports, so even a Ctrl-C while numpy and bpy load prints no traceback)."""
    global _stderr_fd
    if threading.current_thread() is not threading.main_thread():
        return
    if _stderr_fd is None:
        with contextlib.suppress(OSError):
            _stderr_fd = os.dup(2)
    for signum in SIGNALS:
        signal.signal(signum, _handle)
