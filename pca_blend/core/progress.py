"""Progress reporting shared by the panel (Blender's progress API) and the batch command (stderr)."""

from __future__ import annotations

import sys
from typing import Callable, TextIO

# A progress callback takes the fraction done (0..1) and a short text naming the stage.
Progress = Callable[[float, str], None]


def no_progress(fraction: float, text: str) -> None:
    """A progress callback that shows nothing."""


class StderrProgress:
    """Writes one line per stage to stderr: 'pca_blend: [ 40%] analyze'."""

    def __init__(self, stream: TextIO | None = None, prefix: str = "pca_blend"):
        self.stream = stream or sys.stderr
        self.prefix = prefix

    def __call__(self, fraction: float, text: str) -> None:
        self.stream.write(f"{self.prefix}: [{round(100 * fraction):3d}%] {text}\n")
        self.stream.flush()
