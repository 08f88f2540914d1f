"""Feet kept planted: a two-bone IK on each leg while the base clip's foot stands.

The blend takes the base clip's root path, but its legs step as the recipe says, so a foot
that should stand slides. For every contact run of a foot (the base clip's contacts), the
foot's pose at the run's middle frame *in the result* is its planted pose: the ankle point
and the foot's global orientation, both held over the whole run. (The result has the base's
root path, so the two differ only by the blend's change of leg pose, and the result's own
keeps the foot where its leg put it.) A planted pose that would put the ankle or the toe
point more than ``max_sink`` leg lengths below its floor (the base clip's ground level of
that point) is raised until it does not. On each contact frame the hip and knee turn so that
the ankle reaches the planted point (``legik``: bone lengths untouched, the knee bending
about its usual hinge axis), and the ankle's local rotation is set so that the foot keeps
the planted orientation.

Where a stance leg cannot reach even nearly straight, the motion root comes down along the
up axis, by at most ``max_root_drop`` of the shorter leg. The drop is a smooth upper
envelope (``envelope.upper_envelope``) of what the contact frames need: at least the need on
every frame, zero on frames far from any need, and slow, so the root does not bob.

Over ``ease_frames`` frames before and after each run the hip's and knee's local rotations
take the solve's change at the run's nearest end frame, scaled smoothly from 1 to 0, and the
foot turns from the planted orientation back to its own. So nothing pops, and a leg never
swings through a straight knee the way a solve for a far target would make it. Last, a foot
off its runs that the blend, the ease or the drop takes more than ``max_sink`` below its
floor is raised to it, the hip and knee turning to lift it and the foot keeping its
orientation.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from ..errors import PcaBlendError
from ..gait.contacts import Foot, true_runs, find_feet, foot_points, ground_levels, leg_length
from ..motion.axes import up_vector
from ..motion.roots import top_joint
from ..rotations.continuity import nearest_triples
from ..motion.clip import POSITION_CHANNELS, Clip, JointRotations
from ..motion.kinematics import joint_arrays
from ..rotations import so3
from .envelope import upper_envelope
from .legik import SOFT_REACH, hinge_axis, solve_leg, transpose

# Measured on the samples and the three CMU pairs (README): a 0.1 s ease turned the knee up
# to 2.3 times as fast as the inputs' fastest knee, 0.2 s keeps it within 1.5 times.
EASE_SECONDS = 0.2
MIN_EASE_FRAMES = 2
DEFAULT_MAX_ROOT_DROP = 0.05  # leg lengths (the issue: up to 5%)
MAX_SINK = 0.02  # leg lengths a foot may stand below its floor (the issue: 2%)
# Half width of the root drop's envelope window. Measured: the need comes back at every
# step's double support; half widths of 0.1, 0.15, 0.2 and 0.25 s gave the result up to 2.4,
# 1.7, 1.3 and 1.04 times the base's vertical root acceleration (95th percentile).
DROP_SECONDS = 0.25
_TINY = 1e-12


@dataclass(frozen=True)
class FootLock:
    """The clip with its feet planted, and what was done to it. Arrays over feet follow the
    order of the ``feet`` passed in."""

    clip: Clip
    ease: np.ndarray  # (F, feet) bool: frames easing into or out of a run
    root_drop: np.ndarray  # (F,) how far the motion root was lowered along up, file units (>= 0)
    need: np.ndarray  # (F,) the drop the contact frames asked for, within the limit
    targets: np.ndarray  # (F, feet, 3) each run's planted ankle point on its frames, NaN elsewhere
    lift: np.ndarray  # (F, feet) how far the foot was raised to stay out of the floor, file units
    unreached: np.ndarray  # (F, feet) bool: contact frames whose target lay beyond the soft reach
    ease_frames: int  # the ease length used
    drop_frames: int  # half width of the root drop's envelope window, frames
    root: int  # the joint whose position channels carry the drop
    up: str  # 'y' or 'z'
    locked_frames: int  # foot-frames held planted (the contact frames)
    eased_frames: int  # foot-frames in an ease
    unreached_frames: int  # foot-frames of ``unreached``
    notes: tuple[str, ...] = ()  # what could not be done, for the report

    @property
    def max_root_drop(self) -> float:
        return float(self.root_drop.max()) if self.root_drop.size else 0.0


@dataclass(frozen=True, eq=False)
class BaseFeet:
    """What the planted poses take of the base clip (`_planted_poses`): its ankles' global
    positions and orientations, made once where many blends on one base are locked (Live)."""

    clip: Clip
    feet: tuple[Foot, ...]
    ankles: np.ndarray  # (F, feet, 3)
    turns: np.ndarray  # (F, feet, 3, 3)


def base_feet(base: Clip, feet) -> BaseFeet:
    """The base clip's `BaseFeet` for ``feet``."""
    feet = tuple(feet)
    positions, orientations = joint_arrays(base, _leg_joints(feet))
    ankles = [foot.ankle for foot in feet]
    return BaseFeet(base, feet, np.stack([positions[:, ankle] for ankle in ankles], axis=1),
                    np.stack([orientations[:, ankle] for ankle in ankles], axis=1))


