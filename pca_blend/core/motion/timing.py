"""Time normalisation: resampling a clip to a given frame count (the paper's 60 frames a cycle)."""

from __future__ import annotations

import numpy as np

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
