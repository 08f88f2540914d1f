"""Single-frame spikes in captured rotations: found, repaired for the analysis, reported.

A capture glitch (a toe that flips 180 degrees for one frame and back) is a frame far from
both its neighbours while the neighbours agree. The PCA would spread it into other joints,
so the analysis sees the frame replaced by its neighbours' midpoint.

Frame f of joint j is a spike when

- the turns f-1 -> f and f -> f+1 both exceed ``max(SPIKE_FLOOR_DEG, SPIKE_FACTOR * typical)``,
  where ``typical`` is the joint's 95th percentile per-frame turn over the clip, and
- the turn f-1 -> f+1 is below ``UNDONE_RATIO`` times the smaller of those two (undone).

Nothing here knows the frame rate, and nothing needs to: a glitch is a displacement of one
sample (degrees), compared with what the same joint does per frame in the same clip.
The first and last frames have one neighbour and are never spikes.

Two glitched frames in a row are not single-frame spikes: each has one small turn (to the
other glitched frame), so neither is found, and they are left as they are. A joint that
alternates between two poses frame by frame (N G N G N) makes every frame of the run look
like a spike, the good frames between the glitches too; in a run of adjacent candidates of odd
length, the frames at both ends and every other one between are the spikes (they differ from
the frames around the run); a run of even length has no such reading and is left alone.
"""

from __future__ import annotations

import numpy as np

from ..errors import PcaBlendError
from .euler import TAU
from .so3 import geodesic_angle, slerp

# Percentile of the joint's per-frame turns that stands for what it does when it moves: a
# walk's joints rest on many frames, so the median says little; glitches move it only once
# they make over 5% of the steps (2.5% of the frames).
TYPICAL_PERCENTILE = 95.0
# How far beyond the typical turn a spike's two turns must go. On the real clips (at 120 fps
# and subsampled to 60 and 30 fps) the frames that the motion leaves and comes back to (fast
# reversals, undone as a spike is) turn at most 1.7 times the typical turn: 3 keeps a margin
# of nearly 2, and still finds a 40-degree glitch on a joint whose typical turn is up to
# 13 degrees a frame (most joints of those walks at 30 fps: median 4, fastest knee 20).
SPIKE_FACTOR = 3.0
# Least turn (degrees) of a spike, for joints that barely move: a still joint's capture noise
# is far below it, and a one-frame excursion under 10 degrees is too small to matter to the
# PCA. It is a displacement of one sample, the same at any frame rate.
SPIKE_FLOOR_DEG = 10.0
# Undone: the neighbours lie closer to each other than half the excursion. Smooth motion has
# f-1 -> f+1 about twice each step: on the real clips at 120 and 60 fps, every frame with
# both steps over 10 degrees keeps above 1.6 (at 30 fps fast reversals go lower, and the
# factor above keeps them out).
UNDONE_RATIO = 0.5