def default_ease_frames(frame_time: float) -> int:
    """round(EASE_SECONDS / frame_time), at least MIN_EASE_FRAMES."""
    return max(MIN_EASE_FRAMES, int(round(EASE_SECONDS / frame_time)))


def default_drop_frames(frame_time: float) -> int:
    """round(DROP_SECONDS / frame_time), at least 1."""
    return max(1, int(round(DROP_SECONDS / frame_time)))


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
    """Whether ``joint`` is ``ancestor`` or hangs below it."""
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


def _parent_orientation(clip: Clip, orientations: np.ndarray, joint: int, frames: np.ndarray) -> np.ndarray:
    """(len(frames), 3, 3) global orientation of a joint's parent (the identity above the top)."""
    parent = clip.skeleton.joints[joint].parent
    if parent < 0:
        return np.broadcast_to(np.eye(3), (len(frames), 3, 3))
    return orientations[frames, parent]


def _root_carrier(clip: Clip, orientations: np.ndarray, root: int, feet, up: np.ndarray):
    """How the root's position channels carry a drop along world up: (columns, (F, k) change
    of each channel per unit of drop), or a note saying why they cannot.

    A drop d moves the root by -d up in the world, which is -d R_parent^T up in its parent's
    frame (a still top joint above it may be turned); the channels must span that direction
    on every frame, and every leg must hang below the root.
    """
    skeleton = clip.skeleton
    name = skeleton.joints[root].name
    outside = [skeleton.joints[foot.hip].name for foot in feet if not _below(skeleton, foot.hip, root)]
    if outside:
        return f"root not lowered: the legs at {outside} do not hang below the motion root '{name}'"
    frames = np.arange(clip.frame_count)
    local_up = np.einsum("fji,j->fi", _parent_orientation(clip, orientations, root, frames), up)
    columns, axes = [], []
    for column, channel in zip(skeleton.channel_columns(root), skeleton.joints[root].channels):
        if channel in POSITION_CHANNELS:
            columns.append(column)
            axes.append(POSITION_CHANNELS.index(channel))
    missing = [axis for axis in range(3) if axis not in axes]
    if clip.frame_count and np.abs(local_up[:, missing]).max(initial=0.0) > 1e-9:
        have = ", ".join(POSITION_CHANNELS[axis] for axis in axes) or "no position channels"
        return f"root not lowered: the motion root '{name}' has {have}, which cannot move it along the up axis"
    return columns, -local_up[:, axes]


# -- the plan of each foot --------------------------------------------------------------------


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


@dataclass(frozen=True)
class _Plan:
    """One foot's runs, their planted frames and every frame's weight towards the runs.

    A frame off the runs lies in the ease after at most one run (the one before it) and in
    the ease before at most one (the one after it), so two (F,) pairs of run index and
    weight hold every weight (-1 and 0 where there is none): memory grows with the frames,
    not with runs times frames.
    """

    runs: list[tuple[int, int]]
    middles: list[int]  # the frame of each run whose pose is planted
    after: np.ndarray  # (F,) the run whose ease after its end covers the frame, or -1
    after_weight: np.ndarray  # (F,) the weight towards that run (0 without one)
    before: np.ndarray  # (F,) the run whose ease before its start covers the frame, or -1
    before_weight: np.ndarray  # (F,) the weight towards that run (0 without one)
    on_run: np.ndarray  # (F,) bool: the frame lies on a run (weight 1 towards it)

    @property
    def covered(self) -> np.ndarray:
        """(F,) bool: frames of a run or an ease (a weight above 0 towards some run)."""
        return self.on_run | (self.after_weight > 0.0) | (self.before_weight > 0.0)


