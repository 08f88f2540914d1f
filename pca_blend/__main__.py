"""`python -m pca_blend A.bvh B.bvh -o OUT.bvh ...`: the batch command under the bpy module."""

import sys

from .threads import one_blas_thread

one_blas_thread()  # before numpy loads (threads.py says why)

from .core.io import interrupts  # noqa: E402

# Before numpy and bpy load (seconds): a Ctrl-C even then ends with one line, not a traceback.
interrupts.install()

from .cli import leave, main, script_arguments  # noqa: E402  (after the handlers, on purpose)

leave(main(script_arguments(sys.argv)))
