"""Long work in steps: run to the end at once (scripts, background mode, Live), or one step a
timer tick from a modal operator, with the stage in the status bar and Esc to cancel.

The work is a generator: it yields ``(fraction, stage)`` before each stage and returns what
it made. Cancelling closes it at the yield it waits at, so the ``with`` blocks around its
stages (`pipeline.nothing_left_on_failure`) remove what it had made; nothing it writes into
the settings is written before its last stage.
"""

from __future__ import annotations

from collections.abc import Callable, Generator

from ..core.blas import single_blas_thread

Steps = Generator[tuple[float, str], None, object]
Progress = Callable[[float, str], None]

RUNNING, FINISHED, CANCELLED = "RUNNING", "FINISHED", "CANCELLED"
CANCEL_EVENTS = frozenset({"ESC"})
# Events a modal run lets through to Blender: moving the view, nothing that edits data.
VIEW_EVENTS = frozenset({"MIDDLEMOUSE", "WHEELUPMOUSE", "WHEELDOWNMOUSE", "TRACKPADPAN", "TRACKPADZOOM",
                         "MOUSEMOVE", "INBETWEEN_MOUSEMOVE"})


def run_to_end(steps: Steps, progress: Progress | None = None):
    """Run every step now (numpy's BLAS on one thread: `core.blas.single_blas_thread`); what the
    work returns."""
    with single_blas_thread():
        while True:
            try:
                fraction, stage = next(steps)
            except StopIteration as done:
                return done.value
            if progress is not None:
                progress(fraction, stage)


class StepRunner:
    """Drives steps one at a time; `handle(event_type)` is what a modal operator calls."""

    def __init__(self, steps: Steps, progress: Progress | None = None):
        self.steps = steps
        self.progress = progress
        self.state = RUNNING
        self.value = None
        self.stage = ""

    def step(self) -> str:
        """Run the work up to its next stage; RUNNING, or FINISHED with `value` set. Errors
        raise (the work has undone itself by then)."""
        if self.state != RUNNING:
            return self.state
        try:
            with single_blas_thread():  # (given back between steps: Blender runs in between)
                fraction, self.stage = next(self.steps)
        except StopIteration as done:
            self.state, self.value = FINISHED, done.value
            return self.state
        except BaseException:
            self.state = CANCELLED
            raise
        if self.progress is not None:
            self.progress(fraction, self.stage)
        return self.state

    def cancel(self) -> str:
        """Stop where the work is; whatever it made is removed (see the module note)."""
        if self.state == RUNNING:
            self.steps.close()
            self.state = CANCELLED
        return self.state

    def handle(self, event_type: str) -> str:
        """One event of a modal run: Esc cancels, a timer tick runs a step, others wait."""
        if event_type in CANCEL_EVENTS:
            return self.cancel()
        if event_type == "TIMER":
            return self.step()
        return self.state
