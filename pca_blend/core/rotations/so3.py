"""Rotations as 3x3 matrices: the exponential and logarithm, means, interpolation, angles.

A rotation vector ``v`` (axis times angle, radians) and a rotation matrix ``R`` are tied by
``R = exp(v)`` and ``v = log(R)``, with ``|log(R)| <= pi``. Every function is vectorised over
any leading batch shape and works on column vectors (``R @ x``).
"""

from __future__ import annotations

import numpy as np

from .blocks import blocks, leading_blocks
from ..errors import PcaBlendError

# Below this angle (radians) the series of sin(x)/x and (1 - cos x)/x^2 are used instead
# of the ratios themselves, which lose precision there.
_SMALL_ANGLE = 1e-4
# Above this cosine of the angle is near a half turn, where the skew part of R vanishes and
# the axis comes from the symmetric part instead.
_NEAR_HALF_TURN = -0.99
KARCHER_TOLERANCE = 1e-12  # METHOD.md: iterate until the step is below 1e-12 rad
KARCHER_MAX_ITERATIONS = 200
# Values (9 a rotation) per block of the Karcher mean's frames, whose logs are summed a
# block at a time (the grouping of that sum fixes the mean's last bits).
_BLOCK_VALUES = 1 << 19


def hat(vectors: np.ndarray) -> np.ndarray:
    """(..., 3, 3) skew-symmetric matrices with ``hat(v) @ x == cross(v, x)``."""
    vectors = np.asarray(vectors, dtype=float)
    x, y, z = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    zero = np.zeros_like(x)
    return np.stack([np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1), np.stack([-y, x, zero], -1)], -2)


