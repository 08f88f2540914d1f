"""Clean kills (issue 8, row "SIGTERM/SIGKILL in the write stage leave temporary files; Ctrl-C
prints a traceback, was once reported as bad input and once swallowed with exit 0").

SIGINT, SIGTERM and SIGHUP end a run with 130, 143 and 129 and one line, every temporary file
gone from the output and temporary folders; after a SIGKILL the next run removes what the
killed one left, and never what a live run has."""

import os
import signal
import subprocess

import pytest

from safety_helpers import Workspace, digests

pytestmark = pytest.mark.blender

CATCHABLE = [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGHUP, 129)]
PAUSED = "pca_blend-test: paused"

# Run before the command in its process: the n-th new file pca_blend writes is followed by a
# pause, so a signal lands while that file exists (1: the importer's copy of A, 3: the staged BVH).
PAUSE_AFTER_FILE = """
import os, time
from pca_blend.core.io import atomic
_write, _count = atomic.write_new_file, [0]
def _pausing(*args, **kwargs):
    _write(*args, **kwargs)
    _count[0] += 1
    if _count[0] == {n}:
        os.write(2, b"{paused}\\n")
        time.sleep(120)
atomic.write_new_file = _pausing
"""
AT_IMPORT, AT_WRITE = 1, 3


@pytest.fixture
def work(tmp_path):
    return Workspace(tmp_path)


def _outputs(work):
    out = work.out
    return ["-o", out / "out.bvh", "--report", out / "r.json", "--save-blend", out / "out.blend",
            "--preview", out / "p.svg"]


def _start_paused(work, n, inputs=None):
    inputs = inputs or [work.a, work.b]
    process = work.start([*inputs, *_outputs(work)], before=PAUSE_AFTER_FILE.format(n=n, paused=PAUSED))
    seen = []
    for line in process.stderr:
        seen.append(line)
        if PAUSED in line:
            return process, seen
    process.wait()
    raise AssertionError("the run never paused: " + "".join(seen))


def _finish(process, seen):
    rest = process.stderr.read()
    process.wait(timeout=60)
    return "".join(seen) + rest


def _own_temporaries(folder, pid):
    return [name for name in os.listdir(folder) if f"pca_blend-{pid}-" in name or f"_{pid}_" in name]


@pytest.mark.parametrize("signum, code", CATCHABLE)
@pytest.mark.parametrize("where", [AT_IMPORT, AT_WRITE])
def test_a_signal_mid_run_removes_every_temporary_file_and_exits_with_one_line(work, signum, code, where):
    before = work.hashes()
    process, seen = _start_paused(work, where)
    # Something to clean up: the run's folders in the temporary folder, and beside the outputs.
    assert _own_temporaries(work.tmp, process.pid), os.listdir(work.tmp)
    if where == AT_WRITE:
        assert "pca_blend: [ 80%] write\n" in seen and _own_temporaries(work.out, process.pid)
    process.send_signal(signum)
    stderr = _finish(process, seen)
    assert process.returncode == code, stderr
    lines = stderr.splitlines()
    assert lines[-1] == f"pca_blend: interrupted ({signal.Signals(signum).name}): nothing written", stderr
    assert "Traceback" not in stderr and "error" not in stderr and process.stdout.read() == ""
    assert work.left_in_out() == [] and work.left_in_tmp() == []
    assert work.hashes() == before


def test_ctrl_c_while_the_clips_are_read_is_no_bad_input(work):
    process = work.start([work.a, work.b, "-o", work.out / "out.bvh"])
    for line in process.stderr:
        if "] read" in line:
            process.send_signal(signal.SIGINT)
            break
    stderr = _finish(process, [])
    assert process.returncode == 130, stderr
    assert stderr.splitlines()[-1] == "pca_blend: interrupted (SIGINT): nothing written"
    assert work.left_in_out() == [] and work.left_in_tmp() == []


