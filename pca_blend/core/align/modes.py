"""Time alignment: which frames of the two clips the analysis pairs, and which frame of the
other clip each of the base clip's own frames meets.

Alignment only pairs frames, as fractional frame positions in each clip; it never samples
values, so every rotation space interpolates in its own way (angles linearly, rotations by
slerp). The PCA is fitted to the frames at ``fit_a`` and ``fit_b``; the blend is evaluated on
the base clip's own frames, each with the other clip at ``other_positions``, so the result
keeps the base's frame time, duration and root path. Times are in seconds, so clips of
different frame rates align.

- ``resample``: both clips' whole durations stretched onto one another (the paper's simple
  case), resampled to a common frame count for the fit.
- ``cycle``: gait cycles found from foot contacts are cut from each clip and every cycle is
  time-normalised to a fixed frame count (60, as in the paper); frames pair by gait phase.
- ``dtw``: dynamic time warping of the other clip onto the base clip's timeline.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import PcaBlendError
from .dtw import DEFAULT_BAND_SECONDS as DTW_BAND_SECONDS, DTW_MAX_SLOPE, warp_times

ALIGN_MODES = ("resample", "cycle", "dtw")
CYCLE_FRAMES = 60  # the paper time-normalises each gait cycle to 60 frames
# Frames per clip the analysis may hold (README, "Safety"): memory and time grow with them.
MAX_ANALYSIS_FRAMES = 100_000


@dataclass(frozen=True)
class Timeline:
    """What alignment needs to know of one clip; the costly parts are computed on demand."""

    label: str  # 'A' or 'B'
    where: str  # the file (or name) for messages
    frame_count: int
    frame_time: float
    cycles: Callable[[], object] = lambda: None  # -> gait.cycles.GaitCycles or None
    features: Callable[[], np.ndarray] = lambda: np.zeros((0, 0))  # -> (F, D) pose features for dtw
    cyclic: bool = False  # set by cycle mode: the clip is a loop, positions wrap round


@dataclass(frozen=True)
class Pairing:
    """Frames of A and B the analysis pairs, and the other clip's frame for each base frame.

    Positions are fractional frames of each clip's own; where a clip is cyclic they may run
    past its last frame and wrap round (its last frame runs into its first).
    """

    mode: str  # the mode used (after any fallback)
    base: str  # 'a' or 'b'
    fit_a: np.ndarray  # (N,) positions in A of the frames the PCA is fitted to
    fit_b: np.ndarray  # (N,) positions in B, paired with fit_a row by row
    other_positions: np.ndarray  # (F_base,) positions in the other clip, one per base frame
    other_times: np.ndarray  # (F_base,) the same in seconds (inside the clip)
    cyclic_a: bool = False
    cyclic_b: bool = False
    warnings: tuple[str, ...] = ()
    details: dict = field(default_factory=dict)

    @property
    def frame_count(self) -> int:
        """Frames per clip in the analysis."""
        return int(self.fit_a.shape[0])

    @property
    def cyclic_other(self) -> bool:
        return self.cyclic_b if self.base == "a" else self.cyclic_a


def sample_frames(values: np.ndarray, positions: np.ndarray, *, cyclic: bool = False) -> np.ndarray:
    """Rows of ``values`` (F, ...) at fractional frame positions, linearly; clamped to the
    ends, or with ``cyclic`` taken modulo F (the last row then runs into the first)."""
    values = np.asarray(values, dtype=float)
    frame_count = values.shape[0]
    positions = np.asarray(positions, dtype=float)
    if cyclic:
        positions = np.mod(positions, frame_count)
        low = np.minimum(np.floor(positions).astype(int), frame_count - 1)
        high = (low + 1) % frame_count
    else:
        positions = np.clip(positions, 0.0, frame_count - 1)
        low = np.floor(positions).astype(int)
        high = np.minimum(low + 1, frame_count - 1)
    weight = (positions - low).reshape((-1,) + (1,) * (values.ndim - 1))
    return values[low] * (1.0 - weight) + values[high] * weight


def _ordered(base: str, a, b):
    """(base's, other's) of a pair of per-clip things."""
    return (a, b) if base == "a" else (b, a)


def _seconds(positions: np.ndarray, clip: Timeline, cyclic: bool) -> np.ndarray:
    if cyclic:
        positions = np.mod(positions, clip.frame_count)
    return positions * clip.frame_time


def _stretch(count: int, frame_count: int) -> np.ndarray:
    """``count`` positions evenly from the first frame to the last."""
    return np.linspace(0.0, frame_count - 1.0, count) if count > 1 else np.zeros(count)


def align_resample(a: Timeline, b: Timeline, base: str, frame_count: int | None) -> Pairing:
    """Both clips' whole durations on one normalised timeline."""
    base_clip, other_clip = _ordered(base, a, b)
    count = base_clip.frame_count if frame_count is None else frame_count
    other_positions = np.linspace(0.0, other_clip.frame_count - 1.0, base_clip.frame_count)
    return Pairing("resample", base, _stretch(count, a.frame_count), _stretch(count, b.frame_count),
                   other_positions, other_positions * other_clip.frame_time)