def exp(rotation_vectors: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations of (..., 3) rotation vectors (Rodrigues' formula).

    ``I + a K + b K^2`` with K = hat(v), a = sin(x)/x, b = (1 - cos x)/x^2, written entry by
    entry through K^2 = v v^T - x^2 I (no batch of 3 x 3 products), a block of frames at a
    time (`rotations.blocks`)."""
    vectors = np.asarray(rotation_vectors, dtype=float)
    if vectors.shape[-1:] != (3,):
        raise PcaBlendError(f"rotation vectors need 3 values in the last axis, got shape {vectors.shape}")
    result = np.empty(vectors.shape[:-1] + (3, 3))
    for part in leading_blocks(vectors.shape[:-1]):
        _exp_into(vectors[part], result[part])
    return result


def _exp_into(vectors: np.ndarray, result: np.ndarray) -> None:
    """`exp` of one block, written into ``result``."""
    x, y, z = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    squared = x * x + y * y + z * z
    angle = np.sqrt(squared)
    small = angle < _SMALL_ANGLE
    if small.any():
        safe = np.where(small, 1.0, angle)
        # sin(x)/x and (1 - cos x)/x^2, by their series where x is small.
        a = np.where(small, 1.0 - squared / 6.0 + squared * squared / 120.0, np.sin(safe) / safe)
        b = np.where(small, 0.5 - squared / 24.0 + squared * squared / 720.0, (1.0 - np.cos(safe)) / (safe * safe))
    else:  # the same values without the series (most blocks)
        a = np.sin(angle) / angle
        b = (1.0 - np.cos(angle)) / (angle * angle)
    diagonal = 1.0 - b * squared
    bx, by, bz = b * x, b * y, b * z
    ax, ay, az = a * x, a * y, a * z
    result[..., 0, 0] = diagonal + bx * x
    result[..., 1, 1] = diagonal + by * y
    result[..., 2, 2] = diagonal + bz * z
    xy, xz, yz = bx * y, bx * z, by * z
    result[..., 0, 1] = xy - az
    result[..., 1, 0] = xy + az
    result[..., 0, 2] = xz + ay
    result[..., 2, 0] = xz - ay
    result[..., 1, 2] = yz - ax
    result[..., 2, 1] = yz + ax


def _sin_cos_axis(rotations: np.ndarray):
    """The skew part's three components (sin(angle) times the axis), sin(angle) and cos(angle)."""
    x = 0.5 * (rotations[..., 2, 1] - rotations[..., 1, 2])
    y = 0.5 * (rotations[..., 0, 2] - rotations[..., 2, 0])
    z = 0.5 * (rotations[..., 1, 0] - rotations[..., 0, 1])
    sin = np.sqrt(x * x + y * y + z * z)
    trace = rotations[..., 0, 0] + rotations[..., 1, 1] + rotations[..., 2, 2]
    cos = np.minimum(np.maximum((trace - 1.0) / 2.0, -1.0), 1.0)  # np.clip's values, without its wrapper
    return (x, y, z), sin, cos


def log(rotations: np.ndarray) -> np.ndarray:
    """(..., 3) rotation vectors of (..., 3, 3) rotations, angle in [0, pi].

    The angle is atan2 of the sine (from the skew part) and the cosine (from the trace), so it
    keeps full precision near 0 and near pi; near a half turn the axis is read from the
    symmetric part ``(R + R^T) / 2 - cos(angle) I = (1 - cos(angle)) a a^T``.
    """
    rotations = np.asarray(rotations, dtype=float)
    if rotations.shape[-2:] != (3, 3):
        raise PcaBlendError(f"rotations need shape (..., 3, 3), got {rotations.shape}")
    vectors = np.empty(rotations.shape[:-1])
    for part in leading_blocks(rotations.shape[:-2]):
        _log_into(rotations[part], vectors[part])
    return vectors


def log_relative(reference: np.ndarray, rotations: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """(..., 3) ``log(reference^T rotations)``: (..., 3, 3) rotations relative to a (3, 3) or
    (..., 3, 3) reference broadcast over their leading frames, a block at a time (the
    relative rotations are never held whole); written into ``out`` (a view of the caller's
    rows, say) when given."""
    inverse = np.swapaxes(np.asarray(reference, dtype=float), -1, -2)
    rotations = np.asarray(rotations, dtype=float)
    batch = rotations.shape[:-2]
    if out is not None and out.shape != rotations.shape[:-1]:
        raise PcaBlendError(f"log_relative: out of shape {out.shape} does not fit rotations {rotations.shape}")
    vectors = np.empty(rotations.shape[:-1]) if out is None else out
    tiled = _per_block(inverse, batch)
    if tiled is None:
        for part in leading_blocks(batch):
            _log_into(inverse @ rotations[part], vectors[part])
        return vectors
    # Joint by joint, one product of the joint's inverse with all the block's rotations side by
    # side, (3, 3) @ (3, 3 b): one BLAS call a joint instead of one a rotation (the same bits).
    joints = int(np.prod(batch[1:]))
    inverse = tiled[0].reshape(joints, 3, 3)
    columns = np.empty((joints, 3, 3, tiled.shape[0]))
    relative = np.empty((joints, 3, 3 * tiled.shape[0]))
    for part in leading_blocks(batch):
        count = part.stop - part.start
        side_by_side = columns[..., :count]
        side_by_side[...] = rotations[part].reshape(count, joints, 3, 3).transpose(1, 2, 3, 0)
        products = relative[..., :3 * count]
        np.matmul(inverse, side_by_side.reshape(joints, 3, 3 * count), out=products)
        _log_into(products.reshape(joints, 3, 3, count).transpose(3, 0, 1, 2),
                  vectors[part].reshape(count, joints, 3))
    return vectors


def exp_from(reference: np.ndarray, rotation_vectors: np.ndarray) -> np.ndarray:
    """(..., 3, 3) ``reference exp(v)`` of (..., 3) rotation vectors, the (3, 3) or (..., 3, 3)
    reference broadcast over their leading frames, a block at a time (the inverse of
    `log_relative`)."""
    reference = np.asarray(reference, dtype=float)
    vectors = np.asarray(rotation_vectors, dtype=float)
    if vectors.shape[-1:] != (3,):
        raise PcaBlendError(f"rotation vectors need 3 values in the last axis, got shape {vectors.shape}")
    batch = vectors.shape[:-1]
    result = np.empty(batch + (3, 3))
    tiled = _per_block(reference, batch)
    if tiled is None:
        for part in leading_blocks(batch):
            _exp_into(vectors[part], result[part])
            np.matmul(reference, result[part], out=result[part])
        return result
    # As in `log_relative`: joint by joint, the reference times all of a block's turns side by
    # side, (3, 3) @ (3, 3 b), one BLAS call a joint instead of one a rotation (the same bits);
    # the turns are written in that layout by the exp itself.
    joints = int(np.prod(batch[1:]))
    references = tiled[0].reshape(joints, 3, 3)
    for part in leading_blocks(batch):
        count = part.stop - part.start
        turns = np.empty((joints, 3, 3, count))
        _exp_into(vectors[part].reshape(count, joints, 3), turns.transpose(3, 0, 1, 2))
        products = np.matmul(references, turns.reshape(joints, 3, 3 * count))
        result[part] = products.reshape(joints, 3, 3, count).transpose(3, 0, 1, 2).reshape(result[part].shape)
    return result


def _per_block(reference: np.ndarray, batch: tuple[int, ...]) -> np.ndarray | None:
    """A (3, 3) or (..., 3, 3) reference that repeats along the first axis of ``batch`` (the
    frames), repeated over one block of it (`leading_blocks`) and contiguous, so that its
    products with a block need no broadcasting; None where the reference has a frame axis
    of its own (or the batch none)."""
    if not batch or reference.ndim - 2 >= len(batch):
        return None
    first = next(iter(leading_blocks(batch)), slice(0, 0))
    return np.ascontiguousarray(np.broadcast_to(reference, (first.stop - first.start,) + batch[1:] + (3, 3)))


def _log_into(rotations: np.ndarray, vectors: np.ndarray) -> None:
    """`log` of one block, written into ``vectors``."""
    (x, y, z), sin, cos = _sin_cos_axis(rotations)
    angle = np.arctan2(sin, cos)
    small = angle < _SMALL_ANGLE
    degenerate = small | (sin == 0.0)
    if degenerate.any():
        safe_sin = np.where(degenerate, 1.0, sin)
        # angle / sin(angle), by its series where the angle is small.
        ratio = np.where(small, 1.0 + angle * angle / 6.0, angle / safe_sin)
    else:  # the same values without the series (most blocks)
        ratio = angle / sin
    vectors[..., 0] = x * ratio
    vectors[..., 1] = y * ratio
    vectors[..., 2] = z * ratio
    near_half_turn = cos < _NEAR_HALF_TURN
    if np.any(near_half_turn):
        chosen = rotations[near_half_turn]
        chosen_cos = cos[near_half_turn]
        skew = np.stack([x[near_half_turn], y[near_half_turn], z[near_half_turn]], axis=-1)
        symmetric = 0.5 * (chosen + np.swapaxes(chosen, -1, -2)) - chosen_cos[:, None, None] * np.eye(3)
        # The column with the largest diagonal entry is the best-conditioned multiple of the axis.
        best = np.argmax(np.diagonal(symmetric, axis1=-2, axis2=-1), axis=-1)
        axis = symmetric[np.arange(len(best)), :, best]
        axis /= np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-300)
        # The axis' sign is the skew part's where it has one (exactly at pi both signs are right).
        sign = np.where(np.sum(axis * skew, axis=-1) < 0.0, -1.0, 1.0)
        vectors[near_half_turn] = axis * (sign * angle[near_half_turn])[:, None]


def geodesic_angle(rotations_a: np.ndarray, rotations_b: np.ndarray) -> np.ndarray:
    """(...) angle in radians, in [0, pi], of the rotation taking ``rotations_a`` to ``rotations_b``."""
    rotations_a = np.asarray(rotations_a, dtype=float)
    rotations_b = np.asarray(rotations_b, dtype=float)
    shape = np.broadcast_shapes(rotations_a.shape[:-2], rotations_b.shape[:-2])
    rotations_a = np.broadcast_to(rotations_a, shape + rotations_a.shape[-2:])
    rotations_b = np.broadcast_to(rotations_b, shape + rotations_b.shape[-2:])
    angles = np.empty(shape)
    relative = np.empty((next(iter(leading_blocks(shape)), slice(0, 0)).stop,) + shape[1:] + (3, 3)) if shape \
        else np.empty((3, 3))
    for part in leading_blocks(shape):
        buffer = relative[:part.stop - part.start] if shape else relative
        np.matmul(np.swapaxes(rotations_a[part], -1, -2), rotations_b[part], out=buffer)
        _, sin, cos = _sin_cos_axis(buffer)
        angles[part] = np.arctan2(sin, cos)  # |log(relative)|, without the axis
    return angles


def nearest_rotation(matrices: np.ndarray) -> np.ndarray:
    """(..., 3, 3) the rotation nearest each matrix (Frobenius norm): its polar factor with
    determinant +1."""
    u, _, vt = np.linalg.svd(np.asarray(matrices, dtype=float))
    sign = np.where(np.linalg.det(u @ vt) < 0.0, -1.0, 1.0)
    u[..., :, -1] *= sign[..., None]
    return u @ vt


def chordal_mean(rotations: np.ndarray) -> np.ndarray:
    """(..., 3, 3) the rotation nearest the sum of (N, ..., 3, 3) rotations over axis 0."""
    rotations = np.asarray(rotations, dtype=float)
    if rotations.ndim < 3 or rotations.shape[0] == 0:
        raise PcaBlendError(f"a mean needs rotations of shape (N >= 1, ..., 3, 3), got {rotations.shape}")
    return nearest_rotation(rotations.sum(axis=0))


def karcher_mean(rotations: np.ndarray, *, tolerance: float = KARCHER_TOLERANCE,
                 max_iterations: int = KARCHER_MAX_ITERATIONS) -> np.ndarray:
    """(..., 3, 3) the intrinsic (Karcher) mean of (N, ..., 3, 3) rotations over axis 0 (or of
    a list of such arrays, as if concatenated: two clips need no joint copy).

    Starts from the chordal mean and repeats ``M <- M exp(mean log(M^T R))`` until every step
    is below ``tolerance`` radians (METHOD.md, "Rotation spaces"). Rounding can keep a step a
    few units of 1e-16 above zero, never above the tolerance, for data that has a mean; the
    loop ends after ``max_iterations`` in any case (rotations spread over half turns from
    every candidate have no unique mean, and any of them serves as a reference).
    """
    parts = [np.asarray(part, dtype=float) for part in rotations] if isinstance(rotations, (list, tuple)) \
        else [np.asarray(rotations, dtype=float)]
    count = sum(part.shape[0] for part in parts)
    if not parts or parts[0].ndim < 3 or count == 0:
        raise PcaBlendError(f"a mean needs rotations of shape (N >= 1, ..., 3, 3), got {[p.shape for p in parts]}")
    mean = nearest_rotation(sum(part.sum(axis=0) for part in parts))  # the chordal mean
    # Frames a block at a time: the relative rotations of a long clip are never held whole.
    block = max(1, _BLOCK_VALUES // max(1, parts[0][0].size))
    for _ in range(max_iterations):
        step = sum(log_relative(mean, part[start:start + block]).sum(axis=0)
                   for part in parts for start in range(0, part.shape[0], block)) / count
        mean = nearest_rotation(mean @ exp(step))  # re-orthonormalised: rounding must not pile up
        if float(np.max(np.linalg.norm(step, axis=-1), initial=0.0)) < tolerance:
            break
    return mean


def slerp(start: np.ndarray, end: np.ndarray, weight: np.ndarray | float) -> np.ndarray:
    """(..., 3, 3) rotations a fraction ``weight`` of the way from ``start`` to ``end`` along
    the shortest arc: ``start exp(weight log(start^T end))``."""
    start = np.asarray(start, dtype=float)
    weight = np.asarray(weight, dtype=float)
    step = log(np.swapaxes(start, -1, -2) @ np.asarray(end, dtype=float))
    return start @ exp(step * weight[..., None])


def sample_rotations(rotations: np.ndarray, positions: np.ndarray, *, cyclic: bool = False) -> np.ndarray:
    """(N, ..., 3, 3) rotations of (F, ..., 3, 3) at fractional frame positions, by slerp.

    Positions are clamped to [0, F - 1]; with ``cyclic`` they are taken modulo F instead and
    the last frame runs into the first.
    """
    rotations = np.asarray(rotations, dtype=float)
    frame_count = rotations.shape[0]
    positions = np.asarray(positions, dtype=float)
    if cyclic:
        positions = np.mod(positions, frame_count)
        low = np.minimum(np.floor(positions).astype(int), frame_count - 1)
        high = (low + 1) % frame_count
    else:
        positions = np.clip(positions, 0.0, frame_count - 1)
        low = np.floor(positions).astype(int)
        high = np.minimum(low + 1, frame_count - 1)
    weight = (positions - low).reshape((-1,) + (1,) * (rotations.ndim - 2))
    result = np.empty((positions.shape[0],) + rotations.shape[1:])
    # slerp a block at a time into buffers of one block: no clip-long temporaries.
    step = next(iter(blocks(positions.shape[0], rotations[0].size // 9)), slice(0, 0)).stop
    start, end, relative = (np.empty((step,) + rotations.shape[1:]) for _ in range(3))
    turn = np.empty((step,) + rotations.shape[1:-1])
    for part in blocks(positions.shape[0], rotations[0].size // 9):
        count = part.stop - part.start
        np.take(rotations, low[part], axis=0, out=start[:count], mode="clip")  # in range: no check needed
        np.take(rotations, high[part], axis=0, out=end[:count], mode="clip")
        np.matmul(np.swapaxes(start[:count], -1, -2), end[:count], out=relative[:count])
        _log_into(relative[:count], turn[:count])  # slerp: start exp(weight log(start^T end))
        turn[:count] *= weight[part]
        _exp_into(turn[:count], relative[:count])
        np.matmul(start[:count], relative[:count], out=result[part])
    return result


def to_quaternions(rotations: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (w, x, y, z), w >= 0, of (..., 3, 3) rotations."""
    return _vector_quaternions(log(rotations))


def _vector_quaternions(vectors: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (w, x, y, z) of (..., 3) rotation vectors of angle <= pi."""
    angle = np.linalg.norm(vectors, axis=-1)
    axis = vectors / np.maximum(angle, 1e-300)[..., None]
    return np.concatenate([np.cos(angle / 2.0)[..., None], axis * np.sin(angle / 2.0)[..., None]], axis=-1)


def twist_angle(rotations: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """(...) the angle in (-pi, pi] that (..., 3, 3) rotations turn about a unit ``axis`` (3,)
    or (..., 3): the twist of their swing-twist split, ``2 atan2(q_xyz . axis, q_w)``."""
    return vector_twist_angle(log(rotations), axis)


def vector_twist_angle(rotation_vectors: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """(...) `twist_angle` of the rotations ``exp(v)`` of (..., 3) rotation vectors ``v`` of angle
    at most pi (those `log` gives), from the vectors themselves (for a caller that has them)."""
    quaternions = _vector_quaternions(np.asarray(rotation_vectors, dtype=float))
    along = np.sum(quaternions[..., 1:] * np.asarray(axis, dtype=float), axis=-1)
    twist = 2.0 * np.arctan2(along, quaternions[..., 0])
    return np.where(twist > np.pi, twist - 2.0 * np.pi, twist)


def quaternions_to_rotations(quaternions: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations of (..., 4) quaternions (w, x, y, z), normalised first as Blender
    does; a zero quaternion gives the identity."""
    quaternions = np.asarray(quaternions, dtype=float)
    if quaternions.shape[-1:] != (4,):
        raise PcaBlendError(f"quaternions need 4 values (w, x, y, z) in the last axis, got shape {quaternions.shape}")
    norm = np.linalg.norm(quaternions, axis=-1, keepdims=True)
    unit = np.where(norm > 0.0, quaternions / np.where(norm > 0.0, norm, 1.0), np.array([1.0, 0.0, 0.0, 0.0]))
    w, x, y, z = unit[..., 0], unit[..., 1], unit[..., 2], unit[..., 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def continuous_quaternions(quaternions: np.ndarray) -> np.ndarray:
    """(F, ..., 4) quaternions with signs flipped along time (axis 0) so that each lies in the
    half of the sphere nearest the one before (q and -q are the same rotation); the first is kept."""
    quaternions = np.array(quaternions, dtype=float)
    if quaternions.shape[0] < 2:
        return quaternions
    flips = np.sum(quaternions[1:] * quaternions[:-1], axis=-1) < 0.0
    signs = np.concatenate([np.ones_like(flips[:1], dtype=float),
                            np.where(np.cumsum(flips, axis=0) % 2 == 1, -1.0, 1.0)], axis=0)
    return quaternions * signs[..., None]


def axis_angles_to_rotations(values: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations of (..., 4) axis-angle values (angle, x, y, z) as Blender keeps
    them; the axis is normalised, and a zero axis gives the identity."""
    values = np.asarray(values, dtype=float)
    if values.shape[-1:] != (4,):
        raise PcaBlendError(f"axis-angle values need 4 numbers (angle, x, y, z), got shape {values.shape}")
    axis = values[..., 1:]
    norm = np.linalg.norm(axis, axis=-1, keepdims=True)
    unit = np.where(norm > 0.0, axis / np.where(norm > 0.0, norm, 1.0), 0.0)
    return exp(unit * values[..., :1])


def rotations_to_axis_angles(rotations: np.ndarray) -> np.ndarray:
    """(F, ..., 4) axis-angle values (angle, x, y, z) of (F, ..., 3, 3) rotations, continuous
    along time: the axis keeps the side of the one before (the angle turning negative
    instead), and a rotation of no angle keeps the axis before it ((0, 1, 0) at the start,
    Blender's default)."""
    vectors = log(np.asarray(rotations, dtype=float))
    angle = np.linalg.norm(vectors, axis=-1)
    axis = vectors / np.maximum(angle, 1e-300)[..., None]
    values = np.empty(vectors.shape[:-1] + (4,))
    previous = np.broadcast_to(np.array([0.0, 1.0, 0.0]), vectors.shape[1:]).copy()
    for frame in range(vectors.shape[0]):  # sequential: each frame's axis depends on the last
        turned = angle[frame] > 0.0
        current = np.where(turned[..., None], axis[frame], previous)
        flip = np.sum(current * previous, axis=-1) < 0.0
        sign = np.where(flip, -1.0, 1.0)
        values[frame, ..., 0] = sign * angle[frame]
        values[frame, ..., 1:] = current * sign[..., None]
        previous = values[frame, ..., 1:]
    return values
