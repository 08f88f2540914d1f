"""Feet kept planted: a two-bone IK on each leg while the base clip's foot stands.

The blend takes the base clip's root path, but its legs step as the recipe says, so a foot
that should stand slides. For every contact run of a foot (the base clip's contacts), the
foot's pose at the run's middle frame *in the result* is its planted pose: the ankle point
and the foot's global orientation, both held over the whole run. (The height is the
result's own there, not the base clip's ground: the result has the base's root path, so the
two differ only by the blend's change of leg pose, and the result's own keeps the foot
where its leg put it.) On each contact frame the hip and knee turn so that the ankle reaches
the planted point: an analytic two-bone solve in the plane of the leg, bone lengths
untouched, the knee bending to the side it bent before. The ankle's local rotation is then
set so that the foot keeps the planted orientation.

A target near full stretch is approached softly (``SOFT_REACH``): an exact solve's knee
angle goes as the square root of the reach left, so it would snap straight. Where a nearly
straight stance leg cannot reach, the root comes down first (its Y position channel, by up
to ``max_root_drop`` of the shorter leg), so that the target lies short of the soft zone;
what still lies beyond is reached for as far as the leg goes, never with NaN.

Over ``ease_frames`` frames before and after each run the hip's and knee's local rotations
take the solve's change at the run's nearest end frame, scaled smoothly from 1 to 0, and the
foot turns from the planted orientation back to its own; the root's drop fades over as
many frames. So nothing pops, and a leg never swings through a straight knee the way a
solve for a far target would make it. File axes: Y is up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..rotations import so3
from ..rotations.euler import TAU, matrix_to_euler
from ..motion.clip import Clip
from ..gait.contacts import Foot, _runs, find_feet, leg_length
from ..errors import PcaBlendError
from ..motion.kinematics import joint_transforms

EASE_SECONDS = 0.1  # default length of the ease in and out
MIN_EASE_FRAMES = 2
DEFAULT_MAX_ROOT_DROP = 0.05  # leg lengths (the issue: up to 5%)
# With the knee this close to straight (sine of its bend), its own bend axis is a poor guide
# and the leg's usual one (averaged over the clip, in the thigh's frame) takes over.
_BEND_AXIS_BLEND = 0.05
# Soft reach (fraction of the leg's reach): a target within this much of full stretch is
# approached ever more slowly, never quite reached, so a knee near straight does not snap
# (an exact solve's knee angle goes as the square root of what is left of the reach).
SOFT_REACH = 0.02
_TINY = 1e-12
_UP = np.array([0.0, 1.0, 0.0])


@dataclass(frozen=True)
class FootLock:
    """The clip with its feet planted, and what was done to it."""

    clip: Clip
    ease: np.ndarray  # (F, 2) bool, [left, right]: frames easing into or out of a run
    root_drop: np.ndarray  # (F,) how far the root was lowered, file units (>= 0)
    targets: np.ndarray  # (F, 2, 3) planted ankle point on each contact frame, NaN elsewhere
    unreached: np.ndarray  # (F, 2) bool: contact frames whose target lay beyond the soft reach
    ease_frames: int  # the ease length used
    locked_frames: int  # foot-frames held planted (the contact frames)
    eased_frames: int  # foot-frames in an ease
    unreached_frames: int  # foot-frames of ``unreached``

    @property
    def max_root_drop(self) -> float:
        return float(self.root_drop.max()) if self.root_drop.size else 0.0


def default_ease_frames(frame_time: float) -> int:
    """round(EASE_SECONDS / frame_time), at least MIN_EASE_FRAMES."""
    return max(MIN_EASE_FRAMES, int(round(EASE_SECONDS / frame_time)))


# -- rotations ------------------------------------------------------------------------------


def _normalise(vectors: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return vectors / np.maximum(norm, _TINY)


def _frame(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """(..., 3, 3) orthonormal basis (columns): ``first``'s direction, then ``second`` made
    perpendicular to it, then their cross product."""
    x = _normalise(first)
    y = _normalise(second - np.sum(second * x, axis=-1, keepdims=True) * x)
    return np.stack([x, y, np.cross(x, y)], axis=-1)


def _rotation_between_frames(old: np.ndarray, new: np.ndarray) -> np.ndarray:
    """The rotation Q with Q @ old = new for two orthonormal bases."""
    return new @ np.swapaxes(old, -1, -2)


def _nearest_triples(matrices: np.ndarray, order: str, reference: np.ndarray) -> np.ndarray:
    """Euler triples (F, 3) of ``matrices`` on the branch nearest ``reference`` (F, 3): of the
    principal triple and its twin (a0 + pi, pi - a1, a2 + pi), each channel moved by whole
    turns to the reference, the one that lies closer."""
    own = matrix_to_euler(matrices, order)
    twin = own + np.array([np.pi, 0.0, np.pi])
    twin[..., 1] = np.pi - own[..., 1]
    own = own + TAU * np.round((reference - own) / TAU)
    twin = twin + TAU * np.round((reference - twin) / TAU)
    closer_twin = np.sum((twin - reference) ** 2, axis=-1) < np.sum((own - reference) ** 2, axis=-1)
    return np.where(closer_twin[..., None], twin, own)


# -- the legs -------------------------------------------------------------------------------


def _rotation_columns(clip: Clip, joint: int) -> tuple[list[int], str]:
    """Motion columns of a joint's three rotation channels and their order; PcaBlendError if
    it has fewer (the solve writes full rotations)."""
    skeleton = clip.skeleton
    spec = skeleton.joints[joint]
    columns = skeleton.joint_rotation_columns(joint)
    if len(columns) != 3:
        raise PcaBlendError(
            f"joint '{spec.name}' has {len(columns)} rotation channel(s): keeping the feet planted "
            "needs all three on the hip, knee and ankle"
        )
    return columns, spec.rotation_order


def _below(skeleton, joint: int, ancestor: int) -> bool:
    while joint >= 0:
        if joint == ancestor:
            return True
        joint = skeleton.joints[joint].parent
    return False


def _check_leg(clip: Clip, foot: Foot) -> None:
    skeleton = clip.skeleton
    if not (_below(skeleton, foot.knee, foot.hip) and _below(skeleton, foot.ankle, foot.knee)
            and foot.hip != foot.knee != foot.ankle):
        names = [skeleton.joints[i].name for i in (foot.hip, foot.knee, foot.ankle)]
        raise PcaBlendError(f"joints {names} do not form a leg (hip above knee above ankle)")


def _root_y_column(clip: Clip) -> int | None:
    skeleton = clip.skeleton
    root = next(i for i, joint in enumerate(skeleton.joints) if joint.parent < 0)
    for column, channel in zip(skeleton.channel_columns(root), skeleton.joints[root].channels):
        if channel == "Yposition":
            return column
    return None


def _parent_orientation(clip: Clip, orientations: np.ndarray, joint: int, frames: np.ndarray) -> np.ndarray:
    """(len(frames), 3, 3) global orientation of a joint's parent (the identity above the root)."""
    parent = clip.skeleton.joints[joint].parent
    if parent < 0:
        return np.broadcast_to(np.eye(3), (len(frames), 3, 3))
    return orientations[frames, parent]


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _run_weights(contact: np.ndarray, ease_frames: int) -> tuple[list[tuple[int, int]], np.ndarray]:
    """Contact runs of one foot and (R, F) each run's weight on every frame: 1 on the run,
    falling smoothly to 0 over ``ease_frames`` frames either side."""
    runs = _runs(contact)
    frames = np.arange(contact.shape[0])
    weights = np.zeros((len(runs), contact.shape[0]))
    for r, (start, stop) in enumerate(runs):
        distance = np.maximum(start - frames, frames - (stop - 1)).clip(min=0)
        weights[r] = np.where(distance <= ease_frames, _smoothstep(1.0 - distance / (ease_frames + 1.0)), 0.0)
    return runs, weights