def _normalised_cycles(boundaries: np.ndarray, frames_per_cycle: int) -> np.ndarray:
    """Positions of each whole cycle resampled to ``frames_per_cycle`` frames (a cycle's last
    frame is the next one's first, so it is left out), one cycle after another."""
    steps = np.arange(frames_per_cycle) / frames_per_cycle
    return np.concatenate([start + (end - start) * steps for start, end in zip(boundaries[:-1], boundaries[1:])])


def _central_cycles(boundaries: np.ndarray, count: int) -> np.ndarray:
    """The boundaries of the ``count`` consecutive cycles in the middle of a clip's cycles."""
    boundaries = np.asarray(boundaries, dtype=float)
    start = (len(boundaries) - 1 - count) // 2
    return boundaries[start:start + count + 1]


def _fallback(a: Timeline, b: Timeline, base: str, frame_count: int | None, requested: str,
              reason: str) -> Pairing:
    """`resample`, with a warning saying why the requested mode could not pair the clips."""
    fallback = align_resample(a, b, base, frame_count)
    warning = f"{reason}; aligned by resampling the whole clips instead"
    return Pairing(fallback.mode, base, fallback.fit_a, fallback.fit_b, fallback.other_positions,
                   fallback.other_times, warnings=(warning,), details={"requested": requested})


def _monotone_positions(base_cycles, base_count: int, other_cycles, other_count: int, rate: float) -> np.ndarray:
    """For each base frame, a frame of a clip that does not loop, never going back in time.

    As many whole cycles as both have pair one to one (the base's central ones with the
    other's central ones), heel strike with heel strike and linearly in between. Before and
    after those cycles the other clip runs at its own speed (``rate``: its frames per base
    frame in real time), back from the first paired strike and on from the last, and holds
    its first or last frame where it has no more: so its motion is never played faster than
    it was captured, and the paired time only runs forwards whichever clip has more cycles.
    """
    frames = np.arange(base_count, dtype=float)
    # The base's heel strikes inside its own frames (a loop's last boundary lies one loop on).
    strikes = np.asarray(base_cycles.boundaries, dtype=float)
    strikes = strikes[strikes <= base_count - 1]
    used = min(len(strikes) - 1, other_cycles.count)
    if used < 1:
        return np.clip(frames * rate, 0.0, other_count - 1.0)
    first = (len(strikes) - 1 - used) // 2
    base_knots = strikes[first:first + used + 1]
    start = (other_cycles.count - used) // 2
    other_knots = np.asarray(other_cycles.boundaries[start:start + used + 1], dtype=float)
    positions = np.interp(frames, base_knots, other_knots)
    positions = np.where(frames < base_knots[0], other_knots[0] - (base_knots[0] - frames) * rate, positions)
    positions = np.where(frames > base_knots[-1], other_knots[-1] + (frames - base_knots[-1]) * rate, positions)
    return np.clip(positions, 0.0, other_count - 1.0)


def _paired_positions(base_cycles, base_count: int, other_cycles, other_count: int, rate: float = 1.0) -> np.ndarray:
    """For each base frame, the other clip's frame at the same gait phase.

    A looping other clip is read round and round: base cycle k pairs with its cycle k modulo
    its count. Otherwise see `_monotone_positions`.
    """
    from ..gait.cycles import frame_at_phase, phase_of_frames

    if not other_cycles.cyclic:
        return _monotone_positions(base_cycles, base_count, other_cycles, other_count, rate)
    phase = phase_of_frames(base_cycles, base_count)
    return np.asarray(frame_at_phase(other_cycles, np.mod(phase, other_cycles.count)), dtype=float)


