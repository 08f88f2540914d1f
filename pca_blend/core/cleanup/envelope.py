"""A smooth upper envelope of a signal: never below it, zero far from where it is non-zero.

``upper_envelope(values, w)`` is the running maximum of ``values`` over the 2w + 1 frames
around each frame, then a Hann-weighted mean over as many frames. Every weight of the mean
lies within w frames of the frame, where the running maximum is at least the frame's own
value, so the envelope is at least ``values`` everywhere; it is the mean of values that
``values`` reaches, so it never exceeds their maximum; it is zero more than 2w frames from
any non-zero value (for values >= 0); and its second difference on a frame is at most
``pi / (2 (w + 1)**2)`` (the largest slope of the weights) times the total variation of
the running maximum within w frames of it, so a wide window gives a slow, gentle envelope.
"""

from __future__ import annotations

import numpy as np

from ..errors import PcaBlendError


def running_maximum(values: np.ndarray, half_width: int) -> np.ndarray:
    """(N,) the maximum of ``values`` over frames i - half_width .. i + half_width (those
    inside the array)."""
    values = np.asarray(values, dtype=float)
    if half_width < 0:
        raise PcaBlendError(f"a running maximum needs a half width of 0 or more frames, got {half_width}")
    if values.size == 0 or half_width == 0:
        return values.copy()
    padded = np.concatenate([np.full(half_width, -np.inf), values, np.full(half_width, -np.inf)])
    return np.lib.stride_tricks.sliding_window_view(padded, 2 * half_width + 1).max(axis=1)


def hann_weights(half_width: int) -> np.ndarray:
    """(2 half_width + 1,) raised-cosine weights summing to 1, positive on every frame."""
    offsets = np.arange(-half_width, half_width + 1)
    weights = 1.0 + np.cos(np.pi * offsets / (half_width + 1.0))
    return weights / weights.sum()


def upper_envelope(values: np.ndarray, half_width: int) -> np.ndarray:
    """(N,) a smooth function >= ``values`` on every frame (module docstring).

    The running maximum is extended by its end values before the mean, which keeps the bound
    at the array's ends (there the window's maximum covers every frame the mean reaches).
    """
    peaks = running_maximum(values, half_width)
    if peaks.size == 0 or half_width == 0:
        return peaks
    padded = np.concatenate([np.full(half_width, peaks[0]), peaks, np.full(half_width, peaks[-1])])
    smooth = np.convolve(padded, hann_weights(half_width), mode="valid")
    # The mean of values >= x is >= x in exact arithmetic; rounding may leave it an ulp short.
    return np.maximum(smooth, values)
