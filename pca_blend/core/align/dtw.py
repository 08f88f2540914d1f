"""Dynamic time warping: which frame of another clip each frame of the base clip matches.

Poses are compared through ``pose_features`` (cos and sin of every angle, so a 2*pi wrap
changes nothing). ``dtw_path`` finds the cheapest monotone path from the first pair of frames
to the last whose every step has a slope in [1/s, s], s = floor(max_slope), optionally
within a band of fixed width around the diagonal (linear in the frames): the steps are
(1, k) and (k, 1) for k = 1..s, weighted symmetrically (Sakoe & Chiba 1978: a step (a, b)
costs 2 d at its first cell and d at each further cell, a + b in all, so no path is favoured
for its shape). The path is then read as a fractional position in the other clip for every
reference frame, which ``warp_times`` turns into seconds for clips of any frame rate.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import PcaBlendError

# Largest slope bound accepted: step codes are stored as int8 (2 s - 1 codes), and slopes
# beyond this are no constraint at all for motion.
MAX_SLOPE_LIMIT = 16
# Backpointers are one byte per cell inside the allowed region: refuse beyond this many
# (250 MB) and ask for a band instead of running out of memory.
MAX_PATH_CELLS = 250_000_000
# warp_times' default band: the path stays within this many seconds of the diagonal of the
# two timelines stretched onto each other. A second is about one gait cycle; a time
# warp that needs more is pairing different motions, not one motion at two paces.
DEFAULT_BAND_SECONDS = 1.0
# The slope bound alignment uses: either clip is played at most this many times faster.
DTW_MAX_SLOPE = 2
# Rows of the local cost computed per matrix product, bounded so a block stays small.
_BLOCK_BYTES = 16_000_000


def pose_features(
    rotations: np.ndarray, *, frame_time: float | None = None, velocity_weight: float = 0.0
) -> np.ndarray:
    """(F, 2K) features of (F, K) rotation channels in radians: ``[cos(angles), sin(angles)]``.

    The Euclidean distance between two such rows is the sum over channels of the chord
    2 |sin((a - b) / 2)|, squared: insensitive to 2*pi wraps, close to |a - b| for small
    differences. With ``velocity_weight > 0`` the time derivative of those features (per
    second, so it needs ``frame_time``, and clips at different rates stay comparable) is
    appended times the weight, giving (F, 4K).
    """
    rotations = np.asarray(rotations, dtype=float)
    if rotations.ndim != 2:
        raise PcaBlendError(
            f"pose features need rotations of shape (frames, channels), got {rotations.shape}"
        )
    if not np.all(np.isfinite(rotations)):
        raise PcaBlendError("pose features need finite rotation values (found NaN or inf)")
    features = np.concatenate([np.cos(rotations), np.sin(rotations)], axis=1)
    if velocity_weight == 0.0:
        return features
    if frame_time is None or not frame_time > 0.0:
        raise PcaBlendError(f"velocity features need a positive frame time, got {frame_time!r}")
    if rotations.shape[0] < 2:
        velocity = np.zeros_like(features)
    else:
        velocity = np.gradient(features, frame_time, axis=0)
    return np.concatenate([features, velocity_weight * velocity], axis=1)


def dtw_path(
    reference: np.ndarray,
    other: np.ndarray,
    *,
    max_slope: float = 2.0,
    window: float | None = None,
    band: float | None = None,
    smoothing: int = 2,
) -> np.ndarray:
    """(N,) position in ``other`` (M, D) matched by each frame of ``reference`` (N, D).

    The positions run from exactly 0 to exactly M - 1, strictly increasing, and every step
    from one reference frame to the next advances between 1/s and s frames of ``other``
    (s = floor(max_slope)). They are the DTW path read as a polyline through its step
    corners, evaluated at each reference frame, then smoothed by a moving average of
    ``smoothing`` frames either side (mirrored at the ends, which keeps both end points and
    averages the steps, so the slope bound still holds).

    ``window``, if given, is a Sakoe-Chiba band: frames pair only where their normalised clip
    times i / (N - 1) and j / (M - 1) differ by at most ``window``. ``band``, if given, is
    one of fixed width: frames pair only where j lies within ``band`` frames of the diagonal
    i (M - 1) / (N - 1), so the cells searched grow linearly with the frames. Without either,
    the region the slope bound allows is searched whole. Time and memory grow with the cells
    searched (one byte each).
    """
    reference = _check_features(reference, "reference")
    other = _check_features(other, "other")
    if reference.shape[1] != other.shape[1]:
        raise PcaBlendError(
            f"cannot compare poses with {reference.shape[1]} and {other.shape[1]} features: "
            "the clips' channel counts differ"
        )
    slope = _check_slope(max_slope)
    if window is not None and not (isinstance(window, (int, float)) and window > 0.0):
        raise PcaBlendError(f"DTW window must be a positive fraction of the clip, got {window!r}")
    if band is not None:
        _check_band(band, "frames")
    if isinstance(smoothing, bool) or int(smoothing) != smoothing or smoothing < 0:
        raise PcaBlendError(f"DTW smoothing must be a whole number of frames >= 0, got {smoothing!r}")

    n, m = reference.shape[0], other.shape[0]
    if n == 1 and m == 1:
        return np.zeros(1)
    if min(n, m) == 1 or max(n, m) - 1 > slope * (min(n, m) - 1):
        raise PcaBlendError(
            f"cannot time-warp {m} frames onto {n} reference frames with a slope of at most "
            f"{slope}: the longer clip may be at most {slope} times the shorter "
            "(trim the longer clip)"
        )
    low, high = _allowed_columns(n, m, slope, window, band)
    cells = int(np.sum(np.maximum(high - low + 1, 0)))
    if cells > MAX_PATH_CELLS:
        raise PcaBlendError(
            f"DTW of {n} by {m} frames would search {cells} cells (over {MAX_PATH_CELLS}): "
            "give a band or a smaller window, or resample the clips to a lower frame rate"
        )
    corners = _best_path(reference, other, slope, low, high)
    positions = np.interp(np.arange(n, dtype=float), corners[:, 0], corners[:, 1])
    return _smooth_positions(positions, int(smoothing))


def warp_times(
    reference_times: np.ndarray,
    reference_features: np.ndarray,
    other_times: np.ndarray,
    other_features: np.ndarray,
    *,
    max_slope: float = 2.0,
    window: float | None = None,
    band: float | None = DEFAULT_BAND_SECONDS,
    max_rate: float | None = 120.0,
) -> np.ndarray:
    """(N,) time in seconds in the other clip matched by each reference frame.

    Clips may have different frame rates: both feature sequences are resampled (linearly, in
    seconds) to one common rate, the finer of the two clips' rates but at most ``max_rate``
    frames per second (None: no cap), the warp runs there (``dtw_path``), and its path is read
    back at the reference's own frame times. The slope bound then holds in seconds. The first
    frame maps to ``other_times[0]``, the last to ``other_times[-1]``.

    ``band`` (seconds, default DEFAULT_BAND_SECONDS; None: no band) keeps the path within
    that much of the other clip's time on the diagonal of the two timelines stretched onto
    each other, so the search grows linearly with the clips' length.

    The path is accurate to about half a step of the common rate, so the default cap is the
    CMU rate of 120 Hz (at 60 Hz a 120 fps clip would be off by a frame). With the band the
    search grows linearly with the clips' length (README, "Core at scale").
    """
    reference_times = _check_times(reference_times, reference_features, "reference")
    other_times = _check_times(other_times, other_features, "other")
    slope = _check_slope(max_slope)
    if band is not None:
        band = _check_band(band, "seconds")
    if max_rate is not None and not max_rate > 0.0:
        raise PcaBlendError(f"DTW rate cap must be positive frames per second, got {max_rate!r}")
    n, m = reference_times.size, other_times.size
    reference_span = reference_times[-1] - reference_times[0]
    other_span = other_times[-1] - other_times[0]
    if n == 1 and m == 1:
        return other_times.copy()
    if min(n, m) == 1 or max(reference_span, other_span) > slope * min(reference_span, other_span):
        raise PcaBlendError(
            f"cannot time-warp {m} frames ({other_span:.3f} s) onto {n} reference frames "
            f"({reference_span:.3f} s) with a slope of at most {slope}: the longer clip may "
            f"last at most {slope} times the shorter (trim the longer clip)"
        )
    # The common step: the finer clip's mean frame time, no finer than the cap allows.
    step = min(reference_span / (n - 1), other_span / (m - 1))
    if max_rate is not None:
        step = max(step, 1.0 / max_rate)
    reference_grid = _grid(reference_times, step)
    other_grid = _grid(other_times, step)
    # Grids are evenly spaced, so a fractional grid position is a time by one multiply-add.
    other_step = other_span / (other_grid.size - 1)
    positions = dtw_path(
        _resample_at(reference_times, reference_features, reference_grid),
        _resample_at(other_times, other_features, other_grid),
        max_slope=slope,
        window=window,
        band=None if band is None else band / other_step,
    )
    grid_times = other_times[0] + positions * other_step
    warped = np.interp(reference_times, reference_grid, grid_times)
    warped[0], warped[-1] = other_times[0], other_times[-1]
    return _keep_slope(warped, reference_times, slope)


def _keep_slope(warped: np.ndarray, reference_times: np.ndarray, slope: int) -> np.ndarray:
    """``warped`` with every step held to [1/s, s] times the reference step, ends kept.

    On the common grid the bound holds exactly, but the two grids' steps differ slightly
    (each spans its own clip), which can leave a step a fraction of a percent outside. Each
    step is shifted by c times its reference step and clipped to the bound, with the one c
    (found by bisection; the clipped sum rises with c) that keeps the total.
    """
    spans = np.diff(reference_times)
    steps = np.diff(warped)
    lowest, highest = spans / slope, spans * slope
    if np.all((steps >= lowest) & (steps <= highest)):
        return warped
    total = warped[-1] - warped[0]
    below, above = -2.0 * slope, 2.0 * slope  # every step clipped to its low or high bound
    for _ in range(100):
        middle = 0.5 * (below + above)
        if np.clip(steps + middle * spans, lowest, highest).sum() < total:
            below = middle
        else:
            above = middle
    steps = np.clip(steps + above * spans, lowest, highest)
    result = warped[0] + np.concatenate([[0.0], np.cumsum(steps)])
    result[-1] = warped[-1]
    return result


def _check_features(features: np.ndarray, role: str) -> np.ndarray:
    features = np.asarray(features, dtype=float)
    if features.ndim != 2 or features.shape[0] == 0:
        raise PcaBlendError(f"{role} features need shape (frames >= 1, features), got {features.shape}")
    if not np.all(np.isfinite(features)):
        raise PcaBlendError(f"{role} features hold NaN or inf values")
    return features


def _check_slope(max_slope: float) -> int:
    """The whole-number slope bound s = floor(max_slope) the step pattern can enforce."""
    if isinstance(max_slope, bool) or not isinstance(max_slope, (int, float)) or math.isnan(max_slope):
        raise PcaBlendError(f"DTW slope bound must be a number, got {max_slope!r}")
    if not 1.0 <= max_slope <= MAX_SLOPE_LIMIT:
        raise PcaBlendError(
            f"DTW slope bound must lie between 1 and {MAX_SLOPE_LIMIT}, got {max_slope!r}"
        )
    return int(math.floor(max_slope))


def _check_band(band: float, unit: str) -> float:
    if isinstance(band, bool) or not isinstance(band, (int, float)) or not math.isfinite(band) or band <= 0.0:
        raise PcaBlendError(f"DTW band must be a positive number of {unit}, got {band!r}")
    return float(band)


def _check_times(times: np.ndarray, features: np.ndarray, role: str) -> np.ndarray:
    times = np.asarray(times, dtype=float)
    features = _check_features(features, role)
    if times.ndim != 1 or times.size != features.shape[0]:
        raise PcaBlendError(
            f"{role} clip has {features.shape[0]} frames of features but frame times of shape {times.shape}"
        )
    if not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0.0):
        raise PcaBlendError(f"{role} frame times must be finite and strictly increasing")
    return times


def _grid(times: np.ndarray, step: float) -> np.ndarray:
    """Evenly spaced times from the first to the last of ``times``, about ``step`` apart."""
    count = max(2, int(round((times[-1] - times[0]) / step)) + 1)
    return np.linspace(times[0], times[-1], count)


def _resample_at(times: np.ndarray, values: np.ndarray, new_times: np.ndarray) -> np.ndarray:
    """Rows of ``values`` (at ``times``) linearly interpolated at ``new_times``."""
    values = np.asarray(values, dtype=float)
    right = np.clip(np.searchsorted(times, new_times, side="right"), 1, times.size - 1)
    left = right - 1
    weight = np.clip((new_times - times[left]) / (times[right] - times[left]), 0.0, 1.0)[:, None]
    return values[left] * (1.0 - weight) + values[right] * weight


def _allowed_columns(n: int, m: int, slope: int, window: float | None,
                     band: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per reference frame i, the first and last other frame j a slope-bounded path can reach,
    within the window (a fraction of the other clip) and the band (frames) if given.

    With steps of slope 1/s..s, (i, j) is reachable from (0, 0) exactly when j <= s i and
    i <= s j, and the end is reachable from it likewise. Both bounds rise with i.
    """
    i = np.arange(n)
    rest = n - 1 - i
    low = np.maximum(-(-i // slope), (m - 1) - slope * rest)
    high = np.minimum(slope * i, (m - 1) - (-(-rest // slope)))
    if window is not None:
        centre = i / (n - 1) * (m - 1)
        low = np.maximum(low, np.ceil(centre - window * (m - 1) - 1e-9).astype(int))
        high = np.minimum(high, np.floor(centre + window * (m - 1) + 1e-9).astype(int))
    if band is not None:
        centre = i / (n - 1) * (m - 1)
        low = np.maximum(low, np.ceil(centre - band - 1e-9).astype(int))
        high = np.minimum(high, np.floor(centre + band + 1e-9).astype(int))
    return low.astype(np.int64), high.astype(np.int64)


def _local_costs(reference: np.ndarray, other: np.ndarray, rows: slice, columns: slice) -> np.ndarray:
    """Euclidean distances between reference[rows] and other[columns], by one matrix product."""
    a, b = reference[rows], other[columns]
    squared = (a * a).sum(axis=1)[:, None] + (b * b).sum(axis=1)[None, :] - 2.0 * (a @ b.T)
    return np.sqrt(np.maximum(squared, 0.0))


def _best_path(
    reference: np.ndarray, other: np.ndarray, slope: int, low: np.ndarray, high: np.ndarray
) -> np.ndarray:
    """(L, 2) corners (i, j) of the cheapest path from (0, 0) to (N-1, M-1), first to last.

    Row by row: every step starts at least one reference frame back, so a row needs only the
    previous s rows of accumulated cost (kept in a ring) and the code of the winning step is
    the only thing stored per cell. Code 0 is the diagonal (1, 1), codes 1..s-1 the steps
    (1, k) for k = 2..s, codes s..2s-2 the steps (k, 1); on a tie the lowest code wins.

    A ring row holds only the columns its own and the next s rows can read, from
    ``low[i] - s`` on (both bounds rise with i), so a band of fixed width costs the same per
    row however long the clips are: time and memory grow linearly with the frames.
    """
    n, m = reference.shape[0], other.shape[0]
    ring = slope + 1
    rows = np.arange(n)
    origins = low - slope  # column of a ring row's first entry
    ahead = high[np.minimum(rows + slope, n - 1)]
    width = int(max(1, (ahead - origins).max() + 1))
    total = np.full((ring, width), np.inf)  # accumulated cost g(i, j) at [i % ring, j - origins[i]]
    local = np.full((ring, width), np.inf)  # local cost d(i, j), same layout
    offsets = np.concatenate([[0], np.cumsum(np.maximum(high - low + 1, 0))])
    codes = np.zeros(int(offsets[-1]), dtype=np.int8)
    candidates = np.empty((2 * slope - 1, width))
    along = np.empty(width)

    block_rows = max(1, min(n, _BLOCK_BYTES // (8 * (width + 2 * slope * 256)), 256))
    block: np.ndarray | None = None
    block_start = block_low = 0
    for i in range(n):
        if block is None or i >= block_start + block.shape[0]:
            block_start, block_end = i, min(n, i + block_rows)
            block_low = max(int(origins[i]), 0)
            block_high = min(int(origins[block_end - 1]) + width, m)
            block = _local_costs(reference, other, slice(i, block_end), slice(block_low, max(block_high, block_low)))
        row, origin = i % ring, int(origins[i])
        # This row's local costs over its ring columns, inf outside the other clip.
        first, stop = max(origin, 0), min(origin + width, m)
        local[row] = np.inf
        if first < stop:
            local[row, first - origin:stop - origin] = block[i - block_start, first - block_low:stop - block_low]
        total[row] = np.inf
        # This row's allowed columns, as ring indices. A row can be empty: at the steepest
        # slope the path steps over some rows, and only its corners are cells.
        a, b = slope, slope + max(int(high[i] - low[i]) + 1, 0)
        if i == 0:
            total[row, a:b] = local[row, a:b]  # only (0, 0) is allowed in row 0
            continue
        count = b - a
        shift = origin - int(origins[i - 1])  # row i - 1 holds a column this many entries on
        previous = total[(i - 1) % ring]
        best = candidates[:, :count]
        np.add(previous[a - 1 + shift:b - 1 + shift], 2.0 * local[row, a:b], out=best[0])
        along[:count] = 0.0  # d at the further cells of the step, summed
        for k in range(2, slope + 1):  # (1, k): from (i - 1, j - k)
            along[:count] += local[row, a - k + 2:b - k + 2]
            np.add(previous[a - k + shift:b - k + shift] + 2.0 * local[row, a - k + 1:b - k + 1], along[:count],
                   out=best[k - 1])
        along[:count] = 0.0
        for k in range(2, slope + 1):  # (k, 1): from (i - k, j - 1)
            if k > i:
                best[slope - 2 + k] = np.inf
                continue
            # Row r holds column j at index j - origins[r]: this row's index plus shifts[r].
            far, near, start = (int(origins[i] - origins[r]) for r in (i - k + 2, i - k + 1, i - k))
            along[:count] += local[(i - k + 2) % ring, a + far:b + far]
            np.add(total[(i - k) % ring, a - 1 + start:b - 1 + start]
                   + 2.0 * local[(i - k + 1) % ring, a + near:b + near], along[:count], out=best[slope - 2 + k])
        code = np.argmin(best, axis=0)
        total[row, a:b] = best[code, np.arange(count)]
        codes[offsets[i]:offsets[i + 1]] = code

    if not np.isfinite(total[(n - 1) % ring, m - 1 - int(origins[n - 1])]):
        raise PcaBlendError(
            f"no slope-bounded DTW path joins {n} reference frames to {m} other frames "
            "inside the window or band: widen the window or the band"
        )
    corners = [(n - 1, m - 1)]
    i, j = n - 1, m - 1
    while i > 0:
        code = int(codes[offsets[i] + j - low[i]])
        if code < slope:
            i, j = i - 1, j - (code + 1)
        else:
            i, j = i - (code - slope + 2), j - 1
        corners.append((i, j))
    return np.array(corners[::-1], dtype=float)


def _smooth_positions(positions: np.ndarray, radius: int) -> np.ndarray:
    """Moving average of ``radius`` samples either side, the sequence mirrored through its ends.

    Mirroring through the end points (p[-k] = 2 p[0] - p[k]) keeps both ends exactly and makes
    every smoothed step an average of original steps, so monotonicity and the slope bound
    survive; a straight line stays straight.
    """
    radius = min(radius, positions.size - 1)
    if radius == 0:
        return positions.copy()
    head = 2.0 * positions[0] - positions[radius:0:-1]
    tail = 2.0 * positions[-1] - positions[-2 : -radius - 2 : -1]
    extended = np.concatenate([head, positions, tail])
    sums = np.cumsum(np.concatenate([[0.0], extended]))
    width = 2 * radius + 1
    smoothed = (sums[width:] - sums[:-width]) / width
    smoothed[0], smoothed[-1] = positions[0], positions[-1]  # exact despite rounding
    return smoothed


def rotation_features(rotations: np.ndarray, angles: np.ndarray | None = None) -> np.ndarray:
    """(F, 9 J + 2 K1) features of poses: the entries of (F, J, 3, 3) joint rotations, then
    cos and sin of (F, K1) lone angle channels.

    The Euclidean distance of two rotations' entries is the chordal distance
    ``2 sqrt(2) |sin(angle / 2)|``: it depends on the rotation only, not on the Euler angles
    that describe it, so gimbal lock and whole turns change nothing.
    """
    rotations = np.asarray(rotations, dtype=float)
    parts = [rotations.reshape(rotations.shape[0], -1)]
    if angles is not None and np.size(angles):
        parts.append(pose_features(np.asarray(angles, dtype=float)))
    return np.concatenate(parts, axis=1)
