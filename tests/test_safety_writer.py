"""One safe writer for every output (issue 8, row "the report and preview temp files are opened
with open(..., 'w') at a predictable name"): created new, never through a link, in a private
folder, flushed, renamed; temporary names carry the process id, and stale ones of dead runs go."""

import ast
import os
import re
import stat
import subprocess
import sys

import pytest

from conftest import ROOT
from pca_blend.core.errors import PcaBlendError
from pca_blend.core.io import temporaries
from pca_blend.core.io.atomic import staged_outputs, write_new_file, write_text_atomic
from safety_helpers import Workspace

PACKAGE = ROOT / "pca_blend"
SAFE_WRITER = PACKAGE / "core" / "io" / "atomic.py"
_WRITE_MODE = re.compile(r"[wax+]")
_WRITE_FLAGS = {"O_WRONLY", "O_RDWR", "O_CREAT", "O_APPEND", "O_TRUNC"}


def _writes_outside_the_safe_writer():
    """Every call in pca_blend/ that opens a file for writing, except in atomic.py (and the null device)."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path == SAFE_WRITER:
            continue
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if not isinstance(node, ast.Call):
                continue
            name = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "")
            where = f"{path.relative_to(ROOT)}:{node.lineno}: {ast.unparse(node)[:80]}"
            arguments = [*node.args, *(k.value for k in node.keywords)]
            if name in ("open", "fdopen"):
                modes = [a.value for a in arguments if isinstance(a, ast.Constant) and isinstance(a.value, str)]
                if any(_WRITE_MODE.search(m) for m in modes) and "os.devnull" not in ast.unparse(node):
                    found.append(where)
                if name == "open" and isinstance(node.func, ast.Attribute) and ast.unparse(node.func) == "os.open":
                    flags = {n.attr for a in arguments for n in ast.walk(a) if isinstance(n, ast.Attribute)}
                    if flags & _WRITE_FLAGS:
                        found.append(where)
            elif name in ("write_text", "write_bytes", "mkstemp", "mkdtemp", "NamedTemporaryFile", "save_as_mainfile"):
                found.append(where)
            elif ast.unparse(node.func) in ("os.replace", "os.rename", "shutil.copy", "shutil.copyfile",
                                            "shutil.copy2", "shutil.copytree", "shutil.move"):
                found.append(where)
    return found


def test_only_the_safe_writer_opens_files_for_writing():
    allowed = {
        # The staged outputs: report, preview, BVH text, and Blender's save into a fresh staged name.
        "staged.write_text", "save_as_mainfile(filepath=filepath, copy=True)",
    }
    found = [w for w in _writes_outside_the_safe_writer() if not any(a in w for a in allowed)]
    assert found == []


# Writers that make their file themselves, and which of their arguments is that file.
_SELF_WRITERS = {"save_blend_copy": 0, "export_gltf": 2, "export_fbx": 2}


def test_blender_writes_its_files_only_into_staged_names():
    calls = {name: [] for name in _SELF_WRITERS}
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call):
                name = ast.unparse(node.func).rsplit(".", 1)[-1]
                if name in _SELF_WRITERS:
                    calls[name].append(ast.unparse(node.args[_SELF_WRITERS[name]]))
    assert calls == {"save_blend_copy": ["staged.fresh_path(outputs['blend'])", "staged.fresh_path(path)"],
                     "export_gltf": ["staged.fresh_path(path)"], "export_fbx": ["staged.fresh_path(path)"]}


def test_only_the_writers_call_blenders_exporters():
    callers = sorted({path.relative_to(PACKAGE).as_posix() for path in PACKAGE.rglob("*.py")
                      for node in ast.walk(ast.parse(path.read_text()))
                      if isinstance(node, ast.Attribute) and ast.unparse(node).startswith("bpy.ops.export_")})
    assert callers == ["blender/writers.py"]


@pytest.mark.blender
def test_links_planted_at_the_old_predictable_names_are_never_written_through(tmp_path):
    work = Workspace(tmp_path)
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    pid = os.getpid()
    planted = []
    for next_pid in range(pid, pid + 200):  # the names the old writer used, for the next PIDs
        for name in (f".r.json.{next_pid}.tmp.json", f".p.svg.{next_pid}.tmp.svg"):
            (work.out / name).symlink_to(victim)
            planted.append(name)
    result = work.run([work.a, work.b, "-o", work.out / "o.bvh", "--report", work.out / "r.json",
                       "--preview", work.out / "p.svg"])
    assert result.returncode == 0, result.stderr
    assert victim.read_text() == "precious"
    assert work.left_in_out() == sorted(planted + ["o.bvh", "p.svg", "r.json"])
    assert all((work.out / name).is_symlink() for name in planted)
    assert (work.out / "r.json").read_text().startswith("{") and not (work.out / "r.json").is_symlink()


def test_a_new_file_is_never_created_through_a_link_or_over_a_file(tmp_path):
    victim = tmp_path / "victim"
    victim.write_text("precious")
    (tmp_path / "link").symlink_to(victim)
    for name in ("link", "victim"):
        with pytest.raises(PcaBlendError, match="File exists"):
            write_new_file(tmp_path / name, b"new")
    assert victim.read_text() == "precious"


def test_staged_files_live_in_a_private_folder_and_get_the_usual_permissions(tmp_path):
    target = tmp_path / "out.txt"
    with staged_outputs() as staged:
        staged.write_text(target, "new")
        (folder,) = [p for p in tmp_path.iterdir()]
        assert re.fullmatch(rf"\.pca_blend-{os.getpid()}-[0-9a-f]{{8}}\.tmp", folder.name)
        assert stat.S_IMODE(folder.stat().st_mode) == 0o700 and (folder / "out.txt").read_text() == "new"
        assert folder.as_posix() in temporaries.live()
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~mask
    assert list(tmp_path.iterdir()) == [target] and temporaries.live() == []


def test_write_text_atomic_replaces_a_link_not_its_target(tmp_path):
    victim = tmp_path / "victim"
    victim.write_text("precious")
    (tmp_path / "out.bvh").symlink_to(victim)
    write_text_atomic(tmp_path / "out.bvh", "new", force=True)
    assert victim.read_text() == "precious"
    assert not (tmp_path / "out.bvh").is_symlink() and (tmp_path / "out.bvh").read_text() == "new"


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()  # reaped: its pid names no process now
    return child.pid


def test_stale_temporaries_of_dead_runs_go_and_a_live_runs_stay(tmp_path):
    dead = _dead_pid()
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        names = {
            f".pca_blend-{dead}-0a1b2c3d.tmp": "stale", f"pca_blend_import_{dead}_0a1b2c3d": "stale",
            f"pca_blend_run_{dead}_0a1b2c3d": "stale", f".pca_blend-{live.pid}-0a1b2c3d.tmp": "live",
            f"pca_blend_import_{live.pid}_0a1b2c3d": "live", "pca_blend_notes.txt": "other",
            f".pca_blend-{dead}": "other",
        }
        for name in names:
            (tmp_path / name).mkdir()
            (tmp_path / name / "out.bvh").write_text("x")
        temporaries.remove_stale(str(tmp_path))
        assert sorted(p.name for p in tmp_path.iterdir()) == sorted(n for n, k in names.items() if k != "stale")
    finally:
        live.kill()
        live.wait()


def test_a_signal_while_outputs_are_put_in_place_waits_until_all_are(tmp_path):
    code = f"""
import os, signal
from pca_blend.core.io import interrupts
from pca_blend.core.io.atomic import staged_outputs
interrupts.install()
with staged_outputs() as staged:
    staged.write_text({str(tmp_path / 'one.txt')!r}, "1")
    staged.write_text({str(tmp_path / 'two.txt')!r}, "2")
    real_replace = os.replace
    def replace_then_signal(source, target):
        real_replace(source, target)
        os.kill(os.getpid(), signal.SIGTERM)  # between the two renames
    os.replace = replace_then_signal
Path({str(tmp_path / 'after.txt')!r}).write_text("the signal did not end the run")
"""
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60,
                            env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert result.returncode == 143, result.stderr
    assert result.stderr == f"pca_blend: interrupted (SIGTERM) after writing '{tmp_path}/one.txt', '{tmp_path}/two.txt'\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["one.txt", "two.txt"]
