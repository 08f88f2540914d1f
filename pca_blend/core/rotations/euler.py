"""Euler angles as BVH files and Blender use them, and keeping angle channels continuous.

Convention. A BVH joint whose rotation channels are listed in file order, e.g.
``Zrotation Xrotation Yrotation`` ("ZXY", angles a0, a1, a2), has the local rotation
``R = Rz(a0) @ Rx(a1) @ Ry(a2)`` acting on column vectors. Blender names the order in which
the rotations are *applied*, which is the file order reversed: that joint is Blender's Euler
mode ``'YXZ'``, and a Blender mode ``'XYZ'`` means ``R = Rz @ Ry @ Rx``.

All functions are vectorised over any leading batch shape; angles are in radians.
"""

from __future__ import annotations

import numpy as np

from .blocks import blocks, leading_blocks
from ..errors import PcaBlendError

TAU = 2.0 * np.pi
AXES = "XYZ"
# Below this cos(middle angle) the first and last axes line up (gimbal lock) and only their
# combination is defined; the last angle is then set to 0.
GIMBAL_EPSILON = 1e-12


def _axis_indices(order: str) -> tuple[int, int, int]:
    """Axis indices (0..2) of a Tait-Bryan order such as 'ZXY'; PcaBlendError otherwise."""
    if not isinstance(order, str) or sorted(order.upper()) != list(AXES):
        raise PcaBlendError(
            f"rotation order {order!r} is not a permutation of 'XYZ' (e.g. 'ZXY')"
        )
    i, j, k = (AXES.index(axis) for axis in order.upper())
    return i, j, k


def check_order(order: str) -> str:
    """``order`` in upper case if it is a permutation of 'XYZ'; PcaBlendError otherwise."""
    _axis_indices(order)
    return order.upper()


def _parity(i: int, j: int, k: int) -> float:
    """+1 for the cyclic orders XYZ, YZX, ZXY; -1 for the others."""
    return 1.0 if (j - i) % 3 == 1 else -1.0


def axis_rotation(angles: np.ndarray, axis: str) -> np.ndarray:
    """(..., 3, 3) rotations by ``angles`` (radians) about one axis 'X', 'Y' or 'Z'."""
    angles = np.asarray(angles, dtype=float)
    if axis.upper() not in AXES or len(axis) != 1:
        raise PcaBlendError(f"rotation axis {axis!r} is not one of 'X', 'Y', 'Z'")
    a = AXES.index(axis.upper())
    b, c = (a + 1) % 3, (a + 2) % 3
    cos, sin = np.cos(angles), np.sin(angles)
    matrices = np.zeros(angles.shape + (3, 3))
    matrices[..., a, a] = 1.0
    matrices[..., b, b] = cos
    matrices[..., c, c] = cos
    matrices[..., b, c] = -sin
    matrices[..., c, b] = sin
    return matrices


def euler_to_matrix(angles: np.ndarray, order: str) -> np.ndarray:
    """(..., 3, 3) rotations from (..., 3) Euler angles; ``angles[..., i]`` is about ``order[i]``.

    ``R = R_order[0](a0) @ R_order[1](a1) @ R_order[2](a2)`` (BVH file order).
    """
    angles = np.asarray(angles, dtype=float)
    i, j, k = _axis_indices(order)
    if angles.shape[-1:] != (3,):
        raise PcaBlendError(f"Euler angles need 3 values in the last axis, got shape {angles.shape}")
    matrices = np.empty(angles.shape[:-1] + (3, 3))
    for part in leading_blocks(angles.shape[:-1]):
        _euler_to_matrix_into(angles[part], (i, j, k), matrices[part])
    return matrices


def _euler_to_matrix_into(angles: np.ndarray, axes: tuple[int, int, int], matrices: np.ndarray) -> None:
    """`euler_to_matrix` of one block, written into ``matrices``."""
    # Relabelling the axes (i, j, k) as (x, y, z) turns the product into Rx Ry Rz, whose
    # entries are written out below (far quicker than stacked 3x3 products). An odd
    # relabelling is a mirror, which turns every rotation the other way: hence the sign.
    sign = _parity(*axes)
    cos = np.cos(angles)
    sin = sign * np.sin(angles)
    ca, cb, cc = cos[..., 0], cos[..., 1], cos[..., 2]
    sa, sb, sc = sin[..., 0], sin[..., 1], sin[..., 2]
    product = (
        (cb * cc, -cb * sc, sb),
        (ca * sc + sa * sb * cc, ca * cc - sa * sb * sc, -sa * cb),
        (sa * sc - ca * sb * cc, sa * cc + ca * sb * sc, ca * cb),
    )
    # entry (m, n) of the xyz product is entry (axes[m], axes[n]) of R
    for m in range(3):
        for n in range(3):
            matrices[..., axes[m], axes[n]] = product[m][n]


def matrix_to_euler(matrices: np.ndarray, order: str) -> np.ndarray:
    """(..., 3) Euler angles in file order from (..., 3, 3) rotations: the principal solution.

    The middle angle lies in [-pi/2, pi/2], the others in (-pi, pi]. At gimbal lock (cos of
    the middle angle below GIMBAL_EPSILON) the last angle is set to 0.
    """
    matrices = np.asarray(matrices, dtype=float)
    if matrices.shape[-2:] != (3, 3):
        raise PcaBlendError(f"rotation matrices need shape (..., 3, 3), got {matrices.shape}")
    axes = _axis_indices(order)
    angles = np.empty(matrices.shape[:-1])
    for part in leading_blocks(matrices.shape[:-2]):
        _matrix_to_euler_into(matrices[part], axes, angles[part])
    return angles


