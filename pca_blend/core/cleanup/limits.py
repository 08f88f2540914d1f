"""Joint-range limits: hold each rotation channel of a result within the range its inputs span.

The paper warns that eq. (9) can bend an elbow backwards. Without a joint model, the poses
the two inputs actually reach are the best evidence of what a joint can do: each channel is
held within [min, max] of both inputs, widened by a margin in degrees.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..errors import PcaBlendError
from ..rotations.blocks import blocks


TURNED_ROWS = 8192  # rows per product of a joint's change of basis (see BlockBasis._turned)

# Radians beyond a bound that count as on it where values held on a bound were taken to a clip
# and back (the limits again after the foot lock): they come back a rounding error outside.
ROUND_OFF = 1e-9


@dataclass(frozen=True)
class ClampResult:
    """The clamped channels and how many values the clamp moved."""

    values: np.ndarray  # (F, K) the channels, each within its widened range
    held: int  # values moved onto a bound, over all frames and channels
    per_channel: np.ndarray  # (K,) values moved, per channel


@dataclass(frozen=True, eq=False)
class BlockBasis:
    """An orthonormal change of basis acting on groups of channels on their own (each joint's
    three): per group its columns and an (m, m) matrix of orthonormal columns; channels in no
    group keep their own axis. A rig's thousands of channels need no K x K matrix."""

    blocks: tuple[tuple[np.ndarray, np.ndarray], ...]  # (columns (m,), axes (m, m))

    @functools.cached_property
    def _stacks(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The blocks of one size stacked: (G, m) columns and (G, m, m) axes, so that one
        matmul turns them all."""
        sizes: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
        for columns, axes in self.blocks:
            sizes.setdefault(len(columns), []).append((np.asarray(columns), np.asarray(axes, dtype=float)))
        return [(np.array([c for c, _ in group]), np.array([a for _, a in group])) for group in sizes.values()]

    def _turned(self, values: np.ndarray, transpose: bool) -> np.ndarray:
        values = np.asarray(values, dtype=float)
        result = values.copy()
        for columns, axes in self._stacks:
            turn = np.swapaxes(axes, -1, -2) if transpose else axes
            # A piece of rows at a time: a joint's (rows, 3) @ (3, 3) product stays below the
            # size at which OpenBLAS hands it to its worker thread (which, with another job on
            # the other core, the caller then waits for); each row's entries are the same.
            for rows in blocks(values.shape[0], items=TURNED_ROWS):
                grouped = np.swapaxes(values[rows][:, columns], 0, 1)  # (G, rows, m)
                result[rows, columns] = np.swapaxes(grouped @ turn, 0, 1)
        return result

    def coordinates(self, values: np.ndarray) -> np.ndarray:
        """(F, K) ``values`` along the new axes: ``values @ B`` for the dense matrix B."""
        return self._turned(values, transpose=False)

    def values(self, coordinates: np.ndarray) -> np.ndarray:
        """The inverse of `coordinates`: ``coordinates @ B.T``."""
        return self._turned(coordinates, transpose=True)

    def of_columns(self, columns) -> BlockBasis:
        """The blocks within ``columns`` (each block lies wholly in them or out of them),
        their columns numbered by place among ``columns``: the basis of those channels alone."""
        place = {int(column): index for index, column in enumerate(columns)}
        blocks = []
        for block_columns, axes in self.blocks:
            inside = [int(column) in place for column in block_columns]
            if all(inside):
                blocks.append((np.array([place[int(column)] for column in block_columns]), axes))
            elif any(inside):
                raise PcaBlendError(f"columns {list(columns)} cut the block of columns {list(block_columns)}")
        return BlockBasis(tuple(blocks))

    def dense(self, channel_count: int) -> np.ndarray:
        """(K, K) the matrix B, for small K."""
        matrix = np.eye(channel_count)
        for columns, axes in self.blocks:
            matrix[np.ix_(columns, columns)] = axes
        return matrix


def _as_channels(values: np.ndarray, label: str) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    if values.ndim != 2:
        raise PcaBlendError(f"{label} needs shape (frames, channels), got shape {values.shape}")
    return values


def input_ranges(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per channel, (K,) low and (K,) high: min and max over the frames of both inputs.

    ``a`` (F_a, K) and ``b`` (F_b, K) must already be unwrapped and on one branch, in the same
    column order.
    """
    a = _as_channels(a, "input A")
    b = _as_channels(b, "input B")
    if a.shape[1] != b.shape[1]:
        raise PcaBlendError(f"inputs A and B have {a.shape[1]} and {b.shape[1]} channels; they must match")
    if a.shape[0] == 0 or b.shape[0] == 0:
        raise PcaBlendError("a joint range needs at least one frame of each input")
    return np.minimum(a.min(axis=0), b.min(axis=0)), np.maximum(a.max(axis=0), b.max(axis=0))


def _as_basis(basis: np.ndarray | BlockBasis | None) -> BlockBasis | None:
    if basis is not None and not isinstance(basis, BlockBasis):
        matrix = np.asarray(basis, dtype=float)
        basis = BlockBasis(((np.arange(matrix.shape[0]), matrix),))
    return basis


def basis_ranges(a: np.ndarray, b: np.ndarray, basis: np.ndarray | BlockBasis | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """`input_ranges` of the inputs' coordinates along ``basis`` (as `clamp_to_inputs` holds
    them): worked out once for clamping many blends of the same inputs."""
    basis = _as_basis(basis)
    if basis is not None:
        a, b = basis.coordinates(_as_channels(a, "input A")), basis.coordinates(_as_channels(b, "input B"))
    return input_ranges(a, b)


def clamp_to_inputs(values: np.ndarray, a: np.ndarray, b: np.ndarray, widen_deg: float,
                    basis: np.ndarray | BlockBasis | None = None,
                    ranges: tuple[np.ndarray, np.ndarray] | None = None, tolerance: float = 0.0) -> ClampResult:
    """``values`` (F, K) with each channel held within the inputs' range widened by ``widen_deg``.

    With ``basis`` ((K, K) orthonormal columns, or a `BlockBasis`) the coordinates along its
    columns are held instead (e.g. each joint's principal axes). Values inside
    [min - widen, max + widen] (or less than ``tolerance`` beyond) are returned exactly as
    given; values outside are moved onto the nearer bound and counted. ``ranges`` gives
    `basis_ranges` of the inputs if known.
    """
    widen_deg = float(widen_deg)
    if not (math.isfinite(widen_deg) and widen_deg >= 0.0):
        raise PcaBlendError(f"joint-range widening must be 0 degrees or more, got {widen_deg:g}")
    values = _as_channels(values, "the clamped channels")
    original = values
    basis = _as_basis(basis)
    low, high = basis_ranges(a, b, basis) if ranges is None else ranges
    if basis is not None:
        values = basis.coordinates(values)
    if values.shape[1] != low.shape[0]:
        raise PcaBlendError(
            f"cannot clamp {values.shape[1]} channels to the ranges of inputs with {low.shape[0]}"
        )
    widen = math.radians(widen_deg)  # channels are in radians
    low, high = low - widen, high + widen
    outside = (values < low - tolerance) | (values > high + tolerance)
    per_channel = np.count_nonzero(outside, axis=0)
    clamped = np.where(outside, np.clip(values, low, high), values)
    if basis is not None:  # only what moved changes, so values inside stay exactly as given
        clamped = original + basis.values(clamped - values)
    return ClampResult(clamped, int(per_channel.sum()), per_channel)
