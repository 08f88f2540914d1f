"""The batch command's numpy runs its linear algebra on one thread.

The core's matrices are small (K x K with K at most a few hundred, blocks of rows): starting
BLAS threads costs more than they save, and on a busy machine they fight each other (the
PCA of 1M x 180 frames took 2.7 s on one thread and 17 s on OpenBLAS's default threads on
the project's 2-core machine, see README "Core at scale"). Batch runs are also often started
many at once, one per core. OpenBLAS reads its thread count when numpy loads, so this must
run before that; a value the user set is kept.
"""

from __future__ import annotations

import os
import sys

THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def one_blas_thread() -> bool:
    """Ask for one BLAS thread where numpy has not loaded yet; True if it could be asked."""
    if "numpy" in sys.modules:
        return False
    for name in THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
    return True
