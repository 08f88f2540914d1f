"""Gait cycles: from one heel strike of a foot to its next, and a phase for every frame.

A gait cycle (the paper's unit: one right step and one left step) runs from a heel strike
of one foot, the contact onset, to the next strike of the same foot, with a strike of the
other foot in between. Phase k is the start of cycle k and grows linearly within a cycle, so
two clips are aligned by sampling each at the same phase. A loop (a clip whose last frame
runs into its first) is read around the seam, and all of it counts as cycles.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import PcaBlendError
from ..motion.clip import Clip
from ..motion.kinematics import euler_channels, local_rotations
from ..rotations.euler import euler_to_matrix
from ..rotations.so3 import geodesic_angle
from .contacts import detect_contacts, remove_flicker, true_runs
from .feet import SIDES, Foot, find_feet, gait_pair

# A clip loops when the mean joint rotation from its last frame to its first is below this,
# or below LOOP_STEPS typical frame-to-frame steps where frames are far apart (low rates).
# Measured: CMU loops 0.1-0.4 deg, the samples 0.4-1 deg, CMU start-walk-stop takes 16-19 deg.
LOOP_DEGREES = 5.0
LOOP_STEPS = 3.0
# A stretch longer than this between two strikes of one foot is a pause, not a cycle.
MAX_CYCLE_SECONDS = 3.0
# Fraction of a cycle at either end where a strike of the other foot counts as landing
# together with this foot's (CMU 131_01 stops with both feet down one frame apart).
STRIKE_MARGIN = 0.1


@dataclass(frozen=True)
class GaitCycles:
    """Whole gait cycles of a clip: cycle i runs from ``boundaries[i]`` to ``boundaries[i + 1]``.

    Boundaries are frame indices (heel strikes of ``foot``), increasing. In a ``cyclic``
    clip the last boundary is the first plus the clip's frame count: the last cycle runs
    over the seam into the clip's start.
    """

    boundaries: np.ndarray  # (count + 1,) frames, float
    foot: str  # 'left' or 'right': whose heel strikes delimit the cycles
    cyclic: bool

    @property
    def count(self) -> int:
        return int(len(self.boundaries)) - 1


def _local_rotations(clip: Clip) -> np.ndarray:
    """(F, J', 3, 3) local rotations of the joints below the root that rotate.

    The root is left out: its rotation carries the heading, which a looped walk may change.
    """
    joints = [index for index, joint in enumerate(clip.skeleton.joints) if joint.parent >= 0 and joint.rotation_order]
    usual = [euler_channels(clip, index) for index in joints]
    if joints and all(u is not None and u[1] == usual[0][1] for u in usual):
        # One order for all (the usual case): every joint's matrices in one call, written in
        # place (the same values as joint by joint, without copying each into its column).
        return euler_to_matrix(clip.motion[:, [u[0] for u in usual]], usual[0][1])
    rotations = np.empty((clip.frame_count, len(joints), 3, 3))
    for k, index in enumerate(joints):
        rotations[:, k] = local_rotations(clip, index)
    return rotations


def _seam_and_steps(clip: Clip) -> tuple[float, np.ndarray]:
    """Mean geodesic angle (degrees, over the joints below the root) from the last frame
    to the first, and (F-1,) the same from each frame to the next."""
    rotations = _local_rotations(clip)
    if clip.frame_count < 2 or rotations.shape[1] == 0:
        return float("inf"), np.zeros(0)
    steps = np.degrees(geodesic_angle(rotations[:-1], rotations[1:]).mean(axis=1))
    seam = float(np.degrees(geodesic_angle(rotations[-1], rotations[0]).mean()))
    return seam, steps


def seam_angle(clip: Clip) -> float:
    """Mean joint rotation (degrees, joints below the root) from the last frame to the
    first: small when the clip's end runs into its start; inf without two frames."""
    return _seam_and_steps(clip)[0]


def _loops(clip: Clip) -> bool:
    """Whether the end pose is close to the start pose: under LOOP_DEGREES, or under
    LOOP_STEPS typical frame-to-frame steps where frames lie far apart."""
    seam, steps = _seam_and_steps(clip)
    if len(steps) < 2:
        return False
    return seam < max(LOOP_DEGREES, LOOP_STEPS * float(np.median(steps)))


def _strikes(contact: np.ndarray, cyclic: bool) -> np.ndarray:
    """Frames where a foot's contact begins (its heel strikes). Without wrap-around the
    first frame is no strike: the contact may have begun before the clip."""
    before = np.roll(contact, 1) if cyclic else np.concatenate([[True], contact[:-1]])
    return np.flatnonzero(contact & ~before)


def _steps_between(strikes: np.ndarray, start, stop):
    """Strikes of the other foot (sorted) inside a cycle, away from its ends: a strike within
    STRIKE_MARGIN of the cycle's length of either end lands with this foot's, no step.
    ``start`` and ``stop`` may be arrays of cycles: a binary search each, not a scan."""
    margin = STRIKE_MARGIN * (np.asarray(stop, dtype=float) - start)
    inside = np.searchsorted(strikes, stop - margin, side="left") - np.searchsorted(strikes, start + margin, side="right")
    return np.maximum(inside, 0)


def _cyclic_boundaries(own: np.ndarray, other: np.ndarray, frame_count: int) -> np.ndarray:
    """Strikes of one foot around a loop, each next one kept only after a strike of the
    other foot (two strikes with no step of the other foot between them are one cycle)."""
    if len(own) == 0 or len(other) == 0:
        return np.zeros(0)
    other = np.concatenate([other, other + frame_count])  # the other foot's strikes, twice round
    kept = [float(own[0])]
    for strike in list(own[1:]) + [own[0] + frame_count]:
        if _steps_between(other, kept[-1], strike) > 0:
            kept.append(float(strike))
    if len(kept) < 2:
        return np.zeros(0)
    kept[-1] = kept[0] + frame_count  # the last cycle closes the loop
    return np.array(kept)


def _longest_boundaries(own: np.ndarray, other: np.ndarray, max_frames: float) -> np.ndarray:
    """Boundaries of the longest run of consecutive whole cycles of one foot.

    A whole cycle holds exactly one step (strike) of the other foot: with none the other
    foot took no step, with two it stepped twice while this foot slid or its step went
    unseen.
    """
    starts, stops = own[:-1], own[1:]
    whole = (stops - starts <= max_frames) & (_steps_between(other, starts, stops) == 1)
    runs = true_runs(whole)  # runs of whole cycles, as index ranges into the strikes
    if not runs:
        return np.zeros(0)
    first, stop = max(runs, key=lambda run: run[1] - run[0])  # the first of the longest
    return own[first:stop + 1].astype(float)


def gait_contacts(clip: Clip, up: str = "y", feet: Sequence[Foot] | None = None) -> np.ndarray:
    """(F, 2) contacts [left, right] of the feet that set the gait cycles (``gait_pair`` of
    ``feet``, found from the skeleton if None)."""
    feet = find_feet(clip.skeleton, up) if feet is None else tuple(feet)
    left, right = gait_pair(feet, clip.skeleton)
    return detect_contacts(clip, (feet[left], feet[right]), up)


def find_cycles(
    clip: Clip, contacts: np.ndarray | None = None, up: str = "y", feet: Sequence[Foot] | None = None
) -> GaitCycles | None:
    """Whole gait cycles of a clip, or None when there is none.

    ``contacts`` (F, 2) are those of the gait pair [left, right]; if None they are
    detected (``gait_contacts``: heights along ``up``, the pair chosen from ``feet``).
    The cycles are those of the foot with more of them, the right foot on a tie (the
    paper's cycle: a right step, then a left step). A loop (``seam_angle`` small, measured
    against the frame-to-frame change) is read around the seam and covers the whole clip,
    provided both feet strike in it; otherwise the longest run of consecutive whole cycles.
    """
    contacts = gait_contacts(clip, up, feet) if contacts is None else np.asarray(contacts, dtype=bool)
    if contacts.shape != (clip.frame_count, 2):
        raise PcaBlendError(
            f"contacts of shape {contacts.shape} do not fit clip {clip.name!r} "
            f"({clip.frame_count} frames, 2 feet)"
        )
    if clip.frame_count < 3:
        return None
    if _loops(clip):
        wrapped = remove_flicker(contacts, clip.frame_time, cyclic=True)
        strikes = [_strikes(wrapped[:, side], cyclic=True) for side in range(2)]
        found = [_cyclic_boundaries(strikes[side], strikes[1 - side], clip.frame_count) for side in range(2)]
        cycles = _pick(found, cyclic=True)
        if cycles is not None:
            return cycles
    strikes = [_strikes(contacts[:, side], cyclic=False) for side in range(2)]
    max_frames = MAX_CYCLE_SECONDS / clip.frame_time
    found = [_longest_boundaries(strikes[side], strikes[1 - side], max_frames) for side in range(2)]
    return _pick(found, cyclic=False)


def _pick(found: list[np.ndarray], cyclic: bool) -> GaitCycles | None:
    """The foot with more cycles (the right one on a tie), or None with no cycle."""
    left, right = (len(boundaries) - 1 for boundaries in found)
    side = 0 if left > right else 1
    if len(found[side]) < 2:
        return None
    return GaitCycles(found[side], SIDES[side], cyclic)


def _period(cycles: GaitCycles) -> float:
    return float(cycles.boundaries[-1] - cycles.boundaries[0])


def phase_of_frames(cycles: GaitCycles, frame_count: int) -> np.ndarray:
    """(frame_count,) phase of every frame: k at ``boundaries[k]``, linear within a cycle.

    Before the first and after the last boundary the phase goes on at the first and the
    last cycle's rate (below 0, above ``count``); in a cyclic clip the frames before the
    first boundary are read one loop later instead, so every phase lies in [0, count).
    """
    boundaries = np.asarray(cycles.boundaries, dtype=float)
    if cycles.count < 1:
        raise PcaBlendError("gait cycles need at least one cycle (two boundaries)")
    frames = np.arange(frame_count, dtype=float)
    knots = np.arange(cycles.count + 1, dtype=float)
    if cycles.cyclic:
        if not np.isclose(_period(cycles), frame_count):
            raise PcaBlendError(
                f"cyclic gait cycles span {_period(cycles):g} frames, but the clip has {frame_count}"
            )
        frames = np.where(frames < boundaries[0], frames + frame_count, frames)
        return np.interp(frames, boundaries, knots)
    phase = np.interp(frames, boundaries, knots)
    first = boundaries[1] - boundaries[0]
    last = boundaries[-1] - boundaries[-2]
    phase = np.where(frames < boundaries[0], (frames - boundaries[0]) / first, phase)
    return np.where(frames > boundaries[-1], cycles.count + (frames - boundaries[-1]) / last, phase)


def frame_at_phase(cycles: GaitCycles, phase: np.ndarray | float) -> np.ndarray | float:
    """Frames (float) at the given phases: the inverse of ``phase_of_frames``.

    Phases outside [0, count] are first taken modulo ``count``, so any phase of another
    clip finds a frame inside this clip's cycles. In a cyclic clip the frames are wrapped
    into [0, frame_count) (sample them with wrap-around: the last frame runs into the first).
    """
    boundaries = np.asarray(cycles.boundaries, dtype=float)
    if cycles.count < 1:
        raise PcaBlendError("gait cycles need at least one cycle (two boundaries)")
    phase = np.asarray(phase, dtype=float)
    phase = np.where((phase < 0.0) | (phase > cycles.count), np.mod(phase, cycles.count), phase)
    frames = np.interp(phase, np.arange(cycles.count + 1, dtype=float), boundaries)
    if cycles.cyclic:
        frames = np.mod(frames, _period(cycles))
    return frames if frames.ndim else float(frames)
