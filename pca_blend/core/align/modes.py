"""Time alignment: which frames of the two clips the analysis pairs, and where on the other
clip each of the base clip's own frames falls.

Whatever the mode, alignment only pairs frames. The PCA is fitted to the paired frames
(`a_fit`, `b_fit`), and the blend is then evaluated on the base clip's own frames, each with
the other clip sampled at its paired time, so the result keeps the base's frame time,
duration and root path. Times are in seconds, so clips of different frame rates align.

- ``resample``: both clips' whole durations are stretched onto one another (the paper's
  simple case) and resampled to a common frame count for the fit.
- ``cycle``: gait cycles found from foot contacts are cut from each clip and every cycle
  is time-normalised to a fixed frame count (60, as in the paper); frames pair by gait phase.
- ``dtw``: dynamic time warping of the other clip onto the base clip's timeline.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..motion.clip import Clip
from ..errors import PcaBlendError
from ..motion.timing import resample

ALIGN_MODES = ("resample", "cycle", "dtw")
CYCLE_FRAMES = 60  # the paper time-normalises each gait cycle to 60 frames


@dataclass(frozen=True)
class Alignment:
    """The frames of A and B that the analysis pairs, and the base's frames paired with the other's."""

    mode: str  # the mode used (after any fallback)
    a_fit: np.ndarray  # (N_a, K) rotations of A the PCA is fitted to
    b_fit: np.ndarray  # (N_b, K) rotations of B, lined up with A's columns
    a_on_base: np.ndarray  # (F_base, K) A on the base clip's frames
    b_on_base: np.ndarray  # (F_base, K) B on the base clip's frames
    other_times: np.ndarray  # (F_base,) seconds in the other clip paired with each base frame
    warnings: tuple[str, ...] = ()
    details: dict = field(default_factory=dict)

    @property
    def frame_count(self) -> int:
        """Frames per clip in the analysis (A's, where the two differ)."""
        return int(self.a_fit.shape[0])


def sample_frames(values: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Rows of `values` (F, C) at fractional frame positions, linearly, clamped to the ends."""
    values = np.asarray(values, dtype=float)
    positions = np.clip(np.asarray(positions, dtype=float), 0.0, values.shape[0] - 1)
    low = np.floor(positions).astype(int)
    high = np.minimum(low + 1, values.shape[0] - 1)
    weight = (positions - low)[:, None]
    return values[low] * (1.0 - weight) + values[high] * weight


def _on_base(base: str, base_rotations: np.ndarray, other_sampled: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return (base_rotations, other_sampled) if base == "a" else (other_sampled, base_rotations)


def align_resample(clip_a: Clip, clip_b: Clip, a: np.ndarray, b: np.ndarray, base: str,
                   frame_count: int | None) -> Alignment:
    """Both clips' whole durations on one normalised timeline."""
    base_clip, other_clip = (clip_a, clip_b) if base == "a" else (clip_b, clip_a)
    base_rot, other_rot = (a, b) if base == "a" else (b, a)
    count = base_clip.frame_count if frame_count is None else frame_count
    fraction = np.linspace(0.0, 1.0, base_clip.frame_count) if base_clip.frame_count > 1 else np.zeros(1)
    other_positions = fraction * (other_clip.frame_count - 1)
    a_on_base, b_on_base = _on_base(base, base_rot, sample_frames(other_rot, other_positions))
    return Alignment("resample", resample(a, count), resample(b, count), a_on_base, b_on_base,
                     other_positions * other_clip.frame_time)


def _normalised_cycles(rotations: np.ndarray, boundaries: np.ndarray, frames_per_cycle: int) -> np.ndarray:
    """Each whole cycle resampled to `frames_per_cycle` frames (the last frame of a cycle is the
    next one's first, so it is left out), stacked."""
    pieces = []
    for start, end in zip(boundaries[:-1], boundaries[1:]):
        positions = start + (end - start) * np.arange(frames_per_cycle) / frames_per_cycle
        pieces.append(sample_frames(_looped(rotations), positions))
    return np.concatenate(pieces, axis=0)


def _central_cycles(boundaries: np.ndarray, count: int) -> np.ndarray:
    """The boundaries of the `count` consecutive cycles in the middle of a clip's cycles."""
    boundaries = np.asarray(boundaries, dtype=float)
    start = (len(boundaries) - 1 - count) // 2
    return boundaries[start:start + count + 1]


def _looped(rotations: np.ndarray) -> np.ndarray:
    # Cycles of a looping clip may run past its last frame into its start again.
    return np.concatenate([rotations, rotations, rotations[:1]], axis=0)


def _fallback(clip_a: Clip, clip_b: Clip, a: np.ndarray, b: np.ndarray, base: str, frame_count: int | None,
              requested: str, reason: str) -> Alignment:
    """`resample`, with a warning saying why the requested mode could not pair the clips."""
    fallback = align_resample(clip_a, clip_b, a, b, base, frame_count)
    warning = f"{reason}; aligned by resampling the whole clips instead"
    return Alignment(fallback.mode, fallback.a_fit, fallback.b_fit, fallback.a_on_base, fallback.b_on_base,
                     fallback.other_times, (warning,), {"requested": requested})


def _paired_positions(base_cycles, base_frame_count: int, other_cycles, other_frame_count: int) -> np.ndarray:
    """For each base frame, the other clip's frame at the same gait phase.

    Inside the base's cycles, cycle k pairs with the other's cycle k (wrapping round when
    the base has more). A clip that starts and stops (not a loop) also has a lead-in before
    its first heel strike and a lead-out after its last: those pair with the other clip's
    lead-in and lead-out, stretched linearly, so standing pairs with standing rather than
    with a step.
    """
    from ..gait.cycles import frame_at_phase, phase_of_frames

    phase = phase_of_frames(base_cycles, base_frame_count)
    positions = np.asarray(frame_at_phase(other_cycles, np.mod(phase, other_cycles.count)
                                          if not other_cycles.cyclic else phase), dtype=float)
    inside = (phase >= 0) & (phase <= base_cycles.count)
    positions = np.where(inside & (phase == base_cycles.count) & ~other_cycles.cyclic,
                         other_cycles.boundaries[min(base_cycles.count, other_cycles.count)], positions)
    if base_cycles.cyclic or other_cycles.cyclic:
        return positions
    frames = np.arange(base_frame_count, dtype=float)
    base_first, base_last = float(base_cycles.boundaries[0]), float(base_cycles.boundaries[-1])
    other_first, other_last = float(other_cycles.boundaries[0]), float(other_cycles.boundaries[-1])
    if base_first > 0:
        positions = np.where(frames < base_first, frames / base_first * other_first, positions)
    if base_last < base_frame_count - 1:
        fraction = (frames - base_last) / (base_frame_count - 1 - base_last)
        positions = np.where(frames > base_last,
                             other_last + fraction * (other_frame_count - 1 - other_last), positions)
    return positions


def align_cycle(clip_a: Clip, clip_b: Clip, a: np.ndarray, b: np.ndarray, base: str,
                frame_count: int | None) -> Alignment:
    """Frames paired by gait phase; each whole cycle time-normalised for the fit."""
    from ..gait.cycles import find_cycles

    def cycles_of(clip: Clip, label: str):
        try:
            cycles = find_cycles(clip)
        except PcaBlendError as error:  # e.g. no feet to find contacts with
            return None, f"{label} ({clip.source or clip.name}): {error}"
        return cycles, None if cycles is not None else f"{label} ({clip.source or clip.name})"

    (cycles_a, missing_a), (cycles_b, missing_b) = cycles_of(clip_a, "A"), cycles_of(clip_b, "B")
    missing = [m for m in (missing_a, missing_b) if m]
    if missing:
        return _fallback(clip_a, clip_b, a, b, base, frame_count, "cycle",
                         f"no whole gait cycle found in {' and '.join(missing)}")
    frames_per_cycle = CYCLE_FRAMES if frame_count is None else frame_count
    # METHOD.md: both clips enter the analysis with one frame count, so each gives as many
    # cycles as the other has (its most central ones).
    used = min(cycles_a.count, cycles_b.count)
    base_clip, other_clip = (clip_a, clip_b) if base == "a" else (clip_b, clip_a)
    base_cycles, other_cycles = (cycles_a, cycles_b) if base == "a" else (cycles_b, cycles_a)
    base_rot, other_rot = (a, b) if base == "a" else (b, a)

    other_positions = _paired_positions(base_cycles, base_clip.frame_count, other_cycles, other_clip.frame_count)
    # A looping clip's phase may fall past its last frame: continue from its start.
    looped_positions = np.mod(other_positions, other_clip.frame_count) if other_cycles.cyclic else other_positions
    other_sampled = sample_frames(_looped(other_rot) if other_cycles.cyclic else other_rot, looped_positions)
    a_on_base, b_on_base = _on_base(base, base_rot, other_sampled)
    details = {
        "cycles_a": int(cycles_a.count), "cycles_b": int(cycles_b.count),
        "cyclic_a": bool(cycles_a.cyclic), "cyclic_b": bool(cycles_b.cyclic),
        "cycles_used": used,
        "frames_per_cycle": frames_per_cycle,
        "cycle_seconds_a": float(np.mean(np.diff(cycles_a.boundaries)) * clip_a.frame_time),
        "cycle_seconds_b": float(np.mean(np.diff(cycles_b.boundaries)) * clip_b.frame_time),
    }
    return Alignment(
        "cycle",
        _normalised_cycles(a, _central_cycles(cycles_a.boundaries, used), frames_per_cycle),
        _normalised_cycles(b, _central_cycles(cycles_b.boundaries, used), frames_per_cycle),
        a_on_base, b_on_base, looped_positions * other_clip.frame_time, (), details,
    )


def align_dtw(clip_a: Clip, clip_b: Clip, a: np.ndarray, b: np.ndarray, base: str,
              frame_count: int | None) -> Alignment:
    """The other clip warped onto the base clip's timeline by dynamic time warping."""
    from ..align.dtw import pose_features, warp_times

    base_clip, other_clip = (clip_a, clip_b) if base == "a" else (clip_b, clip_a)
    base_rot, other_rot = (a, b) if base == "a" else (b, a)
    base_times = np.arange(base_clip.frame_count) * base_clip.frame_time
    other_times = np.arange(other_clip.frame_count) * other_clip.frame_time
    try:
        paired = warp_times(base_times, pose_features(base_rot), other_times, pose_features(other_rot))
    except PcaBlendError as error:  # e.g. one clip more than twice as long: the slope bound forbids it
        return _fallback(clip_a, clip_b, a, b, base, frame_count, "dtw",
                         f"no time warp within the slope bound: {error}")
    other_sampled = sample_frames(other_rot, paired / other_clip.frame_time)
    a_on_base, b_on_base = _on_base(base, base_rot, other_sampled)
    count = base_clip.frame_count if frame_count is None else frame_count
    return Alignment("dtw", resample(a_on_base, count), resample(b_on_base, count), a_on_base, b_on_base, paired)


ALIGNERS = {"resample": align_resample, "cycle": align_cycle, "dtw": align_dtw}


def align(mode: str, clip_a: Clip, clip_b: Clip, a: np.ndarray, b: np.ndarray, base: str,
          frame_count: int | None) -> Alignment:
    """Pair the clips' frames by `mode` (one of ALIGN_MODES)."""
    if mode not in ALIGNERS:
        raise PcaBlendError(f"unknown alignment mode {mode!r}; choose from {', '.join(ALIGN_MODES)}")
    return ALIGNERS[mode](clip_a, clip_b, a, b, base, frame_count)
