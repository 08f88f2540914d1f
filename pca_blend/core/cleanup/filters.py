"""Jitter smoothing: a zero-phase Butterworth low-pass along time, and mean jerk to measure it.

Adding two rebuilt signals (the paper's recipes) makes joints tremble; a low-pass on the
result's rotation channels removes that tremble without delaying the motion. The filter is
designed here in numpy (no scipy):

- an order-n Butterworth analogue prototype, |H(iΩ)|² = 1 / (1 + (Ω/Ωc)^(2n));
- the bilinear transform s = (z - 1)/(z + 1), with the cut-off prewarped,
  Ωc = tan(π fc / fs), so the digital filter is exactly -3 dB at fc;
- kept as second-order sections (one first-order section for an odd order), which stay
  accurate where a single polynomial would not (low cut-offs at high frame rates);
- run forward then backward (as scipy's ``filtfilt``), so the phase cancels and the gain is
  |H|² = 1 / (1 + (tan(π f/fs) / tan(π fc/fs))^(2n)).

Edges. The straight line through the first and last frames is taken off before filtering and
added back after (a zero-phase filter with unit gain at 0 Hz passes a line unchanged, so this
is exact for constants and lines). The rest, zero at both ends, is padded at each end by its
odd reflection (scipy's ``padtype='odd'``), as long as the slowest pole needs to settle (at
least 3 filter lengths, at most the clip's own length), and each pass starts in the steady
state of its first value, so there is no start-up transient. As with scipy's odd padding, the
first and last frames stay where they are (to rounding, once the clip is longer than the
padding wants): the result starts and ends on the clip's own poses.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import PcaBlendError

DEFAULT_ORDER = 2
MAX_ORDER = 8
# Padding runs until the slowest pole's transient has fallen to this fraction.
SETTLE_TOLERANCE = 1e-9


def _check_frame_time(frame_time: float) -> float:
    frame_time = float(frame_time)
    if not (math.isfinite(frame_time) and frame_time > 0.0):
        raise PcaBlendError(f"frame time must be a positive number of seconds, got {frame_time:g}")
    return frame_time


def _check_cutoff(cutoff_hz: float, frame_time: float) -> float:
    cutoff_hz = float(cutoff_hz)
    rate = 1.0 / frame_time
    nyquist = 0.5 * rate
    if not (math.isfinite(cutoff_hz) and 0.0 < cutoff_hz < nyquist):
        raise PcaBlendError(
            f"smoothing cut-off {cutoff_hz:g} Hz must be above 0 and below {nyquist:g} Hz, "
            f"half the clip's frame rate of {rate:g} frames per second"
        )
    return cutoff_hz


def _check_order(order: int) -> int:
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or not 1 <= order <= MAX_ORDER:
        raise PcaBlendError(f"filter order must be a whole number from 1 to {MAX_ORDER}, got {order!r}")
    return int(order)


def butterworth_sections(cutoff_hz: float, frame_time: float, order: int = DEFAULT_ORDER) -> np.ndarray:
    """(S, 6) second-order sections [b0, b1, b2, 1, a1, a2] of a digital Butterworth low-pass.

    Bilinear transform of the analogue prototype with the cut-off prewarped; every section has
    gain exactly 1 at 0 Hz. Same layout as scipy's ``butter(..., output='sos')``.
    """
    frame_time = _check_frame_time(frame_time)
    cutoff_hz = _check_cutoff(cutoff_hz, frame_time)
    order = _check_order(order)
    warped = math.tan(math.pi * cutoff_hz * frame_time)  # prewarped analogue cut-off Ωc
    # Prototype poles on the left half of the unit circle, scaled to Ωc, mapped to z.
    angles = np.pi * (2 * np.arange(order) + order + 1) / (2 * order)
    poles = (1.0 + warped * np.exp(1j * angles)) / (1.0 - warped * np.exp(1j * angles))
    sections = []
    for k in range(order // 2):  # poles k and order-1-k are a conjugate pair
        pole = poles[k]
        a = np.array([1.0, -2.0 * pole.real, abs(pole) ** 2])
        # Both zeros at z = -1 (the Nyquist frequency); unit gain at z = 1.
        sections.append(np.concatenate([np.array([1.0, 2.0, 1.0]) * a.sum() / 4.0, a]))
    if order % 2:
        pole = poles[order // 2].real  # the real pole of an odd order
        a = np.array([1.0, -pole, 0.0])
        sections.append(np.concatenate([np.array([1.0, 1.0, 0.0]) * a.sum() / 2.0, a]))
    return np.array(sections)


def _steady_states(sections: np.ndarray) -> np.ndarray:
    """(S, 2) direct-form-II-transposed states of each section for a constant input of 1."""
    b0, b1, b2, _, a1, a2 = sections.T
    # With input and output both 1 (unit gain at 0 Hz): z1 = b2 - a2, z0 = b1 - a1 + z1.
    state_1 = b2 - a2
    return np.stack([b1 - a1 + state_1, state_1], axis=1)


BLOCK_FRAMES = 48  # frames a section filters with one matrix product (`_run_sections`)


def _block_matrices(section: np.ndarray, length: int):
    """One section over ``length`` frames as matrices: outputs ``y = T x + O s`` and the state
    after them ``A^length s + W x`` for the inputs x (length,) and the state s (2,) before.

    The section in state-space form: s' = A s + B x, y = s[0] + b0 x (direct form II
    transposed), so T holds the impulse response b0, C B, C A B, ... (C = [1, 0])."""
    b0, b1, b2, _, a1, a2 = section
    transition = np.array([[-a1, 1.0], [-a2, 0.0]])
    inflow = np.array([b1 - a1 * b0, b2 - a2 * b0])
    powers = [np.eye(2)]
    for _ in range(length):
        powers.append(transition @ powers[-1])
    response = np.array([b0] + [powers[k - 1][0] @ inflow for k in range(1, length)])
    outputs = np.zeros((length, length))
    for k in range(length):
        outputs[k, :k + 1] = response[k::-1]
    from_state = np.array([powers[k][0] for k in range(length)])  # (length, 2)
    to_state = np.stack([powers[length - 1 - j] @ inflow for j in range(length)], axis=1)  # (2, length)
    return outputs, from_state, powers[length], to_state


def _run_sections(sections: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Filter (F, C) along axis 0, each section in direct form II transposed, starting in the
    steady state of the first row; BLOCK_FRAMES frames at a time as one matrix product
    (`_block_matrices`: the same recursion, to rounding, without a Python step per frame)."""
    output = np.array(values, dtype=float)
    for section, (zi0, zi1) in zip(sections, _steady_states(sections)):
        outputs, from_state, across, to_state = _block_matrices(section, BLOCK_FRAMES)
        # Every section has unit gain at 0 Hz, so each sees the first row as its steady input.
        state = np.stack([zi0 * output[0], zi1 * output[0]])  # (2, C)
        for start in range(0, output.shape[0], BLOCK_FRAMES):
            block = output[start:start + BLOCK_FRAMES]
            count = block.shape[0]
            filtered = outputs[:count, :count] @ block + from_state[:count] @ state
            if count == BLOCK_FRAMES:  # (a shorter block is the last)
                state = across @ state + to_state @ block
            output[start:start + count] = filtered
    return output


