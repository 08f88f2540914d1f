"""Checks of a result's quality on local joint rotations: pops, hinge joints bent beyond their
inputs, and how much of the variance one channel holds.

Rotations are (F, J, 3, 3) local joint rotations; the result and both inputs are sampled on the
base clip's frames (after alignment), so frame f of each is the same moment.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import PcaBlendError
from ..rotations.blocks import blocks
from ..rotations.so3 import geodesic_angle, karcher_mean, log_relative, vector_twist_angle

# Pops (issue 7): a turn over 2 x the inputs' largest turn at that frame time, plus 5 degrees.
POP_SPEED_FACTOR = 2.0
POP_ALLOWANCE_DEG = 5.0
# A hinge turns mainly about one axis: that axis holds over 80% of the spread of its
# rotations about their mean. A knee bending 0-70 degrees keeps that with up to about 10
# degrees of off-axis wobble (the soft-tissue error of optical capture); the ball joints of
# the real walks (shoulders, hips, spine) hold 0.5-0.97, so those above 0.8 turn mainly
# about one axis too in those clips and are checked the same way.
HINGE_SHARE = 0.8
# ... and actually bends: its inputs span over 20 degrees about that axis (a spine joint that
# sways a few degrees has an axis, but no bend worth a range).
HINGE_MIN_RANGE_DEG = 20.0


def _check_rotations(rotations: np.ndarray, what: str, joint_count: int) -> np.ndarray:
    rotations = np.asarray(rotations, dtype=float)
    if rotations.ndim != 4 or rotations.shape[-2:] != (3, 3) or rotations.shape[1] != joint_count:
        raise PcaBlendError(
            f"{what}: rotations of shape {rotations.shape} are not (F, {joint_count}, 3, 3) "
            f"for {joint_count} joint names"
        )
    return rotations


def _turns_deg(rotations: np.ndarray) -> np.ndarray:
    """(F-1, J) each joint's turn from one frame to the next, degrees."""
    return np.degrees(geodesic_angle(rotations[:-1], rotations[1:]))


@dataclass(frozen=True)
class Pops:
    """Frames where a joint of the result turns by more than its pop threshold.

    The worst entry is the (frame, joint) whose turn most exceeds its threshold or, when there
    is no pop, comes nearest to it (``excess_deg`` is then negative).
    """

    count: int  # (frame, joint) pairs flagged
    per_joint: dict[str, int]  # joint -> frames flagged, joints with any
    thresholds_deg: dict[str, float]  # joint -> its threshold, degrees per frame
    worst_joint: str | None = None
    worst_frame: int | None = None  # the frame the turn arrives at (turn f-1 -> f)
    worst_turn_deg: float = 0.0
    worst_threshold_deg: float = 0.0

    @property
    def excess_deg(self) -> float:
        """How far the worst turn lies beyond its threshold (negative: below it)."""
        return self.worst_turn_deg - self.worst_threshold_deg

    def to_dict(self) -> dict:
        return {
            "count": self.count, "per_joint": dict(self.per_joint),
            "worst_joint": self.worst_joint, "worst_frame": self.worst_frame,
            "worst_turn_deg": self.worst_turn_deg, "worst_threshold_deg": self.worst_threshold_deg,
            "excess_deg": self.excess_deg,
        }


def pop_thresholds_deg(a_on_base: np.ndarray, b_on_base: np.ndarray, frame_time: float,
                       joint_count: int) -> np.ndarray:
    """(J,) each joint's pop threshold, degrees per frame (`find_pops`): from the inputs alone,
    so that several results of one pair are checked against the same ones."""
    inputs = [_check_rotations(clip, name, joint_count) for clip, name in ((a_on_base, "A"), (b_on_base, "B"))]
    if not frame_time > 0.0:
        raise PcaBlendError(f"pops need a positive frame time, got {frame_time}")
    input_speed = np.max([_turns_deg(clip).max(axis=0, initial=0.0) for clip in inputs], axis=0) / frame_time
    return POP_SPEED_FACTOR * input_speed * frame_time + POP_ALLOWANCE_DEG


