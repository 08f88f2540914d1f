"""numpy's linear algebra on one thread: for the batch command, and for the add-on's own work
inside Blender.

The core's matrices are small (K x K with K at most a few hundred, blocks of rows): starting
BLAS threads costs more than they save, and on a busy machine they fight each other (the
PCA of 1M x 180 frames took 2.7 s on one thread and 17 s on OpenBLAS's default threads on
the project's 2-core machine, see README "Core at scale"). Batch runs are also often started
many at once, one per core. OpenBLAS reads its thread count when numpy loads, so the batch
asks for one thread before that (`one_blas_thread`); a value the user set is kept.

Inside Blender numpy is loaded before any add-on, so the add-on's work asks OpenBLAS itself,
for as long as each step runs (`core.blas.single_blas_thread`, which the core's entry points
use too): a Live re-bake under load from another process took 2.5 times as long with
OpenBLAS's two threads as with one.
"""

from __future__ import annotations

import os
import sys

from .core.blas import THREAD_VARIABLES


def one_blas_thread() -> bool:
    """Ask for one BLAS thread where numpy has not loaded yet; True if it could be asked."""
    if "numpy" in sys.modules:
        return False
    for name in THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
    return True