def _pad_length(sections: np.ndarray, frame_count: int) -> int:
    """Frames of odd reflection at each end: until the slowest pole settles, within the clip."""
    radius = 0.0
    for section in sections:
        radius = max(radius, float(np.max(np.abs(np.roots(section[3:])), initial=0.0)))
    settle = math.ceil(math.log(SETTLE_TOLERANCE) / math.log(radius)) if 0.0 < radius < 1.0 else 0
    filter_length = 2 * len(sections) + 1
    return min(frame_count - 1, max(3 * filter_length, settle))


def lowpass(values: np.ndarray, frame_time: float, cutoff_hz: float, *, order: int = DEFAULT_ORDER) -> np.ndarray:
    """(F, C) channels low-passed along time (axis 0) with zero phase: Butterworth forward and back.

    ``cutoff_hz`` must lie between 0 and half the frame rate (1 / (2 frame_time)). A constant
    or a straight line comes out unchanged; a clip of fewer than 3 frames is all line, and
    comes out unchanged too.
    """
    values = np.asarray(values, dtype=float)
    if values.ndim != 2:
        raise PcaBlendError(f"lowpass needs values of shape (frames, channels), got shape {values.shape}")
    sections = butterworth_sections(cutoff_hz, frame_time, order)
    if not np.isfinite(values).all():
        raise PcaBlendError("cannot smooth channels that hold values that are not finite numbers")
    frame_count = values.shape[0]
    if frame_count < 3 or values.shape[1] == 0:
        return values.copy()
    # The chord from first to last frame passes unchanged; filter only what is left.
    fraction = np.linspace(0.0, 1.0, frame_count)[:, None]
    chord = values[0] + fraction * (values[-1] - values[0])
    rest = values - chord
    pad = _pad_length(sections, frame_count)
    # Odd reflection about the end points (rest is 0 there): 2*x[0] - x[k] and 2*x[-1] - x[-1-k].
    padded = np.concatenate([2.0 * rest[0] - rest[pad:0:-1], rest, 2.0 * rest[-1] - rest[-2:-pad - 2:-1]])
    forward = _run_sections(sections, padded)
    backward = _run_sections(sections, forward[::-1])[::-1]
    return chord + backward[pad:pad + frame_count]


def mean_jerk(values: np.ndarray, frame_time: float) -> float:
    """Mean |d³x/dt³| over frames and channels (third finite difference / frame_time³).

    Units per second cubed (radians/s³ for rotation channels); 0 for fewer than 4 frames.
    """
    frame_time = _check_frame_time(frame_time)
    values = np.asarray(values, dtype=float)
    if values.ndim != 2:
        raise PcaBlendError(f"mean_jerk needs values of shape (frames, channels), got shape {values.shape}")
    if values.shape[0] < 4 or values.shape[1] == 0:
        return 0.0
    jerk = np.diff(values, n=3, axis=0) / frame_time**3
    return float(np.mean(np.abs(jerk)))