def find_pops(result: np.ndarray, a_on_base: np.ndarray, b_on_base: np.ndarray, frame_time: float,
              joint_names: list[str], *, thresholds_deg: np.ndarray | None = None) -> Pops:
    """Pops of a result: "a frame where a joint of the result turns by more than 2 x the larger
    of the inputs' largest per-frame turn (after alignment, per second) plus 5 degrees".

    Per joint, the inputs' largest turn per second is the larger of A's and B's largest turn
    from one base frame to the next, over ``frame_time``; converted back to a turn per frame
    at ``frame_time``, times 2, plus 5 degrees, it is the threshold for that joint's turns.
    ``thresholds_deg``, `pop_thresholds_deg` of the same inputs, saves finding them again.
    """
    joint_count = len(joint_names)
    result = _check_rotations(result, "result", joint_count)
    thresholds = pop_thresholds_deg(a_on_base, b_on_base, frame_time, joint_count) if thresholds_deg is None \
        else thresholds_deg
    named_thresholds = {name: float(t) for name, t in zip(joint_names, thresholds)}
    if result.shape[0] < 2:
        return Pops(0, {}, named_thresholds)
    turns = _turns_deg(result)
    beyond = turns - thresholds
    flagged = beyond > 0.0
    step, joint = np.unravel_index(int(np.argmax(beyond)), beyond.shape)
    return Pops(
        count=int(flagged.sum()),
        per_joint={name: int(n) for name, n in zip(joint_names, flagged.sum(axis=0)) if n},
        thresholds_deg=named_thresholds,
        worst_joint=joint_names[joint], worst_frame=int(step) + 1,
        worst_turn_deg=float(turns[step, joint]), worst_threshold_deg=float(thresholds[joint]),
    )


@dataclass(frozen=True)
class HingeAxis:
    """The axis a joint's inputs mainly turn about, and the range they bend over."""

    joint: str
    mean: np.ndarray  # (3, 3) the inputs' Karcher mean rotation
    axis: np.ndarray  # (3,) unit, in the joint's own frame: R = mean @ exp(bend * axis)
    share: float  # of the spread of log(mean^T R) over both inputs, held by the axis
    range_deg: tuple[float, float]  # the inputs' [min, max] bend about the axis

    @property
    def is_hinge(self) -> bool:
        low, high = self.range_deg
        return self.share > HINGE_SHARE and high - low > HINGE_MIN_RANGE_DEG

    def bend_deg(self, rotations: np.ndarray) -> np.ndarray:
        """(...) the bend of (..., 3, 3) rotations of this joint: their twist about the axis,
        relative to the mean, degrees."""
        return np.degrees(vector_twist_angle(log_relative(self.mean, rotations), self.axis))


def hinge_axes(a: np.ndarray, b: np.ndarray, joint_names: list[str]) -> list[HingeAxis]:
    """Each joint's main axis from both inputs (F_a, J, 3, 3) and (F_b, J, 3, 3).

    The axis is the principal direction of ``v = log(mean^T R)`` over both inputs around their
    Karcher mean, its share the eigenvalue's part of the trace of ``v^T v``. Its sign puts the
    inputs' larger excursion from the mean on the positive side, so the figures do not depend
    on the joint's frame (a bone roll conjugates every rotation and gives the same ones).
    """
    joint_count = len(joint_names)
    a, b = _check_rotations(a, "A", joint_count), _check_rotations(b, "B", joint_count)
    if a.shape[0] + b.shape[0] == 0:
        raise PcaBlendError("hinge axes need at least one frame of the inputs")
    means = karcher_mean([a, b])
    found = []
    for j, name in enumerate(joint_names):  # a joint at a time: both clips' frames are never copied whole
        vectors = np.concatenate([log_relative(means[j], a[:, j]), log_relative(means[j], b[:, j])])  # (F, 3)
        spread = vectors.T @ vectors / len(vectors)
        eigenvalues, eigenvectors = np.linalg.eigh(spread)
        total = float(eigenvalues.sum())
        axis = eigenvectors[:, -1]
        bend = np.degrees(vector_twist_angle(vectors, axis))
        if bend.max() < -bend.min():
            axis, bend = -axis, -bend
        share = float(eigenvalues[-1]) / total if total > 0.0 else 0.0
        found.append(HingeAxis(name, means[j], axis, share, (float(bend.min()), float(bend.max()))))
    return found