def align_cycle(a: Timeline, b: Timeline, base: str, frame_count: int | None) -> Pairing:
    """Frames paired by gait phase; each whole cycle time-normalised for the fit."""

    def cycles_of(clip: Timeline):
        try:
            cycles = clip.cycles()
        except PcaBlendError as error:  # e.g. no feet to find contacts with
            return None, f"{clip.label} ({clip.where}): {error}"
        return cycles, None if cycles is not None else f"{clip.label} ({clip.where})"

    (cycles_a, missing_a), (cycles_b, missing_b) = cycles_of(a), cycles_of(b)
    missing = [m for m in (missing_a, missing_b) if m]
    if missing:
        return _fallback(a, b, base, frame_count, "cycle", f"no whole gait cycle found in {' and '.join(missing)}")
    frames_per_cycle = CYCLE_FRAMES if frame_count is None else frame_count
    # METHOD.md: both clips enter the analysis with one frame count, so each gives as many
    # cycles as the other has (its most central ones).
    used = min(cycles_a.count, cycles_b.count)
    warnings = ()
    if used * frames_per_cycle > MAX_ANALYSIS_FRAMES:  # the most central cycles that fit
        fitting = max(1, MAX_ANALYSIS_FRAMES // frames_per_cycle)
        warnings = (f"{used} cycles of {frames_per_cycle:,} frames would pass the analysis' {MAX_ANALYSIS_FRAMES:,} "
                    f"frames: the {fitting} most central are used",)
        used = fitting
    base_clip, other_clip = _ordered(base, a, b)
    base_cycles, other_cycles = _ordered(base, cycles_a, cycles_b)
    other_positions = _paired_positions(base_cycles, base_clip.frame_count, other_cycles, other_clip.frame_count,
                                        base_clip.frame_time / other_clip.frame_time)
    details = {
        "cycles_a": int(cycles_a.count), "cycles_b": int(cycles_b.count),
        "cyclic_a": bool(cycles_a.cyclic), "cyclic_b": bool(cycles_b.cyclic),
        "cycles_used": used,
        "frames_per_cycle": frames_per_cycle,
        "cycle_seconds_a": float(np.mean(np.diff(cycles_a.boundaries)) * a.frame_time),
        "cycle_seconds_b": float(np.mean(np.diff(cycles_b.boundaries)) * b.frame_time),
    }
    return Pairing(
        "cycle", base,
        _normalised_cycles(_central_cycles(cycles_a.boundaries, used), frames_per_cycle),
        _normalised_cycles(_central_cycles(cycles_b.boundaries, used), frames_per_cycle),
        other_positions, _seconds(other_positions, other_clip, other_cycles.cyclic),
        cyclic_a=bool(cycles_a.cyclic), cyclic_b=bool(cycles_b.cyclic), warnings=warnings, details=details,
    )


def align_dtw(a: Timeline, b: Timeline, base: str, frame_count: int | None,
              band: float | None = DTW_BAND_SECONDS) -> Pairing:
    """The other clip warped onto the base clip's timeline by dynamic time warping, within
    ``band`` seconds of the diagonal of the two timelines stretched onto each other (None:
    anywhere the slope bound allows, at a cost that grows with the square of the frames)."""
    base_clip, other_clip = _ordered(base, a, b)
    base_times = np.arange(base_clip.frame_count) * base_clip.frame_time
    other_times = np.arange(other_clip.frame_count) * other_clip.frame_time
    durations = {clip.label: (clip.frame_count - 1) * clip.frame_time for clip in (a, b)}
    longer, shorter = sorted(durations, key=durations.get, reverse=True)
    if durations[longer] > DTW_MAX_SLOPE * durations[shorter]:
        return _fallback(a, b, base, frame_count, "dtw",
                         f"no time warp: {longer} lasts {durations[longer]:.2f} s and {shorter} "
                         f"{durations[shorter]:.2f} s, and a warp stretches a clip at most {DTW_MAX_SLOPE:g} times; "
                         f"to time-warp them, trim {longer} to under {DTW_MAX_SLOPE * durations[shorter]:.2f} s "
                         "(or choose --align cycle)")
    try:
        paired = warp_times(base_times, base_clip.features(), other_times, other_clip.features(),
                            max_slope=DTW_MAX_SLOPE, band=band)
    except PcaBlendError as error:  # e.g. a band too narrow for any path, or too many cells
        widen = "widen the warp band (--dtw-band)" if band is not None else "give a warp band (--dtw-band)"
        return _fallback(a, b, base, frame_count, "dtw",
                         f"no time warp: {error}; to time-warp these clips, {widen} or trim them "
                         "(or choose --align cycle)")
    other_positions = paired / other_clip.frame_time
    count = base_clip.frame_count if frame_count is None else frame_count
    base_fit = _stretch(count, base_clip.frame_count)
    other_fit = np.interp(base_fit, np.arange(base_clip.frame_count, dtype=float), other_positions)
    fit_a, fit_b = _ordered(base, base_fit, other_fit)
    return Pairing("dtw", base, fit_a, fit_b, other_positions, paired, details={"dtw_band_seconds": band})


ALIGNERS = {"resample": align_resample, "cycle": align_cycle, "dtw": align_dtw}


def align(mode: str, a: Timeline, b: Timeline, base: str, frame_count: int | None, *,
          dtw_band: float | None = DTW_BAND_SECONDS) -> Pairing:
    """Pair the clips' frames by ``mode`` (one of ALIGN_MODES); ``dtw_band`` is the time
    warp's band in seconds (see `align_dtw`)."""
    if mode not in ALIGNERS:
        raise PcaBlendError(f"unknown alignment mode {mode!r}; choose from {', '.join(ALIGN_MODES)}")
    if mode == "dtw":
        return align_dtw(a, b, base, frame_count, dtw_band)
    return ALIGNERS[mode](a, b, base, frame_count)
