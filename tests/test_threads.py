"""One BLAS thread (pca_blend.threads.py): the batch command's, and the add-on's inside Blender."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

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


# Each probe runs in a fresh Python with no thread count in its environment, numpy loaded,
# and numpy's OpenBLAS on two threads (as it starts on a machine of two cores or more).
_OPENBLAS_ON_TWO_THREADS = """
import os, sys
for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.pop(name, None)
import numpy
from pca_blend.core import blas
if blas.blas_threads() is None:
    print("no OpenBLAS")
    raise SystemExit(0)
blas._openblas_threads()[1](2)
"""


def _probe(body: str) -> list[str] | None:
    """What the probe prints on its line starting "seen:" (bpy prints too), or None where
    numpy has no OpenBLAS of its own."""
    done = subprocess.run([sys.executable, "-c", _OPENBLAS_ON_TWO_THREADS + body], capture_output=True, text=True,
                          check=True, cwd=ROOT)
    if "no OpenBLAS" in done.stdout:
        import numpy

        assert "openblas" not in str(numpy.show_config(mode="dicts")).lower()  # only where it truly has none
        return None
    return next(line for line in done.stdout.splitlines() if line.startswith("seen:")).split()[1:]


def test_the_add_ons_work_runs_on_one_blas_thread_and_gives_the_count_back():
    """Inside Blender numpy is loaded already: `single_blas_thread` asks numpy's OpenBLAS for
    one thread while the block runs and restores the count it had, also after an error, and
    leaves a count set in the environment alone."""
    seen = _probe("""
import pca_blend.core.blas as t
with t.single_blas_thread():
    inside = t.blas_threads()
    numpy.ones((200, 200)) @ numpy.ones((200, 200))
after = t.blas_threads()
try:
    with t.single_blas_thread():
        raise KeyError("raised inside")
except KeyError:
    pass
after_error = t.blas_threads()
os.environ["OPENBLAS_NUM_THREADS"] = "2"  # a count the user set: left alone
with t.single_blas_thread():
    print("seen:", inside, after, after_error, t.blas_threads())
""")
    assert seen in (None, ["1", "2", "2", "2"])


@pytest.mark.blender
def test_the_add_ons_steps_run_on_one_blas_thread_and_blender_gets_its_count_back_between_them():
    """Every long operation of the add-on (the panel's operators, Live, the batch's import)
    runs its steps through `modal`: each step on one BLAS thread, Blender's count in between."""
    pytest.importorskip("bpy")
    seen = _probe("""
from pca_blend.blender import modal
seen = []

def work():
    seen.append(blas.blas_threads())
    yield 0.5, "half"
    seen.append(blas.blas_threads())
    return "made"

assert modal.run_to_end(work()) == "made"
runner = modal.StepRunner(work())
runner.step()
seen.append(blas.blas_threads())  # between steps: Blender's own count
runner.step()
print("seen:", *seen, runner.value, blas.blas_threads())
""")
    assert seen in (None, ["1", "1", "1", "2", "1", "made", "2"])


def test_the_cores_entry_points_run_on_one_blas_thread_and_give_the_count_back():
    """`blend_clips` (and the other entry points of `method`) hold numpy's OpenBLAS to one
    thread while they work, for a caller whose numpy kept OpenBLAS's default threads."""
    seen = _probe("""
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.method import blend, figures
seen = []
fit = blend.fit_pca
blend.fit_pca = lambda *rows: (seen.append(blas.blas_threads()), fit(*rows))[1]
result = blend.blend_clips(read_bvh("sample_bvh/walk_a.bvh"), read_bvh("sample_bvh/walk_b.bvh"))
seen.append(blas.blas_threads())
figures.blend_figures(result)
print("seen:", *seen, blas.blas_threads())
""")
    assert seen in (None, ["1", "2", "2"])