@dataclass(frozen=True)
class HingeBend:
    """How a result bends one hinge joint, against its inputs' range."""

    hinge: HingeAxis
    result_range_deg: tuple[float, float]
    excess_deg: float  # the most the result bends beyond the inputs' range, 0 inside it
    worst_frame: int | None  # where it does, None inside the range


@dataclass(frozen=True)
class Hinges:
    """The hinge joints of a pair and how far a result bends each beyond its inputs."""

    bends: list[HingeBend] = field(default_factory=list)  # hinge joints only, in joint order

    @property
    def joints(self) -> list[str]:
        return [bend.hinge.joint for bend in self.bends]

    @property
    def excess_deg(self) -> dict[str, float]:
        """Hinge joint -> degrees the result bends beyond its inputs' range (0 inside)."""
        return {bend.hinge.joint: bend.excess_deg for bend in self.bends}

    @property
    def worst(self) -> HingeBend | None:
        """The hinge bent furthest beyond its range (None without hinges)."""
        return max(self.bends, key=lambda bend: bend.excess_deg, default=None)


def hinge_excess(result: np.ndarray, a: np.ndarray, b: np.ndarray, joint_names: list[str],
                 axes: list[HingeAxis] | None = None) -> Hinges:
    """Per hinge joint (see `HingeAxis.is_hinge`), how far the result (F, J, 3, 3) bends beyond
    the [min, max] bend of both inputs about their main axis, degrees (0 inside the range).
    ``axes``, `hinge_axes` of the same inputs, saves finding them again."""
    result = _check_rotations(result, "result", len(joint_names))
    bends = []
    for j, hinge in enumerate(hinge_axes(a, b, joint_names) if axes is None else axes):
        if not hinge.is_hinge:
            continue
        bend = hinge.bend_deg(result[:, j])
        low, high = hinge.range_deg
        beyond = np.maximum(0.0, np.maximum(low - bend, bend - high))
        worst = int(np.argmax(beyond)) if beyond.size and beyond.max() > 0.0 else None
        result_range = (float(bend.min()), float(bend.max())) if bend.size else (0.0, 0.0)
        bends.append(HingeBend(hinge, result_range, float(beyond.max(initial=0.0)), worst))
    return Hinges(bends)


def largest_channel_share(fit_rows, labels: list[str]) -> tuple[str | None, float]:
    """The coordinate of (N, K) rows (or of a list of such arrays, as if concatenated: both
    clips' rows need no joint copy) with the largest variance, and its share of the total
    variance (the trace of the covariance); (None, 0.0) when no coordinate varies."""
    parts = [np.asarray(part, dtype=float) for part in fit_rows] if isinstance(fit_rows, (list, tuple)) \
        else [np.asarray(fit_rows, dtype=float)]
    for rows in parts:
        if rows.ndim != 2 or rows.shape[1] != len(labels):
            raise PcaBlendError(f"rows of shape {rows.shape} do not match {len(labels)} channel labels")
    count = sum(rows.shape[0] for rows in parts)
    variance = _column_variance(parts, count) if count else np.zeros(len(labels))
    total = float(variance.sum())
    if total <= 0.0:
        return None, 0.0
    largest = int(np.argmax(variance))
    return labels[largest], float(variance[largest]) / total


def _column_variance(parts: list[np.ndarray], count: int) -> np.ndarray:
    """(K,) ``np.concatenate(parts).var(axis=0)`` without the joined copy or its deviations
    held whole: numpy's two passes (the mean, then the mean squared deviation from it), each
    a sum row after row as numpy adds the rows of one array, carried from block to block
    (the same bits)."""
    def total(blocks_of_rows) -> np.ndarray:
        result = None
        for rows in blocks_of_rows:
            result = np.add.reduce(rows if result is None else np.concatenate([result[None], rows]), axis=0)
        return result

    width = parts[0].shape[1]
    if width < 2 or not all(rows.flags.c_contiguous for rows in parts):
        # numpy sums a contiguous column (one column, or Fortran order) pairwise: its own call
        return np.concatenate(parts).var(axis=0)
    pieces = [(rows, part) for rows in parts for part in blocks(rows.shape[0], width) if part.stop > part.start]
    mean = total(rows[part] for rows, part in pieces) / count
    return total((rows[part] - mean) ** 2 for rows, part in pieces) / count
