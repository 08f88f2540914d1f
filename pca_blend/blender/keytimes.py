"""When to sample an action: at its own key times, which need not fall on the scene's frames.

glTF places keys in seconds, so a 30 fps clip in a 24 fps scene has keys every 0.8 frames,
and some clips have gaps (the Fox's Run: 17 keys a frame apart, then 8 more after a gap of
4.8 frames). An action whose keys are evenly spaced is sampled at exactly those times; any
other over its range at its mean key spacing (as many samples as it has key times).
"""

from __future__ import annotations

import bpy
import numpy as np

from ..core.errors import PcaBlendError

# Key times closer than this (frames) are one time: Blender keeps them in float32.
SAME_TIME = 1e-3
# Spacings within this fraction of their mean count as even (float32 times at frame 10^5
# are 0.008 frames apart; real gaps are whole frames).
EVEN_SPACING = 0.01


def key_times(curves: list[bpy.types.FCurve]) -> np.ndarray:
    """(N,) the distinct frames the curves have keys on, ascending."""
    chunks: list[np.ndarray] = []
    for curve in curves:
        count = len(curve.keyframe_points)
        if count:
            co = np.empty(2 * count, dtype=np.float32)
            curve.keyframe_points.foreach_get("co", co)
            if not (chunks and np.array_equal(chunks[-1], co[0::2])):  # baked curves share their times
                chunks.append(co[0::2])
    if not chunks:
        return np.zeros(0)
    times = np.unique(np.concatenate(chunks)).astype(float)
    keep = np.concatenate([[True], np.diff(times) > SAME_TIME])
    return times[keep]


def sample_frames(times: np.ndarray, frame_step: float | None = None) -> tuple[np.ndarray, float]:
    """(frames, step): where to sample an action with keys at `times`, and the spacing in frames.

    Evenly spaced key times are the frames themselves; uneven ones give as many frames evenly
    over their range. `frame_step` (frames) asks for that spacing over the range instead. A
    single key gives one frame, one scene frame long.
    """
    times = np.asarray(times, dtype=float)
    if times.size == 0:
        raise PcaBlendError("the action has no keys to sample")
    start, end = float(times[0]), float(times[-1])
    if frame_step is not None:
        if not frame_step > 0.0:
            raise PcaBlendError(f"the frame step must be positive, got {frame_step}")
        count = int(np.floor((end - start) / frame_step + SAME_TIME)) + 1
        return start + frame_step * np.arange(count), float(frame_step)
    if times.size == 1:
        return times.copy(), 1.0
    step = (end - start) / (times.size - 1)
    if np.abs(np.diff(times) - step).max() <= EVEN_SPACING * step:
        return times.copy(), step
    return np.linspace(start, end, times.size), step


def sample_curve(curve: bpy.types.FCurve, frames: np.ndarray) -> np.ndarray:
    """(F,) what Blender evaluates the curve to at `frames`: its own key values where its keys
    sit on exactly those frames and no modifier changes them, else ``curve.evaluate``."""
    count = len(curve.keyframe_points)
    if count == len(frames) and not len(curve.modifiers):
        co = np.empty(2 * count, dtype=np.float32)
        curve.keyframe_points.foreach_get("co", co)
        if np.array_equal(co[0::2], frames.astype(np.float32)):
            return co[1::2].astype(float)
    return np.array([curve.evaluate(float(frame)) for frame in frames])