def _large_turns(steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(F-2, J) the smaller of the turns into and out of frames 1..F-2, and (J,) each joint's
    threshold they must both exceed, from (F-1, J) per-frame turns (F >= 3), degrees."""
    typical = np.percentile(steps, TYPICAL_PERCENTILE, axis=0)
    threshold = np.maximum(SPIKE_FLOOR_DEG, SPIKE_FACTOR * typical)
    return np.minimum(steps[:-1], steps[1:]), threshold


def _flag(steps: np.ndarray, skips: np.ndarray, large: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """(F, J) spikes from (F-1, J) per-frame turns and (F-2, J) turns over two frames, degrees
    (``large``, `_large_turns` of the steps, saves finding them again)."""
    frame_count = steps.shape[0] + 1
    spikes = np.zeros((frame_count,) + steps.shape[1:], dtype=bool)
    if frame_count < 3:
        return spikes
    smaller, threshold = _large_turns(steps) if large is None else large
    candidates = (smaller > threshold) & (skips < UNDONE_RATIO * smaller)
    spikes[1:-1] = candidates
    for column in np.flatnonzero(candidates.any(axis=0)):
        spikes[:, column] = _single_frames(spikes[:, column])
    return spikes


def _single_frames(candidates: np.ndarray) -> np.ndarray:
    """(F,) the spikes among one joint's candidate frames: isolated ones, and in a run of
    adjacent candidates of odd length the frames at even offsets from its start."""
    spikes = np.zeros_like(candidates)
    frames = np.flatnonzero(candidates)
    runs = np.split(frames, np.flatnonzero(np.diff(frames) > 1) + 1)
    for run in runs:
        if len(run) % 2 == 1:
            spikes[run[::2]] = True
    return spikes


def _check_rotations(rotations: np.ndarray) -> np.ndarray:
    rotations = np.asarray(rotations, dtype=float)
    if rotations.ndim != 4 or rotations.shape[-2:] != (3, 3):
        raise PcaBlendError(f"spike search needs rotations of shape (F, J, 3, 3), got {rotations.shape}")
    return rotations


def find_spikes(rotations: np.ndarray) -> np.ndarray:
    """(F, J) bool: the single-frame spikes of (F, J, 3, 3) local joint rotations."""
    rotations = _check_rotations(rotations)
    if rotations.shape[0] < 3:
        return np.zeros(rotations.shape[:2], dtype=bool)
    steps = np.degrees(geodesic_angle(rotations[:-1], rotations[1:]))
    # The turn over two frames counts only where both turns exceed the threshold (a few
    # frames): taken there alone, the rest left at infinity (never undone).
    large = _large_turns(steps)
    frames, joints = np.nonzero(large[0] > large[1])
    skips = np.full(large[0].shape, np.inf)
    skips[frames, joints] = np.degrees(geodesic_angle(rotations[frames, joints], rotations[frames + 2, joints]))
    return _flag(steps, skips, large)


def repair_spikes(rotations: np.ndarray, spikes: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(F, J, 3, 3) rotations with each spike replaced by the slerp midpoint of its two
    neighbours (which are never spikes themselves), and the (F, J) spikes (``spikes``, the
    `find_spikes` of the same rotations, saves finding them again)."""
    rotations = _check_rotations(rotations)
    spikes = find_spikes(rotations) if spikes is None else np.asarray(spikes, dtype=bool)
    repaired = rotations.copy()
    frames, joints = np.nonzero(spikes)
    repaired[frames, joints] = slerp(rotations[frames - 1, joints], rotations[frames + 1, joints], 0.5)
    return repaired, spikes


def _check_channels(angles: np.ndarray) -> np.ndarray:
    angles = np.asarray(angles, dtype=float)
    if angles.ndim != 2:
        raise PcaBlendError(f"spike search needs angle channels of shape (F, K), got {angles.shape}")
    return angles


def _circular(difference: np.ndarray) -> np.ndarray:
    """Angle differences (radians) moved into [-pi, pi): the turn, whichever branch each side is on."""
    return difference - TAU * np.floor((difference + np.pi) / TAU)


def find_channel_spikes(angles: np.ndarray) -> np.ndarray:
    """(F, K) bool: single-frame spikes of (F, K) angle channels (radians), each channel on
    its own, by the same rule as rotations.

    For joints with one or two rotation channels, whose turn is not one rotation of three.
    A channel's turn is its change on the circle (below a half turn), so 2*pi wraps are no
    turn, and a half-turn spike is undone however it would be unwrapped.
    """
    angles = _check_channels(angles)
    if angles.shape[0] < 3:
        return np.zeros(angles.shape, dtype=bool)
    steps = np.degrees(np.abs(_circular(np.diff(angles, axis=0))))
    skips = np.degrees(np.abs(_circular(angles[2:] - angles[:-2])))
    return _flag(steps, skips)


def repair_channel_spikes(angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(F, K) angles with each spike replaced by its neighbours' midpoint on the circle, on the
    2*pi branch of the frame before (other frames unchanged), and the (F, K) spikes."""
    angles = _check_channels(angles)
    spikes = find_channel_spikes(angles)
    repaired = angles.copy()
    frames, channels = np.nonzero(spikes)
    before, after = angles[frames - 1, channels], angles[frames + 1, channels]
    repaired[frames, channels] = before + 0.5 * _circular(after - before)
    return repaired, spikes


def spikes_by_joint(spikes: np.ndarray, joint_names: list[str]) -> dict[str, list[int]]:
    """Joint name -> its spike frames (0-based), for the joints that have any, in joint order."""
    spikes = np.asarray(spikes, dtype=bool)
    if spikes.ndim != 2 or spikes.shape[1] != len(joint_names):
        raise PcaBlendError(
            f"spikes of shape {spikes.shape} do not match {len(joint_names)} joint names"
        )
    return {name: np.flatnonzero(spikes[:, j]).tolist()
            for j, name in enumerate(joint_names) if spikes[:, j].any()}