@pytest.mark.parametrize("where", [AT_IMPORT, AT_WRITE])
def test_after_a_sigkill_the_next_run_removes_what_the_killed_run_left(work, where):
    process, seen = _start_paused(work, where)
    process.kill()  # cannot be caught: the run leaves its temporary files behind
    process.wait()
    left_out, left_tmp = _own_temporaries(work.out, process.pid), _own_temporaries(work.tmp, process.pid)
    assert left_tmp and (left_out or where == AT_IMPORT)
    result = work.run([work.a, work.b, *_outputs(work)])
    assert result.returncode == 0, result.stderr
    assert work.left_in_out() == ["out.blend", "out.bvh", "p.svg", "r.json"]
    assert work.left_in_tmp() == []


def test_a_second_run_in_the_same_folders_leaves_a_live_runs_files_alone(work):
    process, seen = _start_paused(work, AT_WRITE)
    try:
        live_out, live_tmp = _own_temporaries(work.out, process.pid), _own_temporaries(work.tmp, process.pid)
        other = work.root / "other"
        other.mkdir()
        result = work.run([work.a, work.b, "-o", other / "out.bvh", "--report", work.out / "other.json"])
        assert result.returncode == 0, result.stderr
        assert _own_temporaries(work.out, process.pid) == live_out
        assert _own_temporaries(work.tmp, process.pid) == live_tmp
    finally:
        process.send_signal(signal.SIGTERM)
        _finish(process, seen)
    assert process.returncode == 143
    assert work.left_in_out() == ["other.json"] and work.left_in_tmp() == []


@pytest.mark.mocap
@pytest.mark.parametrize("signum, code", CATCHABLE)
def test_a_signal_at_the_write_line_of_the_real_131_pair_ends_with_all_outputs_or_none(work, mocap, signum, code):
    """As a user would: wait for "[ 80%] write" on stderr and signal at once. The run may have
    finished its outputs by the time the signal lands: then it has all of them, else none."""
    a, b = mocap / "131_01.bvh", mocap / "131_02.bvh"
    before = digests(mocap)
    process = work.start([a, b, *_outputs(work)])
    seen = []
    for line in process.stderr:
        seen.append(line)
        if "] write" in line:
            process.send_signal(signum)
            break
    stderr = _finish(process, seen)
    lines = stderr.splitlines()
    assert "Traceback" not in stderr and "error" not in stderr, stderr
    name = signal.Signals(signum).name
    if lines[-1] == f"pca_blend: interrupted ({name}): nothing written":
        assert process.returncode == code and work.left_in_out() == []
    else:  # every output was in place when the signal came
        assert process.returncode in (0, code), stderr
        assert work.left_in_out() == ["out.blend", "out.bvh", "p.svg", "r.json"]
    assert work.left_in_tmp() == [] and digests(mocap) == before


def test_the_interrupted_line_reaches_the_terminal_while_blenders_output_is_silenced(work):
    # Pause inside the first silenced Blender call, where descriptors 1 and 2 go to the null
    # device; the pause is announced on a pipe of its own.
    read, write = os.pipe()
    pause_in_importer = f"""
import contextlib, os, time
import pca_blend.blender.pipeline as pipeline
_silenced = pipeline.blender_output_silenced
@contextlib.contextmanager
def _paused_inside():
    with _silenced():
        os.write({write}, b"{PAUSED}\\n")
        time.sleep(120)
        yield
pipeline.blender_output_silenced = _paused_inside
"""
    command = work.command([work.a, work.b, "-o", work.out / "out.bvh"], before=pause_in_importer)
    process = subprocess.Popen(command, cwd=work.root, env=work.env(), stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, pass_fds=(write,))
    os.close(write)
    with os.fdopen(read) as marker:
        assert PAUSED in marker.readline()
    process.send_signal(signal.SIGTERM)
    stderr = _finish(process, [])
    assert process.returncode == 143
    assert stderr.splitlines()[-1] == "pca_blend: interrupted (SIGTERM): nothing written", stderr
    assert work.left_in_out() == [] and work.left_in_tmp() == []
