"""The batch command as the safety tests run it: its own temporary folder, the inputs' hashes
before and after, and what a run leaves behind in the output and temporary folders."""

import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT, SAMPLE_DIR

PROGRESS_PREFIX = "pca_blend: ["


class Workspace:
    """A folder with the inputs (copies of the samples), an output folder and a temporary
    folder (TMPDIR of the command), each checked after a run."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.inputs = root / "in"
        self.out = root / "out"
        self.tmp = root / "tmp"
        for folder in (self.inputs, self.out, self.tmp):
            folder.mkdir(exist_ok=True)
        self.a = self.inputs / "walk_a.bvh"
        self.b = self.inputs / "walk_b.bvh"
        shutil.copyfile(SAMPLE_DIR / "walk_a.bvh", self.a)
        shutil.copyfile(SAMPLE_DIR / "walk_b.bvh", self.b)

    def env(self) -> dict:
        return dict(os.environ, TMPDIR=str(self.tmp), BLENDER_USER_RESOURCES=str(self.root / "blender_user"),
                    PYTHONPATH=str(ROOT))

    def command(self, args, *, before: str = "") -> list:
        """`python -m pca_blend ARGS`; with ``before``, that Python code runs first in the process."""
        args = [os.fsencode(a) if isinstance(a, Path) else a for a in args]
        if not before:
            return [sys.executable, "-m", "pca_blend", *args]
        code = before + "\nimport runpy, sys\nsys.argv[0] = 'pca_blend'\nrunpy.run_module('pca_blend', run_name='__main__')\n"
        return [sys.executable, "-c", code, *args]

    def run(self, args, *, cwd=None, before: str = "", timeout: float = 300) -> subprocess.CompletedProcess:
        pytest.importorskip("bpy")
        return subprocess.run(self.command(args, before=before), cwd=cwd or self.root, env=self.env(),
                              capture_output=True, text=True, errors="backslashreplace", timeout=timeout)

    def start(self, args, *, before: str = "") -> subprocess.Popen:
        pytest.importorskip("bpy")
        return subprocess.Popen(self.command(args, before=before), cwd=self.root, env=self.env(),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, errors="backslashreplace")

    def hashes(self) -> dict:
        return digests(self.inputs)

    def left_in_out(self) -> list[str]:
        return sorted(os.listdir(self.out))

    def left_in_tmp(self) -> list[str]:
        return sorted(os.listdir(self.tmp))


def digests(folder: Path) -> dict:
    """name -> sha256 of every file in ``folder`` (links by what they point at, and as links)."""
    found = {}
    for entry in sorted(os.scandir(folder), key=lambda e: e.name):
        if entry.is_symlink():
            found[entry.name] = ("link", os.readlink(entry.path))
        elif entry.is_file():
            found[entry.name] = hashlib.sha256(Path(entry.path).read_bytes()).hexdigest()
    return found


def error_lines(result) -> list[str]:
    return [line for line in result.stderr.splitlines() if not line.startswith(PROGRESS_PREFIX)]


def assert_one_line_error(result, *fragments: str, before_any_work: bool = True) -> str:
    """Exit status 2, no traceback, and one line besides the progress lines: the error, holding
    every fragment. Returns that line."""
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr and "Warning" not in result.stderr, result.stderr
    lines = error_lines(result)
    assert len(lines) == 1 and lines[0].startswith("pca_blend: error: "), result.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    if before_any_work:
        assert "] import" not in result.stderr, result.stderr
    assert result.stdout == ""
    return lines[0]