@dataclass(frozen=True)
class _Plan:
    """One foot's runs, their planted poses and every frame's weight towards each run."""

    runs: list[tuple[int, int]]
    middles: list[int]  # the frame of each run whose pose is planted
    weights: np.ndarray  # (R, F), scaled so that off the runs they sum to at most 1


def _plan(contact: np.ndarray, ease_frames: int) -> _Plan:
    """The runs of one foot with their weights; where two runs' eases overlap (a short gap)
    and their weights sum above 1, they are scaled to sum to 1."""
    runs, weights = _run_weights(contact, ease_frames)
    if runs:
        total = weights.sum(axis=0)
        weights = weights * np.where(total > 1.0, 1.0 / np.maximum(total, _TINY), 1.0)
    return _Plan(runs, [(start + stop - 1) // 2 for start, stop in runs], weights)


def _bend_axes(thigh: np.ndarray, shin: np.ndarray, hip_orientation: np.ndarray) -> np.ndarray:
    """(F, 3) unit axis the knee bends about (thigh x shin, the side the knee bent to).

    "Backwards" is against the leg's usual axis (the bend-weighted mean of thigh x shin in
    the thigh's frame, over the clip): a knee the blend bent backwards is mirrored to bend
    forwards by as much, so the solve never folds it the wrong way. Near a straight knee
    the usual axis takes over, which keeps the axis continuous.
    """
    cross = np.cross(thigh, shin) / np.maximum(
        np.linalg.norm(thigh, axis=-1) * np.linalg.norm(shin, axis=-1), _TINY
    )[:, None]
    local = np.einsum("fji,fj->fi", hip_orientation, cross).sum(axis=0)
    if np.linalg.norm(local) < _TINY:  # never bent: any axis across the thigh
        thigh_local = np.einsum("fji,fj->fi", hip_orientation, thigh).mean(axis=0)
        local = np.cross(thigh_local, np.eye(3)[np.argmin(np.abs(thigh_local))])
    usual = np.einsum("fij,j->fi", hip_orientation, local / np.linalg.norm(local))
    along = np.sum(cross * usual, axis=-1, keepdims=True)
    return _normalise(cross - 2.0 * np.minimum(along, 0.0) * usual + _BEND_AXIS_BLEND * usual)


def _required_drop(hip: np.ndarray, target: np.ndarray, reach: float) -> np.ndarray:
    """(F,) how far the hip must come down for ``target`` to lie within ``reach`` of it (0
    when it does already; the drop that brings it nearest when no drop is enough)."""
    relative = target - hip
    horizontal = np.hypot(relative[:, 0], relative[:, 2])
    vertical = np.sqrt(np.maximum(reach**2 - horizontal**2, 0.0))
    # Lowered by d the hip sees the target at height relative_y + d; within reach when that
    # is at least -vertical. Out of reach at any height, the best is the target's own height.
    return np.maximum(-vertical - relative[:, 1], 0.0)


def _ease_drop(need: np.ndarray, ease_frames: int) -> np.ndarray:
    """(F,) root drop at least ``need`` everywhere, each frame's need faded out smoothly over
    ``ease_frames`` frames either side (a running maximum of smooth bumps)."""
    drop = need.copy()
    frame_count = need.shape[0]
    for distance in range(1, ease_frames + 1):
        weight = float(_smoothstep(np.array(1.0 - distance / (ease_frames + 1.0))))
        if distance >= frame_count:
            break
        drop[distance:] = np.maximum(drop[distance:], weight * need[:-distance])
        drop[:-distance] = np.maximum(drop[:-distance], weight * need[distance:])
    return drop


def _soft_reach(distance: np.ndarray, longest: np.ndarray) -> np.ndarray:
    """The distance the solve aims at: ``distance`` up to ``longest * (1 - SOFT_REACH)``,
    then ``longest - soft * exp(-(distance - start) / soft)``: slope 1 where it starts, and
    it comes ever closer to full stretch without reaching it."""
    soft = SOFT_REACH * longest
    start = longest - soft
    excess = np.maximum(distance - start, 0.0)
    softened = longest - soft * np.exp(-excess / np.maximum(soft, _TINY))
    return np.where(distance > start, softened, distance)


def _solve_leg(hip, knee, ankle, target, bend_axis):
    """Two-bone IK: rotations (F, 3, 3) Q_hip, Q_knee to apply (on the left) to the global
    orientations of the hip and of the knee, so that the ankle reaches ``target``, and
    whether the target was out of reach.

    The leg's plane holds the hip-to-target line and is the one nearest the knee's own bend
    plane; the knee lies in it on the side it bent to (law of cosines for the angle at the
    hip), so the knee angle follows the target continuously.
    """
    thigh, shin = knee - hip, ankle - knee
    upper = np.linalg.norm(thigh, axis=-1)
    lower = np.linalg.norm(shin, axis=-1)
    to_target = target - hip
    distance = np.linalg.norm(to_target, axis=-1)
    # A target on the hip itself has no direction: keep the ankle's.
    line = np.where((distance > _TINY)[:, None], to_target, ankle - hip)
    line = _normalise(line)
    longest = upper + lower
    shortest = np.abs(upper - lower)
    reach = np.clip(_soft_reach(distance, longest), shortest, longest)
    unreached = reach < distance - 1e-9 * longest
    # The leg's plane: normal to the line, nearest the knee's bend axis.
    normal = bend_axis - np.sum(bend_axis * line, axis=-1, keepdims=True) * line
    fallback = np.cross(line, thigh)
    normal = np.where((np.linalg.norm(normal, axis=-1) > 1e-9)[:, None], normal, fallback)
    normal = _normalise(normal)
    side = np.cross(line, normal)  # towards the knee (thigh x shin points along the normal)
    cos_hip = np.clip((upper**2 + reach**2 - lower**2) / np.maximum(2.0 * upper * reach, _TINY), -1.0, 1.0)
    sin_hip = np.sqrt(1.0 - cos_hip**2)
    new_thigh = upper[:, None] * (cos_hip[:, None] * line + sin_hip[:, None] * side)
    new_shin = reach[:, None] * line - new_thigh
    # The hip turns the thigh onto its new direction and the old bend axis onto the plane's
    # normal (the axis is across the thigh); then the knee turns about that normal.
    q_hip = _rotation_between_frames(_frame(thigh, bend_axis), _frame(new_thigh, normal))
    turned_shin = np.einsum("fij,fj->fi", q_hip, shin)
    # The shin's own direction goes exactly onto the new one (so the ankle lands on the
    # target); the normal comes along as nearly as the shin's direction allows.
    q_knee = _rotation_between_frames(_frame(turned_shin, normal), _frame(new_shin, normal))
    return q_hip, q_knee, unreached


def _eased_turns(plan: _Plan, frames: np.ndarray, at_edge) -> np.ndarray:
    """(len(frames), 3) rotation vectors on the ease frames ``frames``: each nearby run's
    ``at_edge(edge_frame)`` (3,) weighted by the run's weight there, the edge being the run's
    first frame for the frames before it and its last frame for those after it."""
    turns = np.zeros((len(frames), 3))
    for r, (start, stop) in enumerate(plan.runs):
        weight = plan.weights[r, frames]
        for edge, side in ((start, frames < start), (stop - 1, frames >= stop)):
            near = side & (weight > 0.0)
            if np.any(near):
                turns[near] += weight[near, None] * at_edge(edge)
    return turns


def _lock_leg(clip: Clip, positions: np.ndarray, orientations: np.ndarray, foot: Foot, plan: _Plan,
              contact: np.ndarray, target: np.ndarray, drop: np.ndarray, hold_orientation: bool):
    """The frames of one leg's runs and eases, the leg's new local rotations there (hip,
    knee, ankle; each (len(frames), 3, 3)), and the contact frames left out of reach."""
    frame_count = clip.frame_count
    frames = np.flatnonzero(plan.weights.sum(axis=0) > 0.0) if plan.runs else np.zeros(0, dtype=int)
    locked = contact[frames]
    on, off = frames[locked], frames[~locked]
    hip_parent = _parent_orientation(clip, orientations, foot.hip, frames)
    knee_parent = _parent_orientation(clip, orientations, foot.knee, frames)
    ankle_parent = _parent_orientation(clip, orientations, foot.ankle, frames)
    hip_global, knee_global = orientations[frames, foot.hip], orientations[frames, foot.knee]
    ankle_global = orientations[frames, foot.ankle]
    hip_local = _transpose(hip_parent) @ hip_global
    knee_local = _transpose(knee_parent) @ knee_global

    # Contact frames: the IK on the lowered leg, kept as changes D of the local rotations
    # (local_new = local @ D). The hip's parent does not turn; the knee's turns by q_hip, so
    # D_knee = knee^T q_hip^T q_knee q_hip knee (globals).
    lowered = drop[on, None] * _UP
    bend = _bend_axes(positions[:, foot.knee] - positions[:, foot.hip],
                      positions[:, foot.ankle] - positions[:, foot.knee], orientations[:, foot.hip])
    q_hip, q_knee, unreached = _solve_leg(
        positions[on, foot.hip] - lowered, positions[on, foot.knee] - lowered,
        positions[on, foot.ankle] - lowered, target[on], bend[on],
    )
    change_hip = np.empty((frame_count, 3, 3))
    change_knee = np.empty((frame_count, 3, 3))
    change_hip[on] = _transpose(hip_global[locked]) @ q_hip @ hip_global[locked]
    change_knee[on] = _transpose(knee_global[locked]) @ _transpose(q_hip) @ q_knee @ q_hip @ knee_global[locked]

    # Ease frames: the nearest run ends' changes, weighted (a bent knee never snaps straight
    # the way a solve for a target out of reach would make it), and the foot turned towards
    # the planted orientation by the same weights.
    new_hip_local, new_knee_local, ankle_goal = hip_local.copy(), knee_local.copy(), ankle_global.copy()
    new_hip_local[locked] = hip_local[locked] @ change_hip[on]
    new_knee_local[locked] = knee_local[locked] @ change_knee[on]
    new_hip_local[~locked] = hip_local[~locked] @ so3.exp(_eased_turns(plan, off, lambda edge: so3.log(change_hip[edge])))
    new_knee_local[~locked] = knee_local[~locked] @ so3.exp(_eased_turns(plan, off, lambda edge: so3.log(change_knee[edge])))
    if hold_orientation:
        turn = np.zeros((len(off), 3))
        for r, middle in enumerate(plan.middles):
            (start, stop), weight = plan.runs[r], plan.weights[r, off]
            near = weight > 0.0
            relative = _transpose(ankle_global[~locked][near]) @ orientations[middle, foot.ankle]
            turn[near] += weight[near, None] * so3.log(relative)
            ankle_goal[(frames >= start) & (frames < stop)] = orientations[middle, foot.ankle]
        ankle_goal[~locked] = ankle_global[~locked] @ so3.exp(turn)

    # The ankle's local rotation that gives the foot its goal orientation under the new leg
    # (joints between hip and knee, or knee and ankle, ride along rigidly).
    new_hip_global = hip_parent @ new_hip_local
    new_knee_global = new_hip_global @ _transpose(hip_global) @ knee_parent @ new_knee_local
    new_ankle_parent = new_knee_global @ _transpose(knee_global) @ ankle_parent
    new_ankle_local = _transpose(new_ankle_parent) @ ankle_goal
    return frames, (new_hip_local, new_knee_local, new_ankle_local), on[unreached]


def lock_feet(
    clip: Clip,
    contacts: np.ndarray,
    feet: tuple[Foot, Foot] | None = None,
    *,
    ease_frames: int | None = None,
    max_root_drop: float = DEFAULT_MAX_ROOT_DROP,
    hold_orientation: bool = True,
) -> FootLock:
    """``clip`` with each foot held planted over its contact runs (module docstring).

    ``contacts`` (F, 2) are the base clip's, [left, right]; ``ease_frames`` defaults to
    ``default_ease_frames(clip.frame_time)``; ``max_root_drop`` is in leg lengths (the shorter leg's). With
    ``hold_orientation`` off the foot keeps the result's own orientation on every frame (it
    may roll about the planted ankle) instead of the planted one. Only the hip, knee and
    ankle rotation channels of the legs and the root's Y position change, and only on frames
    of a run or an ease.

    On a contact frame the IK puts the ankle on the planted point, as far as the leg
    reaches. On an ease frame the hip's and knee's local rotations take the IK's change at
    the nearest end of the run, scaled by the run's weight there.
    """
    feet = find_feet(clip.skeleton) if feet is None else feet
    contacts = np.asarray(contacts, dtype=bool)
    frame_count = clip.frame_count
    if contacts.shape != (frame_count, 2):
        raise PcaBlendError(
            f"contacts of shape {contacts.shape} do not fit clip {clip.name!r} ({frame_count} frames, 2 feet)"
        )
    ease_frames = default_ease_frames(clip.frame_time) if ease_frames is None else int(ease_frames)
    if ease_frames < 0:
        raise PcaBlendError(f"ease frames must be 0 or more, got {ease_frames}")
    if not max_root_drop >= 0.0:
        raise PcaBlendError(f"the root drop limit must be 0 or more leg lengths, got {max_root_drop!r}")
    for foot in feet:
        _check_leg(clip, foot)
    leg_columns = [[_rotation_columns(clip, joint) for joint in (foot.hip, foot.knee, foot.ankle)] for foot in feet]

    positions, orientations = joint_transforms(clip)
    plans = [_plan(contacts[:, k], ease_frames) for k in range(2)]
    targets = np.full((frame_count, 2, 3), np.nan)
    for k, (foot, plan) in enumerate(zip(feet, plans)):
        for (start, stop), middle in zip(plan.runs, plan.middles):
            targets[start:stop, k] = positions[middle, foot.ankle]

    # Root drop: what the contact frames need for their targets to lie short of the soft
    # reach (then they are reached exactly), within the limit, eased like the feet.
    root_column = _root_y_column(clip)
    need = np.zeros(frame_count)
    if root_column is not None and max_root_drop > 0.0:
        limit = max_root_drop * min(leg_length(clip.skeleton, foot) for foot in feet)
        for k, foot in enumerate(feet):
            on = np.flatnonzero(contacts[:, k])
            reach = _leg_reach(positions, foot) * (1.0 - SOFT_REACH)
            required = _required_drop(positions[on, foot.hip], targets[on, k], reach)
            need[on] = np.maximum(need[on], np.minimum(required, limit))
    drop = _ease_drop(need, ease_frames)

    motion = clip.motion.copy()
    if root_column is not None:
        motion[:, root_column] -= drop
    ease = np.zeros((frame_count, 2), dtype=bool)
    unreached = np.zeros((frame_count, 2), dtype=bool)
    for k, (foot, plan) in enumerate(zip(feet, plans)):
        frames, locals_, out_of_reach = _lock_leg(clip, positions, orientations, foot, plan, contacts[:, k],
                                               targets[:, k], drop, hold_orientation)
        ease[frames[~contacts[frames, k]], k] = True
        unreached[out_of_reach, k] = True
        for (columns, order), local in zip(leg_columns[k], locals_):
            block = np.ix_(frames, columns)
            motion[block] = _nearest_triples(local, order, motion[block])

    return FootLock(
        clip=clip.with_motion(motion),
        ease=ease,
        root_drop=drop,
        targets=targets,
        unreached=unreached,
        ease_frames=ease_frames,
        locked_frames=int(np.count_nonzero(contacts)),
        eased_frames=int(np.count_nonzero(ease)),
        unreached_frames=int(np.count_nonzero(unreached)),
    )


def _transpose(matrices: np.ndarray) -> np.ndarray:
    return np.swapaxes(matrices, -1, -2)


def _leg_reach(positions: np.ndarray, foot: Foot) -> float:
    """Thigh plus shin, from the clip's own joint positions (the bones' lengths as posed)."""
    thigh = np.linalg.norm(positions[:, foot.knee] - positions[:, foot.hip], axis=-1)
    shin = np.linalg.norm(positions[:, foot.ankle] - positions[:, foot.knee], axis=-1)
    return float(np.min(thigh + shin))
