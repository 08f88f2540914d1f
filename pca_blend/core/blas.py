"""numpy's BLAS on one thread while the core works (its public entry points, the Blender
layer's steps): the core's matrices are small (K x K with K at most a few hundred, blocks of
rows, stacks of 3 x 3), where starting BLAS threads costs more than they give, and where a
thread waits for another that a busy machine has not scheduled (README, "Core at scale").

OpenBLAS reads its thread count when numpy loads; later, only its own calls change it. This
finds the OpenBLAS numpy bundles (numpy.libs or .dylibs beside numpy), asks it for one thread
for as long as a block runs (`single_blas_thread`) and gives back the count it had. With
another BLAS (Accelerate, MKL), or a thread count set in the environment (the user's choice,
or the batch command's, made before numpy loaded: `pca_blend.threads`), nothing changes.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import glob
import os
import sys
from collections.abc import Callable, Iterator

THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
# OpenBLAS's thread calls, as numpy's wheels name them (scipy-openblas since numpy 2; 1.26 had openblas64_).
_OPENBLAS_NAMES = ("scipy_openblas{}64_", "scipy_openblas{}", "openblas{}64_", "openblas{}")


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
    or no OpenBLAS is found. Blocks inside blocks find one thread and leave it."""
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


def on_one_blas_thread(function: Callable) -> Callable:
    """``function`` run within `single_blas_thread` (the core's entry points)."""

    @functools.wraps(function)
    def run(*args, **kwargs):
        with single_blas_thread():
            return function(*args, **kwargs)

    return run