def _plan(contact: np.ndarray, ease_frames: int) -> _Plan:
    """The runs of one foot with their weights, falling smoothly to 0 over ``ease_frames``
    frames either side of each run, or over the gap to the next run where that is shorter.

    With the gap's g frames as the ease on both sides, a frame d frames after one run is
    g + 1 - d before the next, and the two weights S(1 - x) and S(x) (x = d / (g + 1),
    S the smoothstep, S(1 - x) = 1 - S(x)) sum to exactly 1: the leg goes from one run's
    pose to the next's. With longer gaps they sum to less, and never jump at a run's edge.
    """
    runs = true_runs(contact)
    frame_count = contact.shape[0]
    middles = [(start + stop - 1) // 2 for start, stop in runs]
    on_run = np.array(contact, dtype=bool)  # the runs are the contact's runs of True
    if not runs:
        none, zero = np.full(frame_count, -1), np.zeros(frame_count)
        return _Plan(runs, middles, none, zero, none, zero, on_run)
    frames = np.arange(frame_count)
    starts = np.array([start for start, _ in runs])
    stops = np.array([stop for _, stop in runs])
    gaps = starts[1:] - stops[:-1]
    eases_before = np.minimum(ease_frames, np.concatenate([[ease_frames], gaps]))
    eases_after = np.minimum(ease_frames, np.concatenate([gaps, [ease_frames]]))

    def side(run: np.ndarray, distance: np.ndarray, eases: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each frame's run and weight on one side, -1 and 0 past the run's ease."""
        found = (run >= 0) & (run < len(runs))
        ease = eases[np.clip(run, 0, len(runs) - 1)]
        inside = found & ~on_run & (distance > 0) & (distance <= ease)
        weight = np.zeros(frame_count)
        weight[inside] = _smoothstep(1.0 - distance[inside] / (ease[inside] + 1.0))
        return np.where(inside, run, -1), weight

    previous = np.searchsorted(stops, frames, side="right") - 1  # the last run ending at or before
    after, after_weight = side(previous, frames - (stops[np.maximum(previous, 0)] - 1), eases_after)
    following = np.searchsorted(starts, frames, side="right")  # the first run starting after
    before, before_weight = side(following, starts[np.minimum(following, len(runs) - 1)] - frames, eases_before)
    return _Plan(runs, middles, after, after_weight, before, before_weight, on_run)


_PLANS_KEPT = 4  # contacts of the last few pairs (Live locks the same base's feet at every re-bake)
_plans_kept: OrderedDict[tuple, list[_Plan]] = OrderedDict()


def _plans(contacts: np.ndarray, ease_frames: int) -> list[_Plan]:
    """`_plan` of each foot (column) of ``contacts`` (F, feet), kept for the same contacts
    and ease (read-only)."""
    key = (contacts.shape, contacts.tobytes(), ease_frames)
    plans = _plans_kept.get(key)
    if plans is None:
        plans = [_plan(contacts[:, k], ease_frames) for k in range(contacts.shape[1])]
        for plan in plans:
            for array in (plan.after, plan.after_weight, plan.before, plan.before_weight, plan.on_run):
                array.setflags(write=False)
        _plans_kept[key] = plans
        while len(_plans_kept) > _PLANS_KEPT:
            _plans_kept.popitem(last=False)
    _plans_kept.move_to_end(key)
    return plans


def _sink(ankle: np.ndarray, toe: np.ndarray, floor: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(...) how far the lower of the ankle and toe points (..., 3) lies below its floor
    (floor[0] for the ankle, floor[1] for the toe); negative above it."""
    return np.maximum(floor[0] - ankle @ up, floor[1] - toe @ up)


def _planted_sink(frames: np.ndarray, ankle: np.ndarray, orientation: np.ndarray, toe: np.ndarray,
                  planted: np.ndarray, turned: np.ndarray, floor: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(n,) how far the lower point of the foot lies below its floor on ``frames`` with the
    ankle at ``planted`` (n, 3) and the foot turned to ``turned`` (n, 3, 3) (joints below the
    ankle as they are); negative above it."""
    local_toe = np.einsum("fji,fj->fi", orientation[frames], toe[frames] - ankle[frames])
    toe_points = planted + np.einsum("fij,fj->fi", turned, local_toe)
    return _sink(planted, toe_points, floor, up)


# -- the root --------------------------------------------------------------------------------


def _required_drop(hip: np.ndarray, target: np.ndarray, reach: float, up: np.ndarray) -> np.ndarray:
    """(F,) how far the hip must come down for ``target`` to lie within ``reach`` of it (0
    when it does already; the drop that brings it nearest when no drop is enough)."""
    relative = target - hip
    height = relative @ up
    horizontal = np.linalg.norm(relative - height[:, None] * up, axis=-1)
    vertical = np.sqrt(np.maximum(reach**2 - horizontal**2, 0.0))
    # Lowered by d the hip sees the target at height + d; within reach when that is at least
    # -vertical. Out of reach at any height, the best is the target's own height.
    return np.maximum(-vertical - height, 0.0)


def _leg_reach(positions: np.ndarray, foot: Foot) -> float:
    """Thigh plus shin, from the clip's own joint positions (the bones' lengths as posed)."""
    thigh = np.linalg.norm(positions[:, foot.knee] - positions[:, foot.hip], axis=-1)
    shin = np.linalg.norm(positions[:, foot.ankle] - positions[:, foot.knee], axis=-1)
    return float(np.min(thigh + shin))


# -- the legs -------------------------------------------------------------------------------


def _eased_turns(plan: _Plan, frames: np.ndarray, at_edge) -> np.ndarray:
    """(len(frames), 3) rotation vectors on the ease frames ``frames``: each nearby run's
    ``at_edge(edge_frames, frames_near)`` ((n, 3) for n frames) weighted by the run's weight
    there, the edge being the run's first frame for the frames before it and its last frame
    for those after it."""
    turns = np.zeros((len(frames), 3))
    if not plan.runs:
        return turns
    starts = np.array([start for start, _ in plan.runs])
    stops = np.array([stop for _, stop in plan.runs])
    # The run before a frame first, then the one after: the order 0.1 added them in.
    for run, weight, edges in ((plan.after[frames], plan.after_weight[frames], stops - 1),
                               (plan.before[frames], plan.before_weight[frames], starts)):
        near = weight > 0.0
        if np.any(near):
            turns[near] += weight[near, None] * at_edge(edges[run[near]], frames[near])
    return turns


def _hinge(positions: np.ndarray, orientations: np.ndarray, foot: Foot) -> np.ndarray:
    """(F, 3) the knee's hinge axis in world axes, turned with the thigh."""
    local = hinge_axis(positions[:, foot.knee] - positions[:, foot.hip],
                       positions[:, foot.ankle] - positions[:, foot.knee], orientations[:, foot.hip])
    return orientations[:, foot.hip] @ local


def _lock_leg(clip: Clip, positions: np.ndarray, orientations: np.ndarray, foot: Foot, plan: _Plan,
              contact: np.ndarray, target: np.ndarray, goal: np.ndarray | None, lowering: np.ndarray):
    """The frames of one leg's runs and eases, the leg's new local rotations there (hip,
    knee, ankle; each (len(frames), 3, 3)), and the contact frames left out of reach.

    ``target`` (F, 3) and ``goal`` (F, 3, 3) are the ankle's point and the foot's orientation
    on the contact frames (``goal`` None: the foot's own on every frame); ``lowering`` (F, 3)
    is how the root's drop moves the leg."""
    frame_count = clip.frame_count
    frames = np.flatnonzero(plan.covered) if plan.runs else np.zeros(0, dtype=int)
    locked = contact[frames]
    on, off = frames[locked], frames[~locked]
    hip_parent = _parent_orientation(clip, orientations, foot.hip, frames)
    knee_parent = _parent_orientation(clip, orientations, foot.knee, frames)
    ankle_parent = _parent_orientation(clip, orientations, foot.ankle, frames)
    hip_global, knee_global = orientations[frames, foot.hip], orientations[frames, foot.knee]
    ankle_global = orientations[frames, foot.ankle]
    new_hip_local, new_knee_local, new_ankle_local = (np.empty((frames.size, 3, 3)) for _ in range(3))

    # Contact frames: the IK on the lowered leg. Q_hip turns the hip's global orientation H,
    # and with it the knee's parent (joints between hip and knee ride along rigidly), and
    # Q_knee the knee's: the new globals are Q_hip H and Q_knee Q_hip K, the ankle's new parent
    # Q_knee Q_hip P_ankle.
    q_hip, q_knee, unreached = solve_leg(
        positions[on, foot.hip] + lowering[on], positions[on, foot.knee] + lowering[on],
        positions[on, foot.ankle] + lowering[on], target[on], _hinge(positions, orientations, foot)[on],
    )
    legs = q_knee @ q_hip
    new_hip_local[locked] = transpose(hip_parent[locked]) @ (q_hip @ hip_global[locked])
    new_knee_local[locked] = transpose(q_hip @ knee_parent[locked]) @ (legs @ knee_global[locked])
    foot_goal = ankle_global[locked] if goal is None else goal[on]
    new_ankle_local[locked] = transpose(legs @ ankle_parent[locked]) @ foot_goal

    # Ease frames: the nearest run ends' changes of the local rotations (local_new = local @ D,
    # D_hip = H^T Q_hip H, D_knee = K^T Q_hip^T Q_knee Q_hip K), weighted (a bent knee never
    # snaps straight the way a solve for a target out of reach would make it), and the foot
    # turned towards the planted orientation by the same weights.
    at = np.full(frame_count, -1)
    at[on] = np.arange(on.size)
    own_hip, own_knee = orientations[:, foot.hip], orientations[:, foot.knee]

    def hip_change(edges, near):  # each run end's change once, however many frames ease towards it
        ends, which = np.unique(edges, return_inverse=True)
        return so3.log(transpose(own_hip[ends]) @ q_hip[at[ends]] @ own_hip[ends])[which]

    def knee_change(edges, near):
        ends, which = np.unique(edges, return_inverse=True)
        return so3.log(transpose(own_knee[ends]) @ transpose(q_hip[at[ends]]) @ legs[at[ends]] @ own_knee[ends])[which]

    eased = ~locked
    hip_local = transpose(hip_parent[eased]) @ hip_global[eased]
    knee_local = transpose(knee_parent[eased]) @ knee_global[eased]
    eased_hip = hip_local @ so3.exp(_eased_turns(plan, off, hip_change))
    eased_knee = knee_local @ so3.exp(_eased_turns(plan, off, knee_change))
    ankle_goal = ankle_global[eased]
    if goal is not None:
        own = orientations[:, foot.ankle]
        foot_turn = _eased_turns(plan, off, lambda edges, near: so3.log(transpose(own[near]) @ goal[edges]))
        ankle_goal = ankle_goal @ so3.exp(foot_turn)
    # The ankle's local rotation that gives the foot its goal orientation under the new leg
    # (joints between hip and knee, or knee and ankle, ride along rigidly).
    new_hip_global = hip_parent[eased] @ eased_hip
    new_knee_global = new_hip_global @ transpose(hip_global[eased]) @ knee_parent[eased] @ eased_knee
    new_ankle_parent = new_knee_global @ transpose(knee_global[eased]) @ ankle_parent[eased]
    new_hip_local[eased], new_knee_local[eased] = eased_hip, eased_knee
    new_ankle_local[eased] = transpose(new_ankle_parent) @ ankle_goal
    return frames, (new_hip_local, new_knee_local, new_ankle_local), on[unreached]


def _write_leg(motion: np.ndarray, columns, frames: np.ndarray, locals_) -> None:
    """Write a leg's new local rotations (hip, knee, ankle) on ``frames`` as Euler triples on
    the branch of the channels they replace."""
    for (joint_columns, order), local in zip(columns, locals_):
        block = np.ix_(frames, joint_columns)
        motion[block] = nearest_triples(local, order, motion[block])


def _carried_leg(carried: JointRotations | None, joints, frames: np.ndarray, locals_) -> JointRotations | None:
    """The rotations a clip carries (`Clip.joint_rotations`) with a leg's new local rotations
    (hip, knee, ankle) on ``frames``, as `_write_leg` writes their channels; a joint the clip
    carries none of is left to its channels."""
    if carried is None:
        return None
    changed = {}
    for joint, local in zip(joints, locals_):
        known = carried.get(joint)
        if known is not None:
            changed[joint] = known.copy()
            changed[joint][frames] = local
    return carried.updated(changed)


def turned_joints(feet) -> list[int]:
    """The joints whose rotation channels the lock writes: each leg's hip, knee and ankle."""
    return [joint for foot in feet for joint in (foot.hip, foot.knee, foot.ankle)]


def _leg_joints(feet) -> list[int | None]:
    """The joints of the legs (hip, knee, ankle, toe): forward kinematics needs only these
    and the joints above them."""
    return [j for foot in feet for j in (foot.hip, foot.knee, foot.ankle, foot.toe)]


def _keep_out_of_floor(clip: Clip, feet, leg_columns, contacts: np.ndarray, floor: np.ndarray, allowed: float,
                       up: np.ndarray, lift: np.ndarray) -> Clip:
    """Motion of ``clip`` with every foot off its contact runs raised to at most ``allowed``
    below its floor: on such frames the ankle's point is its own raised by what the foot sinks
    beyond the allowance, the hip and knee turn to reach it, and the foot keeps its global
    orientation. ``lift`` (F, feet) records the raise. Returns the raised clip (carrying its
    rotations where ``clip`` does)."""
    positions, orientations = joint_arrays(clip, _leg_joints(feet))
    motion = clip.motion.copy()
    carried = clip.joint_rotations
    for k, foot in enumerate(feet):
        sink = _sink(positions[:, foot.ankle], foot_points(clip, foot)[:, 1], floor[k], up)
        raise_by = np.where(contacts[:, k], 0.0, np.maximum(sink - allowed, 0.0))
        frames = np.flatnonzero(raise_by > 0.0)
        if not frames.size:
            continue
        lift[frames, k] = raise_by[frames]
        ankle = positions[frames, foot.ankle]
        q_hip, q_knee, _ = solve_leg(positions[frames, foot.hip], positions[frames, foot.knee], ankle,
                                     ankle + raise_by[frames, None] * up, _hinge(positions, orientations, foot)[frames])
        hip_parent = _parent_orientation(clip, orientations, foot.hip, frames)
        knee_parent = _parent_orientation(clip, orientations, foot.knee, frames)
        ankle_parent = _parent_orientation(clip, orientations, foot.ankle, frames)
        hip_global, knee_global = orientations[frames, foot.hip], orientations[frames, foot.knee]
        # Joints between the hip and the knee turn with the hip, those between the knee and the
        # ankle with the knee; the foot keeps its global orientation.
        hip_local = transpose(hip_parent) @ q_hip @ hip_global
        knee_local = transpose(knee_parent) @ transpose(q_hip) @ q_knee @ q_hip @ knee_global
        ankle_local = transpose(q_knee @ q_hip @ ankle_parent) @ orientations[frames, foot.ankle]
        _write_leg(motion, leg_columns[k], frames, (hip_local, knee_local, ankle_local))
        carried = _carried_leg(carried, (foot.hip, foot.knee, foot.ankle), frames, (hip_local, knee_local, ankle_local))
    return clip.with_motion(motion, joint_rotations=carried)


def _planted_poses(clip: Clip, positions, orientations, feet, plans, floor: np.ndarray, allowed: float,
                   up: np.ndarray, hold: bool, base: BaseFeet | None):
    """(F, feet, 3) planted ankle points and (F, feet, 3, 3) foot orientations on each run's
    frames (NaN and the identity elsewhere), and (F, feet) how far each run was lifted.

    Without a ``base``, a run's planted pose is the result's own at its middle frame, held.
    With the ``base`` clip (whose contacts and root path these are), the ankle stands where
    the base's ankle stands on each frame of the run, and the foot turns as the base's foot
    turns from the middle frame (a heel rolling onto the ball, lifting at push-off), from the
    result's own orientation there: the result walks the base's root path, and the
    footprints that fit that path are the base's. So the feet stand as still as the base's
    do, and no knee or hip has to bend past what the inputs do to hold a foot where the
    blend's other legs put it, or flatter than the base held it."""
    shape = (clip.frame_count, len(feet))
    targets = np.full(shape + (3,), np.nan)
    goals = np.broadcast_to(np.eye(3), shape + (3, 3)).copy()
    lift = np.zeros(shape)
    for k, (foot, plan) in enumerate(zip(feet, plans)):
        if not plan.runs:
            continue
        # Every run at once: its frames, and each frame's run middle.
        lengths = [stop - start for start, stop in plan.runs]
        run = np.concatenate([np.arange(start, stop) for start, stop in plan.runs])
        middle = np.repeat(plan.middles, lengths)
        ankle, orientation = positions[:, foot.ankle], orientations[:, foot.ankle]
        toe = foot_points(clip, foot)[:, 1]
        planted, turned = ankle[middle], orientation[middle]
        if base is not None:
            base_turns = base.turns[:, k]
            planted = base.ankles[run, k]
            turned = base_turns[run] @ transpose(base_turns[middle]) @ turned
        if not hold:
            turned = orientation[run]
        sink = _planted_sink(run, ankle, orientation, toe, planted, turned, floor[k], up)
        run_lift = np.maximum(np.maximum.reduceat(sink, np.cumsum([0] + lengths[:-1])) - allowed, 0.0)
        lift[run, k] = np.repeat(run_lift, lengths)
        targets[run, k] = planted + lift[run, k, None] * up
        goals[run, k] = turned
    return targets, goals, lift


def _drop_needed(positions, feet, contacts: np.ndarray, targets: np.ndarray, limit: float,
                 up: np.ndarray) -> np.ndarray:
    """(F,) how far the root must come down on each contact frame for every standing foot's
    target to lie short of the soft reach (then it is reached exactly), at most ``limit``."""
    need = np.zeros(contacts.shape[0])
    for k, foot in enumerate(feet):
        on = np.flatnonzero(contacts[:, k])
        reach = _leg_reach(positions, foot) * (1.0 - SOFT_REACH)
        required = _required_drop(positions[on, foot.hip], targets[on, k], reach, up)
        need[on] = np.maximum(need[on], np.minimum(required, limit))
    return need


def _checked_floor(floor, feet) -> np.ndarray:
    floor = np.asarray(floor, dtype=float)
    if floor.ndim == 1:
        floor = np.repeat(floor[:, None], 2, axis=1)
    if floor.shape != (len(feet), 2) or not np.isfinite(floor).all():
        raise PcaBlendError(
            f"floor of shape {floor.shape} does not fit {len(feet)} feet: give one height a foot, "
            "or an ankle and a toe height a foot"
        )
    return floor


def lock_feet(
    clip: Clip,
    contacts: np.ndarray,
    feet: tuple[Foot, ...] | None = None,
    *,
    up: str = "y",
    root: int | None = None,
    floor: np.ndarray | None = None,
    base: Clip | BaseFeet | None = None,
    ease_frames: int | None = None,
    drop_frames: int | None = None,
    max_root_drop: float = DEFAULT_MAX_ROOT_DROP,
    max_sink: float = MAX_SINK,
    hold_orientation: bool = True,
) -> FootLock:
    """``clip`` with each foot held planted over its contact runs (module docstring).

    ``contacts`` (F, len(feet)) are the base clip's, one column a foot in the order of
    ``feet`` (default ``find_feet``). ``up`` is the file's up axis, 'y' or 'z'; ``root`` the
    joint whose position channels carry the root's drop (default the top joint). ``floor``
    is each foot's ground level along up, (feet,) or (feet, 2) for the ankle and the toe
    point (pass the base clip's ``ground_levels``; default this clip's own). ``base``, the
    clip whose contacts these are (same frames), plants each foot where the base's stands, as
    the base's rolls (see `_planted_poses`; its `base_feet`, if made already, saves that work);
    without it the foot is held still where the
    result put it at the run's middle. ``ease_frames``
    defaults to ``default_ease_frames(clip.frame_time)``, ``drop_frames`` (half width of the
    drop's envelope window) to ``default_drop_frames``; ``max_root_drop`` and ``max_sink`` are
    in leg lengths (the shorter leg's). With ``hold_orientation`` off the foot keeps the
    result's own orientation on every frame (it may roll about the planted ankle) instead of
    the planted one. Only the hip, knee and ankle rotation channels of the legs and the
    root's position channels change; the rotations only on frames of a run or an ease or
    where a foot is raised out of the floor.
    """
    feet = find_feet(clip.skeleton) if feet is None else tuple(feet)
    contacts = np.asarray(contacts, dtype=bool)
    frame_count = clip.frame_count
    if contacts.shape != (frame_count, len(feet)):
        raise PcaBlendError(
            f"contacts of shape {contacts.shape} do not fit clip {clip.name!r} ({frame_count} frames, {len(feet)} feet)"
        )
    up_axis = up_vector(up)
    root = top_joint(clip.skeleton) if root is None else int(root)
    if not 0 <= root < len(clip.skeleton.joints):
        raise PcaBlendError(f"root joint {root} is not a joint of clip {clip.name!r}")
    ease_frames = default_ease_frames(clip.frame_time) if ease_frames is None else int(ease_frames)
    drop_frames = default_drop_frames(clip.frame_time) if drop_frames is None else int(drop_frames)
    if ease_frames < 0 or drop_frames < 0:
        raise PcaBlendError(f"ease frames and drop frames must be 0 or more, got {ease_frames} and {drop_frames}")
    for name, value in (("root drop limit", max_root_drop), ("floor allowance", max_sink)):
        if not value >= 0.0:
            raise PcaBlendError(f"the {name} must be 0 or more leg lengths, got {value!r}")
    for foot in feet:
        _check_leg(clip, foot)
    leg_columns = [[_rotation_columns(clip, joint) for joint in (foot.hip, foot.knee, foot.ankle)] for foot in feet]
    shape = (frame_count, len(feet))
    if not feet or frame_count == 0:
        nothing = np.zeros(shape, dtype=bool)
        return FootLock(clip, nothing, np.zeros(frame_count), np.zeros(frame_count), np.full(shape + (3,), np.nan),
                        np.zeros(shape), nothing, ease_frames, drop_frames, root, up, 0, 0, 0)
    leg = min(leg_length(clip.skeleton, foot) for foot in feet)
    floor = ground_levels(clip, feet, up) if floor is None else _checked_floor(floor, feet)
    allowed = max_sink * leg

    positions, orientations = joint_arrays(clip, _leg_joints(feet) + [root])
    plans = _plans(contacts, ease_frames)
    base_clip = base.clip if isinstance(base, BaseFeet) else base
    if base_clip is not None and (base_clip.frame_count != frame_count
                                  or base_clip.skeleton.joint_names != clip.skeleton.joint_names):
        raise PcaBlendError(f"the base clip {base_clip.name!r} does not have the frames and joints of {clip.name!r}")
    if base_clip is not None and not (isinstance(base, BaseFeet) and base.feet == feet):
        base = base_feet(base_clip, feet)
    targets, goals, lift = _planted_poses(clip, positions, orientations, feet, plans, floor, allowed, up_axis,
                                          hold_orientation, base)
    carrier = _root_carrier(clip, orientations, root, feet, up_axis)
    notes = (carrier,) if isinstance(carrier, str) and max_root_drop > 0.0 and contacts.any() else ()
    need = np.zeros(frame_count)
    if not isinstance(carrier, str) and max_root_drop > 0.0:
        need = _drop_needed(positions, feet, contacts, targets, max_root_drop * leg, up_axis)
    drop = upper_envelope(need, drop_frames) if need.any() else need

    motion = clip.motion.copy()
    if not isinstance(carrier, str) and drop.any():
        columns, per_unit = carrier
        motion[:, columns] += drop[:, None] * per_unit
    lowering = -drop[:, None] * up_axis
    ease = np.zeros(shape, dtype=bool)
    unreached = np.zeros(shape, dtype=bool)
    carried = clip.joint_rotations
    for k, (foot, plan) in enumerate(zip(feet, plans)):
        frames, locals_, out_of_reach = _lock_leg(clip, positions, orientations, foot, plan, contacts[:, k],
                                               targets[:, k], goals[:, k] if hold_orientation else None, lowering)
        ease[frames[~contacts[frames, k]], k] = True
        unreached[out_of_reach, k] = True
        _write_leg(motion, leg_columns[k], frames, locals_)
        carried = _carried_leg(carried, (foot.hip, foot.knee, foot.ankle), frames, locals_)
    locked = clip.with_motion(motion, joint_rotations=carried)
    locked = _keep_out_of_floor(locked, feet, leg_columns, contacts, floor, allowed, up_axis, lift)

    return FootLock(
        clip=locked,
        ease=ease,
        root_drop=drop,
        need=need,
        targets=targets,
        lift=lift,
        unreached=unreached,
        ease_frames=ease_frames,
        drop_frames=drop_frames,
        root=root,
        up=up,
        locked_frames=int(np.count_nonzero(contacts)),
        eased_frames=int(np.count_nonzero(ease)),
        unreached_frames=int(np.count_nonzero(unreached)),
        notes=notes,
    )