def _matrix_to_euler_into(matrices: np.ndarray, axes: tuple[int, int, int], angles: np.ndarray) -> None:
    """`matrix_to_euler` of one block, written into ``angles``."""
    i, j, k = axes
    s = _parity(i, j, k)
    # For R = Ri(a) Rj(b) Rk(c):  R[i,k] = s sin b,  R[j,k] = -s sin a cos b,
    # R[k,k] = cos a cos b,  R[i,j] = -s cos b sin c,  R[i,i] = cos b cos c.
    cos_middle = np.hypot(matrices[..., i, i], matrices[..., i, j])
    angles[..., 1] = np.arctan2(s * matrices[..., i, k], cos_middle)
    first = np.arctan2(-s * matrices[..., j, k], matrices[..., k, k])
    last = np.arctan2(-s * matrices[..., i, j], matrices[..., i, i])
    # Gimbal lock: with c = 0, R[:, j] = Ri(a) e_j, so R[k,j] = s sin a and R[j,j] = cos a.
    locked = cos_middle < GIMBAL_EPSILON
    if np.any(locked):
        first = np.where(locked, np.arctan2(s * matrices[..., k, j], matrices[..., j, j]), first)
        last = np.where(locked, 0.0, last)
    angles[..., 0] = first
    angles[..., 2] = last


def blender_mode_to_file_order(mode: str) -> str:
    """The BVH channel order of a Blender Euler mode: 'YXZ' -> 'ZXY' (the reverse)."""
    _axis_indices(mode)
    return mode.upper()[::-1]


def _file_to_axis_permutation(order: str) -> np.ndarray:
    """Indices that pick, for file positions 0..2, the axis value: values_xyz[..., perm]."""
    return np.array([AXES.index(axis) for axis in order.upper()])


def euler_from_blender(values_xyz: np.ndarray, mode: str) -> np.ndarray:
    """(..., 3, 3) rotations from Blender ``rotation_euler`` values (indexed x, y, z).

    Same as ``mathutils.Euler(values_xyz, mode).to_matrix()``.
    """
    values_xyz = np.asarray(values_xyz, dtype=float)
    order = blender_mode_to_file_order(mode)
    return euler_to_matrix(values_xyz[..., _file_to_axis_permutation(order)], order)


def blender_values(angles: np.ndarray, mode: str) -> np.ndarray:
    """(..., 3) Blender ``rotation_euler`` values (indexed x, y, z) of (..., 3) Euler angles in
    file order for the Blender Euler ``mode`` (the inverse of the indexing in
    `euler_from_blender`)."""
    angles = np.asarray(angles, dtype=float)
    order = blender_mode_to_file_order(mode)
    values_xyz = np.empty_like(angles)
    values_xyz[..., _file_to_axis_permutation(order)] = angles
    return values_xyz


def unwrap(values: np.ndarray, axis: int = 0) -> np.ndarray:
    """Angles (radians) with the 2*pi jumps along ``axis`` (time) removed; first frame kept.

    Each value moves onto the branch nearest the one before it, as ``np.unwrap`` does (which
    is several times slower on the large arrays of a bake). A block of frames at a time, the
    whole turns carried from one block to the next (sums of whole numbers: exact).
    """
    values = np.asarray(values, dtype=float)
    if axis % max(values.ndim, 1) != 0:
        return np.ascontiguousarray(np.moveaxis(unwrap(np.moveaxis(values, axis, 0)), 0, axis))
    if values.shape[0] < 2:
        return values.copy()
    result = np.empty(values.shape)
    result[0] = values[0]
    shift = np.zeros(values.shape[1:])
    for part in blocks(values.shape[0] - 1, int(np.prod(values.shape[1:]))):
        after = slice(part.start + 1, part.stop + 1)
        turns = np.round((values[after] - values[part]) / TAU)
        turns[0] += shift
        np.cumsum(turns, axis=0, out=turns)
        shift = turns[-1]
        result[after] = values[after] - TAU * turns
    return result


def align_branch(reference: np.ndarray, other: np.ndarray) -> np.ndarray:
    """``other`` (F_o, K) shifted per channel by the multiple of 2*pi nearest to
    mean(reference) - mean(other), so that +179 deg and -179 deg count as 2 deg apart."""
    reference = np.asarray(reference, dtype=float)
    other = np.asarray(other, dtype=float)
    if reference.shape[1:] != other.shape[1:]:
        raise PcaBlendError(
            f"cannot align angle channels of shapes {reference.shape} and {other.shape}: "
            "the channel counts differ"
        )
    mean = other.mean(axis=0)
    return other + (nearest_branch(mean, reference.mean(axis=0)) - mean)


def nearest_branch(values: np.ndarray, target: np.ndarray) -> np.ndarray:
    """``values`` shifted by the multiple of 2*pi (element-wise) that brings it nearest ``target``."""
    values = np.asarray(values, dtype=float)
    return values + TAU * np.round((np.asarray(target, dtype=float) - values) / TAU)


def wrap(values: np.ndarray) -> np.ndarray:
    """Angles moved into [-pi, pi) by whole turns."""
    values = np.asarray(values, dtype=float)
    return values - TAU * np.floor((values + np.pi) / TAU)


def twin_triples(angles: np.ndarray) -> np.ndarray:
    """(..., 3) the other Euler triples of the same rotations: (a0 + pi, pi - a1, a2 + pi).

    Every rotation has exactly these two triples in a given order (up to whole turns of each
    angle), whichever the order.
    """
    angles = np.asarray(angles, dtype=float)
    twins = angles + np.array([np.pi, 0.0, np.pi])
    twins[..., 1] = np.pi - angles[..., 1]
    return twins
