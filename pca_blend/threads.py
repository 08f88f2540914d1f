"""numpy's linear algebra on one thread: for the batch command, and for the add-on's own work
inside Blender.

The core's matrices are small (K x K with K at most a few hundred, blocks of rows): starting
BLAS threads costs more than they save, and on a busy machine they fight each other (the
PCA of 1M x 180 frames took 2.7 s on one thread and 17 s on OpenBLAS's default threads on
the project's 2-core machine, see README "Core at scale"). Batch runs are also often started
many at once, one per core. OpenBLAS reads its thread count when numpy loads, so the batch
asks for one thread before that (`one_blas_thread`); a value the user set is kept.

Inside Blender numpy is loaded before any add-on, so the add-on's work asks OpenBLAS itself,
for as long as that work runs, and gives back the count it had (`single_blas_thread`): a Live
re-bake under load from another process took 2.5 times as long with OpenBLAS's two threads
as with one. It finds the OpenBLAS that numpy bundles (numpy.libs or .dylibs beside numpy);
with another BLAS (Accelerate, MKL) or a thread count the user set, it changes nothing.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import glob
import os
import sys
from collections.abc import Iterator

THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
# OpenBLAS's thread calls, as numpy's wheels name them (scipy-openblas since numpy 2; 1.26 had openblas64_).
_OPENBLAS_NAMES = ("scipy_openblas{}64_", "scipy_openblas{}", "openblas{}64_", "openblas{}")


def one_blas_thread() -> bool:
    """Ask for one BLAS thread where numpy has not loaded yet; True if it could be asked."""
    if "numpy" in sys.modules:
        return False
    for name in THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
    return True


@functools.cache
def _openblas_threads():
    """(get, set) of the thread count of the OpenBLAS numpy loaded, or None."""
    numpy = sys.modules.get("numpy")
    if numpy is None:
        return None
    package = os.path.dirname(numpy.__file__)
    libraries = (glob.glob(os.path.join(os.path.dirname(package), "numpy.libs", "*openblas*"))
                 + glob.glob(os.path.join(package, ".dylibs", "*openblas*")))
    for path in libraries:
        try:
            library = ctypes.CDLL(path)  # the copy numpy loaded: the same handle
        except OSError:
            continue
        for name in _OPENBLAS_NAMES:
            get = getattr(library, name.format("_get_num_threads"), None)
            put = getattr(library, name.format("_set_num_threads"), None)
            if get is not None and put is not None:
                get.restype, get.argtypes = ctypes.c_int, []
                put.restype, put.argtypes = None, [ctypes.c_int]
                return get, put
    return None


def blas_threads() -> int | None:
    """The thread count of numpy's bundled OpenBLAS, or None where it is not found."""
    found = _openblas_threads()
    return None if found is None else int(found[0]())


@contextlib.contextmanager
def single_blas_thread() -> Iterator[None]:
    """Run the block with numpy's OpenBLAS on one thread (see the module note), then give
    back the count it had; nothing changes where a thread count was set in the environment
    or no OpenBLAS is found."""
    found = None if any(name in os.environ for name in THREAD_VARIABLES) else _openblas_threads()
    before = None if found is None else found[0]()
    if before is None or before == 1:
        yield
        return
    found[1](1)
    try:
        yield
    finally:
        found[1](before)
