"""Euler safety near gimbal lock: pick, per frame, the equivalent triple that stays continuous.

Every rotation has two Euler triples in a given order, (a0, a1, a2) and its twin
(a0 + pi, pi - a1, a2 + pi). The principal solution keeps the middle angle in [-pi/2, pi/2],
so a joint whose middle angle passes +-90 degrees jumps by about pi in its first and last
channels even though the joint itself moves smoothly. The PCA would read that jump as motion.
Here each clip is made continuous along time (`make_continuous`), and then clip B, as a whole,
is put on the kind of triple and the 2*pi branches nearest clip A (the reference), so that
the two clips also agree channel by channel.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .euler import TAU, align_branch, check_order, matrix_to_euler, nearest_branch, twin_triples, unwrap, wrap
from .blocks import blocks, leading_blocks
from ..errors import PcaBlendError

# (joint name, rotation order in file order, indices into the rotation-column space)
RotationTriple = tuple[str, str, list[int]]


@dataclass(frozen=True)
class EulerRepair:
    """Joints whose Euler triples were replaced by their twins on some frames."""

    labels: list[str] = field(default_factory=list)  # channel labels, e.g. 'Spine.Zrotation'
    frames: dict[str, int] = field(default_factory=dict)  # joint name -> frames of A and B repaired

    def __bool__(self) -> bool:
        return bool(self.frames)


def make_continuous(angles: np.ndarray, order: str, out: np.ndarray | None = None) -> np.ndarray:
    """Euler triples (F, 3) or (F, J, 3), file order, made continuous along time (axis 0);
    written into ``out`` (of their shape, e.g. a view of a clip's channels) when given.

    Each frame is taken as either its own triple (a0, a1, a2) or the equivalent
    (a0 + pi, pi - a1, a2 + pi) (same rotation), each channel on its 2*pi branch nearest the
    previous frame, whichever lies closer to the previous frame. The first frame is kept.

    That greedy choice looks sequential, but it is not: with each channel on its nearest
    branch, a frame that takes the same kind of triple as the frame before (own after own,
    twin after twin) lies the same distance from it either way, and so does one that
    switches. So each frame switches kind exactly when switching is the shorter step (a tie
    keeps the kind), and the kinds follow from a running count of switches.
    """
    angles = np.asarray(angles, dtype=float)
    check_order(order)
    if angles.ndim < 2 or angles.shape[-1] != 3:
        raise PcaBlendError(f"make_continuous needs angles of shape (F, 3) or (F, J, 3), got {angles.shape}")
    if out is not None and out.shape != angles.shape:
        raise PcaBlendError(f"make_continuous: out of shape {out.shape} does not fit angles {angles.shape}")
    if angles.shape[0] < 2:
        if out is None:
            return angles.copy()
        out[...] = angles
        return out
    # A block of frames at a time (rotations/blocks.py), carrying from one block to the next the
    # count of switches, the last frame's chosen triple and the whole turns unwrapped so far.
    result = np.empty(angles.shape) if out is None else out
    result[0] = angles[0]
    switches = np.zeros(angles.shape[1:-1], dtype=np.int64)
    chosen_before = angles[0]
    shift = np.zeros(angles.shape[1:])
    for part in blocks(angles.shape[0] - 1, int(np.prod(angles.shape[1:-1]))):
        before, after = angles[part], angles[part.start + 1:part.stop + 1]
        step = after - before
        first = np.abs(wrap(step[..., 0]))  # in [0, pi]; the twin's step there is pi minus it
        last = np.abs(wrap(step[..., 2]))
        middle_same = wrap(step[..., 1])  # own after own, and twin after twin
        middle_switch = wrap(np.pi - after[..., 1] - before[..., 1])  # own <-> twin
        stay = first**2 + middle_same**2 + last**2
        switch = (np.pi - first) ** 2 + middle_switch**2 + (np.pi - last) ** 2
        counts = np.cumsum(switch < stay, axis=0) + switches
        switches = counts[-1]
        on_twin = counts % 2 == 1
        # Most blocks keep to one kind throughout: no twins to make then.
        chosen = np.where(on_twin[..., None], twin_triples(after), after) if on_twin.any() else after
        # Each channel on the branch nearest the frame before (`unwrap`, carried over).
        turns = np.empty(chosen.shape)
        turns[0] = np.round((chosen[0] - chosen_before) / TAU)
        turns[1:] = np.round((chosen[1:] - chosen[:-1]) / TAU)
        turns[0] += shift
        np.cumsum(turns, axis=0, out=turns)
        shift = turns[-1]
        chosen_before = chosen[-1]
        result[part.start + 1:part.stop + 1] = chosen - TAU * turns
    return result


def match_branch(reference: np.ndarray, other: np.ndarray) -> tuple[np.ndarray, bool | np.ndarray]:
    """``other`` (F_o, 3) as its own triples or, as a whole, their twins, each channel shifted
    by whole turns, whichever puts its mean triple nearest the mean of ``reference`` (F_r, 3).

    Returns the shifted triples and whether the twins were taken (a tie keeps the own ones).
    Both sequences should already be continuous along time (`make_continuous`). Given
    (F, J, 3) arrays, each of the J joints is matched on its own (whether taken: (J,)).
    """
    reference = np.asarray(reference, dtype=float)
    other = np.asarray(other, dtype=float)
    target = reference.mean(axis=0)
    # A block of frames at a time (rotations/blocks.py): the twins and the shifted triples are
    # never held whole. Means as numpy takes them (a sum row after row, then / F), so the
    # blocks' sums carry on from one block to the next.
    if other.shape[0] == 0:  # nothing to move: no mean to match
        return other.copy(), (False if other.ndim == 2 else np.zeros(other.shape[1:-1], dtype=bool))
    parts = list(blocks(other.shape[0], int(np.prod(other.shape[1:-1]))))
    kinds = (lambda block: block, twin_triples)
    means = [_running_sum(kind(other[part]) for part in parts) / other.shape[0] for kind in kinds]
    offsets = [nearest_branch(mean, target) - mean for mean in means]
    shifted_means = [_running_sum(kind(other[part]) + offset for part in parts) / other.shape[0]
                     for kind, offset in zip(kinds, offsets)]
    costs = [np.sum((target - mean) ** 2, axis=-1) for mean in shifted_means]
    flipped = costs[1] < costs[0]
    result = np.empty(other.shape)
    for part in parts:
        if other.ndim == 2:
            result[part] = kinds[int(flipped)](other[part]) + offsets[int(flipped)]
        else:
            result[part] = np.where(flipped[..., None], twin_triples(other[part]) + offsets[1], other[part] + offsets[0])
    return result, (bool(flipped) if other.ndim == 2 else flipped)


def _running_sum(blocks_of_rows) -> np.ndarray:
    """The sum over axis 0 of consecutive blocks of rows (ndim >= 2), added row after row as
    numpy adds the rows of one array: the same bits as the sum of the blocks joined."""
    total = None
    for rows in blocks_of_rows:
        total = np.add.reduce(rows if total is None else np.concatenate([total[None], rows]), axis=0)
    return total


def nearest_triples(matrices: np.ndarray, order: str, reference: np.ndarray) -> np.ndarray:
    """Euler triples (..., 3) of ``matrices`` nearest ``reference`` (..., 3), element by element:
    of the principal triple and its twin, each channel moved by whole turns to the reference,
    the one that lies closer."""
    matrices = np.asarray(matrices, dtype=float)
    reference = np.asarray(reference, dtype=float)
    shape = np.broadcast_shapes(matrices.shape[:-2], reference.shape[:-1])
    matrices = np.broadcast_to(matrices, shape + (3, 3))
    reference = np.broadcast_to(reference, shape + (3,))
    result = np.empty(shape + (3,))
    for part in leading_blocks(shape):  # a block of frames at a time (rotations/blocks.py)
        target = reference[part]
        own = nearest_branch(matrix_to_euler(matrices[part], order), target)
        twin = nearest_branch(twin_triples(own), target)
        closer_twin = np.sum((twin - target) ** 2, axis=-1) < np.sum((own - target) ** 2, axis=-1)
        result[part] = np.where(closer_twin[..., None], twin, own)
    return result


def _twin_frames(chosen: np.ndarray, given: np.ndarray) -> np.ndarray:
    """(F,) True where ``chosen`` is the twin of ``given`` rather than the same triple up to
    whole turns. A twin differs by pi in the first angle, the same triple by 0 (mod 2*pi)."""
    difference = chosen[:, 0] - given[:, 0]
    return np.abs(difference - TAU * np.round(difference / TAU)) > np.pi / 2


def _check_inputs(a_rot: np.ndarray, b_rot: np.ndarray, triples: list[RotationTriple]) -> None:
    for label, values in (("A", a_rot), ("B", b_rot)):
        if values.ndim != 2 or values.shape[0] == 0:
            raise PcaBlendError(
                f"clip {label}: rotations need shape (frames >= 1, channels), got {values.shape}"
            )
    if a_rot.shape[1] != b_rot.shape[1]:
        raise PcaBlendError(
            f"clips A and B have {a_rot.shape[1]} and {b_rot.shape[1]} rotation channels: "
            "they must be lined up column by column"
        )
    for name, order, columns in triples:
        if len(columns) != len(order) or any(not 0 <= c < a_rot.shape[1] for c in columns):
            raise PcaBlendError(
                f"joint '{name}': rotation order {order!r} does not fit its columns {columns} "
                f"among {a_rot.shape[1]} rotation channels"
            )


def stabilise_pair(
    a_rot: np.ndarray, b_rot: np.ndarray, triples: list[RotationTriple]
) -> tuple[np.ndarray, np.ndarray, EulerRepair]:
    """Both clips' rotations (F_a, K) and (F_b, K), radians, columns lined up, made continuous
    along time and put on one branch, with every frame's rotation unchanged.

    ``triples`` is `Skeleton.rotation_triples()`. For a joint with three rotation
    channels each clip takes, frame by frame, its own triple or the twin, whichever continues
    the frame before (`make_continuous`); then B as a whole takes its own triples or the twins,
    and whole turns, whichever brings its mean triple nearest A's (A is the reference). Other
    channels are unwrapped and B's put on A's 2*pi branch (`align_branch`). A joint is reported
    where some frame of A or B ended up on the twin of the triple it came in with.
    """
    a_rot = np.asarray(a_rot, dtype=float)
    b_rot = np.asarray(b_rot, dtype=float)
    _check_inputs(a_rot, b_rot, triples)
    in_triples = {column for _, _, columns in triples if len(columns) == 3 for column in columns}
    if len(in_triples) == a_rot.shape[1]:  # every channel is in a triple of three, written below
        a_new, b_new = np.empty(a_rot.shape), np.empty(b_rot.shape)
    else:
        a_new = unwrap(a_rot)
        b_new = align_branch(a_new, unwrap(b_rot))
    labels: list[str] = []
    frames: dict[str, int] = {}
    for name, order, columns in triples:
        if len(columns) != 3:
            continue  # a lone angle or pair has no twin: unwrapped and aligned above
        a_triples = make_continuous(a_rot[:, columns], order)
        b_triples, _ = match_branch(a_triples, make_continuous(b_rot[:, columns], order))
        a_new[:, columns] = a_triples
        b_new[:, columns] = b_triples
        repaired = int(
            _twin_frames(a_triples, a_rot[:, columns]).sum()
            + _twin_frames(b_triples, b_rot[:, columns]).sum()
        )
        if repaired:
            labels.extend(f"{name}.{axis}rotation" for axis in order)
            frames[name] = repaired
    return a_new, b_new, EulerRepair(labels, frames)
