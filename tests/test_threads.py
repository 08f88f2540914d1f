"""The batch command's one BLAS thread (pca_blend.threads.py)."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_the_batch_entry_points_ask_for_one_blas_thread_before_numpy_loads():
    """`python -m pca_blend` and `batch.py` set the BLAS thread count before anything imports
    numpy (OpenBLAS reads it once, at load), and keep a count the user set."""
    probe = ("import os, sys, runpy; sys.argv = ['pca_blend', '--version']\n"
             "import pca_blend.threads as t\n"
             "assert 'numpy' not in sys.modules\n"
             "assert t.one_blas_thread() and os.environ['OPENBLAS_NUM_THREADS'] == EXPECTED\n"
             "import numpy\n"
             "assert not t.one_blas_thread()\n")
    for preset, expected in ((None, "1"), ("3", "3")):
        env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS",
                                                                  "MKL_NUM_THREADS")}
        if preset:
            env["OPENBLAS_NUM_THREADS"] = preset
        subprocess.run([sys.executable, "-c", f"EXPECTED = {expected!r}\n" + probe], check=True, env=env,
                       cwd=ROOT)
    for entry in ("__main__.py", "batch.py"):
        text = (ROOT / "pca_blend" / entry).read_text()
        assert text.index("one_blas_thread()") < text.index("interrupts")
