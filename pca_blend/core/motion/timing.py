"""Time normalisation: resampling a clip to a given frame count (the paper's 60 frames a cycle)."""

from __future__ import annotations

import numpy as np

from ..motion.clip import Clip
from ..errors import PcaBlendError


def resample(values: np.ndarray, frame_count: int) -> np.ndarray:
    """(frame_count, ...) linear interpolation of (F, ...) ``values`` over normalised clip time.

    The first frame maps to the first and the last to the last. One input frame is repeated;
    ``frame_count == F`` returns an exact copy. Angles must be continuous (unwrapped) first.
    """
    values = np.asarray(values, dtype=float)
    if isinstance(frame_count, bool) or int(frame_count) != frame_count or frame_count < 1:
        raise PcaBlendError(f"cannot resample to {frame_count!r} frames: need a whole number >= 1")
    frame_count = int(frame_count)
    if values.ndim == 0 or values.shape[0] == 0:
        raise PcaBlendError("cannot resample a clip with no frames")
    source_count = values.shape[0]
    if frame_count == source_count:
        return values.copy()
    if source_count == 1:
        return np.repeat(values, frame_count, axis=0)
    # Position of each new frame on the old frame axis, 0 .. F-1.
    times = np.linspace(0.0, source_count - 1.0, frame_count)
    left = np.minimum(np.floor(times).astype(int), source_count - 2)
    weight = (times - left).reshape((frame_count,) + (1,) * (values.ndim - 1))
    return values[left] * (1.0 - weight) + values[left + 1] * weight


def resampled_frame_time(clip: Clip, frame_count: int) -> float:
    """Frame time that keeps the span from first to last frame: (n-1)*new = (F-1)*old.

    With one frame on either side there is no span to keep, and the old frame time stays.
    """
    if frame_count > 1 and clip.frame_count > 1:
        return clip.frame_time * (clip.frame_count - 1) / (frame_count - 1)
    return clip.frame_time


def resample_clip(clip: Clip, frame_count: int) -> Clip:
    """``clip`` with every channel resampled to ``frame_count`` frames (see ``resample``).

    Rotation channels are interpolated as plain numbers, so the caller unwraps them first
    (``euler.unwrap`` or ``continuity.make_continuous``); otherwise a jump from +180 to -180
    degrees is interpolated through 0. The frame time keeps the time from the first to the
    last frame (``resampled_frame_time``), so the clip plays at the same speed.
    """
    if clip.frame_count == 0:
        raise PcaBlendError(f"clip {clip.name!r} ({clip.source or 'no file'}) has no frames to resample")
    return clip.with_motion(
        resample(clip.motion, frame_count), frame_time=resampled_frame_time(clip, frame_count)
    )
