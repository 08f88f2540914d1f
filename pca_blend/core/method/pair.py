"""Two clips made comparable for the analysis, and a blend's rows made into a clip again.

`prepare_pair` checks the skeletons, splits each clip's heading off at its motion root,
repairs single-frame capture spikes, keeps Euler channels continuous and B on A's branch,
pairs the frames (`align`) and gives the rows of the chosen rotation space (`spaces`):
the frames the PCA is fitted to, and both clips on the base clip's own frames. `result_clip`
turns rows of a blend back into a clip with the base's timeline, root path, hierarchy and
heading.
"""

from __future__ import annotations

import functools
import operator
from dataclasses import dataclass, field

import numpy as np

from ..align.dtw import rotation_features
from ..align.modes import ALIGN_MODES, DTW_BAND_SECONDS, Pairing, Timeline, align as align_frames
from ..blas import on_one_blas_thread
from ..errors import PcaBlendError
from ..motion.clip import MAX_VALUE, Clip, JointRotations, check_frame_time, check_skeleton_bounds
from ..gait.contacts import detect_contacts
from ..gait.cycles import find_cycles
from ..gait.feet import Foot, find_feet, gait_pair
from ..motion.axes import UP_AXES, find_up_axis
from ..motion.roots import motion_root
from ..motion.skeletons import check_same_layout, rotation_columns_matching
from ..rotations.continuity import EulerRepair, make_continuous, match_branch, stabilise_pair
from ..rotations.euler import align_branch, unwrap
from ..rotations.conditioning import euler_warnings
from ..rotations.spikes import find_spikes, repair_channel_spikes, repair_spikes, spikes_by_joint
from .heading import apply_heading, remove_heading
from .spaces import DEFAULT_SPACE, SPACES, EulerSpace, Layout, Poses, TangentSpace, joints_taken_from, layout_of, \
    nearest_angles, poses_from_angles, rows_taken_from, sample_poses

BASES = ("a", "b")
DEFAULT_BASE = "b"  # as in the paper: the result takes B's root translation
DEFAULT_ALIGN = "cycle"  # measured best on the real walking pairs: README, "Which alignment, measured"


@dataclass(frozen=True)
class Facing:
    """Where the heading was split off, and the base clip's heading the result takes."""

    root: str  # the motion root: the joint whose turn about the vertical is the heading
    up: str  # 'y' or 'z'
    base_headings: np.ndarray  # (F_base,) radians


@dataclass(frozen=True)
class Gait:
    """One clip's feet (the same legs in both clips, matched by name) and where they stand."""

    feet: tuple[Foot, ...]
    contacts: np.ndarray  # (F, feet) bool
    pair: tuple[int, int]  # the (left, right) feet whose heel strikes delimit gait cycles

    @property
    def pair_contacts(self) -> np.ndarray:
        return self.contacts[:, list(self.pair)]


@dataclass(frozen=True)
class PreparedPair:
    """Two clips made comparable, their frames paired, their rows in one rotation space."""

    clip_a: Clip
    clip_b: Clip
    base: str
    space: EulerSpace | TangentSpace
    pairing: Pairing
    fit_a: np.ndarray  # (N, K) rows of A the PCA is fitted to
    fit_b: np.ndarray  # (N, K) rows of B, paired with fit_a
    a_on_base: np.ndarray  # (F_base, K) A on the base clip's frames
    b_on_base: np.ndarray  # (F_base, K) B on the base clip's frames
    a_all: np.ndarray  # (F_a, K) every frame of A (the joint limits keep to their range)
    b_all: np.ndarray  # (F_b, K) every frame of B
    b_columns: np.ndarray  # B's rotation columns (motion indices) in A's column order
    up: str
    motion_root: str
    facing: Facing | None  # None: headings blended as they are (the paper's literal way)
    gaits: tuple[Gait | None, Gait | None] = (None, None)  # A's and B's feet, None where none were found
    euler_repairs: tuple[str, ...] = ()  # channels whose Euler triples were switched near gimbal lock
    euler_warnings: tuple[str, ...] = ()  # ill-conditioned Euler channels (euler space)
    input_spikes: tuple[dict, ...] = ()  # single-frame capture spikes repaired for the analysis
    notes: tuple[str, ...] = field(default=())  # lines for the user: fallbacks, warnings, repairs

    @property
    def layout(self) -> Layout:
        return self.space.layout

    @property
    def frame_count(self) -> int:
        return self.pairing.frame_count

    @property
    def base_gait(self) -> Gait | None:
        return self.gaits[0] if self.base == "a" else self.gaits[1]

    @property
    def base_clip(self) -> Clip:
        return self.clip_a if self.base == "a" else self.clip_b

    @property
    def other_clip(self) -> Clip:
        return self.clip_b if self.base == "a" else self.clip_a

    @property
    def base_columns(self) -> np.ndarray:
        """The base clip's rotation columns (motion indices) in A's column order."""
        return self.clip_a.skeleton.rotation_columns() if self.base == "a" else self.b_columns

    @functools.cached_property
    def base_angles(self) -> np.ndarray:
        """(F_base, K) the base clip's own rotation channels in A's column order, unwrapped:
        the branches a result keeps to (`result_clip`), made once (read-only)."""
        angles = unwrap(self.base_clip.motion[:, self.base_columns])
        angles.flags.writeable = False
        return angles

    @property
    def channel_labels(self) -> list[str]:
        return list(self.space.coordinate_labels())


def _check_clip(clip: Clip, label: str) -> None:
    where = clip.source or clip.name
    check_skeleton_bounds(clip.skeleton, f"clip {label} ({where})")
    if clip.frame_count < 2:
        count = clip.frame_count
        raise PcaBlendError(f"clip {label} ({where}) has {count} frame{'' if count == 1 else 's'}; "
                            "a blend needs at least 2")
    if clip.skeleton.rotation_columns().size == 0:
        raise PcaBlendError(f"clip {label} ({where}) has no rotation channels to analyse")
    check_frame_time(clip)
    if not np.isfinite(clip.motion).all():
        raise PcaBlendError(f"clip {label} ({where}) holds values that are not finite numbers")


def check_request(base: str, align: str, space: str, frame_count) -> int | None:
    """The settings every blend checks before any work; the frame count as an int."""
    if base not in BASES:
        raise PcaBlendError(f"base must be 'a' or 'b', got {base!r}")
    if align not in ALIGN_MODES:
        raise PcaBlendError(f"unknown alignment mode {align!r}; choose from {', '.join(ALIGN_MODES)}")
    if space not in SPACES:
        raise PcaBlendError(f"unknown rotation space {space!r}; choose from {', '.join(SPACES)}")
    if frame_count is None:
        return None
    try:
        frame_count = operator.index(frame_count)
    except TypeError:
        raise PcaBlendError(f"the frame count must be a whole number, got {frame_count!r}") from None
    if frame_count < 2:
        raise PcaBlendError(f"the analysis needs at least 2 frames, got frame count {frame_count}")
    return frame_count


def _timeline(clip: Clip, label: str, poses: Poses, layout: Layout, gait: Gait | None, why: str) -> Timeline:
    def cycles():
        if gait is None:
            raise PcaBlendError(why)
        return find_cycles(clip, gait.pair_contacts)

    return Timeline(label, clip.source or clip.name, clip.frame_count, clip.frame_time, cycles=cycles,
                    features=lambda: rotation_features(poses.rotations, poses.angles[:, layout.single_columns]))


def _up_axis(clip_a: Clip, clip_b: Clip, base: str, up: str | None, notes: list[str]) -> str:
    """The up axis given, or found from the base clip's skeleton (said if the other's differs)."""
    if up is not None:
        if up not in UP_AXES:
            raise PcaBlendError(f"the up axis must be one of {', '.join(UP_AXES)}, got {up!r}")
        return up
    found = {label: find_up_axis(clip.skeleton) for label, clip in (("a", clip_a), ("b", clip_b))}
    if found["a"] != found["b"]:
        notes.append(f"A's skeleton stands {found['a'].upper()}-up and B's {found['b'].upper()}-up; the base's "
                     f"{found[base].upper()} is used for both (give --up to choose)")
    return found[base]


def _gaits(clips: tuple[Clip, Clip], base: str, up: str, names, notes: list[str]) -> tuple[tuple, str]:
    """Each clip's feet and contacts, the feet found on the base's skeleton (or named by the
    user) and matched by ankle name in the other; (None, None) and why, when there are none."""
    base_clip = clips[0] if base == "a" else clips[1]
    if names is not None:  # the user's feet: a name that fits no leg is an error, not a skip
        find_feet(base_clip.skeleton, up, names)
    try:
        feet = find_feet(base_clip.skeleton, up, names)
        ankles = [base_clip.skeleton.joints[foot.ankle].name for foot in feet]
        gaits = []
        for clip in clips:
            own = find_feet(clip.skeleton, up, ankles)
            pair = gait_pair(own, clip.skeleton) if len(own) >= 2 else (0, 0)
            gaits.append(Gait(own, detect_contacts(clip, own, up), pair))
    except PcaBlendError as error:
        why = f"no feet to find contacts with: {error}"
        notes.append(f"{why}; gait cycles and the foot lock are skipped")
        return (None, None), why
    return tuple(gaits), ""


@on_one_blas_thread
def prepare_pair(
    clip_a: Clip, clip_b: Clip, *, base: str = DEFAULT_BASE, frame_count: int | None = None,
    align: str = DEFAULT_ALIGN, align_facing: bool = True, space: str = DEFAULT_SPACE, up: str | None = None,
    feet: tuple[str, ...] | None = None, still_a: tuple[str, ...] = (), still_b: tuple[str, ...] = (),
    dtw_band: float | None = DTW_BAND_SECONDS,
) -> PreparedPair:
    """Check the skeletons, pair the two clips' frames and give their rows in ``space``.

    ``up`` ('y' or 'z') overrides the up axis found from the skeleton, ``feet`` (ankle joint
    names) the feet found from its shape. ``still_a``/``still_b`` name joints A's or B's
    source does not animate (an action without curves for them): where only one clip
    animates a joint, the other takes its paired rotations, so the blend keeps that motion
    instead of halving it towards the rest pose. ``dtw_band`` is the time warp's band in
    seconds (``align='dtw'``; None: no band)."""
    frame_count = check_request(base, align, space, frame_count)
    _check_clip(clip_a, "A")
    _check_clip(clip_b, "B")
    check_same_layout(clip_a, clip_b)
    layout = layout_of(clip_a.skeleton)
    b_columns = rotation_columns_matching(clip_a, clip_b)
    notes: list[str] = []
    up = _up_axis(clip_a, clip_b, base, up, notes)
    root = motion_root([clip_a, clip_b])
    gaits, no_feet = _gaits((clip_a, clip_b), base, up, feet, notes)

    work_a, work_b = clip_a, clip_b
    facing = None
    if align_facing:
        if layout.joint_index(root) is None:
            notes.append(f"facing not aligned: the motion root '{root}' has no three rotation channels "
                         "to carry a heading; headings are blended as they are")
        else:
            # Frame by frame, before any resampling: blend the turn-free rest, so that (eq9
            # above all) the heading both clips share is not added twice.
            work_a, heading_a = remove_heading(clip_a, root, up)
            work_b, heading_b = remove_heading(clip_b, root, up)
            facing = Facing(root, up, heading_a if base == "a" else heading_b)
    poses, spikes, repair = _analysis_poses(layout, (clip_a, clip_b), (work_a.rotations, work_b.motion[:, b_columns]),
                                            notes)
    del work_a, work_b  # only their poses are needed from here (a long clip's copies are large)
    warnings = _euler_warnings(layout, poses) if space == "euler" else []
    notes.extend(warnings)

    pairing = align_frames(align, _timeline(clip_a, "A", poses[0], layout, gaits[0], no_feet),
                           _timeline(clip_b, "B", poses[1], layout, gaits[1], no_feet), base, frame_count,
                           dtw_band=dtw_band)
    notes.extend(pairing.warnings)

    slerp = space == "tangent"
    # In the tangent space the encode replaces the sampled joints' Euler triples: not found.
    fit_a = sample_poses(layout, poses[0], pairing.fit_a, cyclic=pairing.cyclic_a, slerp=slerp, euler=not slerp)
    fit_b = sample_poses(layout, poses[1], pairing.fit_b, cyclic=pairing.cyclic_b, slerp=slerp, euler=not slerp)
    from_b, from_a = set(still_a) - set(still_b), set(still_b) - set(still_a)
    if from_b or from_a:
        fit_a = joints_taken_from(layout, fit_a, fit_b, from_b)
        fit_b = joints_taken_from(layout, fit_b, fit_a, from_a)
    rotation_space = TangentSpace.fit(layout, fit_a, fit_b) if space == "tangent" else EulerSpace(layout)
    encode = rotation_space.encode
    # Each set of rows as soon as its poses are sampled, so that few are held at once; the
    # base clip's own rows serve both as its every frame and as itself on its frames.
    fit_rows = (encode(fit_a), encode(fit_b))
    del fit_a, fit_b
    a_all, b_all = encode(poses[0]), encode(poses[1])
    other = poses[1] if base == "a" else poses[0]
    del poses
    other_on_base = encode(sample_poses(layout, other, pairing.other_positions, cyclic=pairing.cyclic_other,
                                        slerp=slerp, euler=not slerp))
    del other
    a_on_base, b_on_base = (a_all, other_on_base) if base == "a" else (other_on_base, b_all)
    if from_b or from_a:  # a joint's coordinates are its own columns: taken as the poses were above
        a_on_base = rows_taken_from(layout, a_on_base, b_on_base, from_b)
        b_on_base = rows_taken_from(layout, b_on_base, a_on_base, from_a)
    return PreparedPair(
        clip_a, clip_b, base, rotation_space, pairing, *fit_rows, a_on_base, b_on_base, a_all, b_all, b_columns,
        up, root, facing, tuple(gaits), euler_repairs=tuple(repair.labels), euler_warnings=tuple(warnings),
        input_spikes=tuple(spikes), notes=tuple(notes),
    )


def _analysis_poses(layout: Layout, clips: tuple[Clip, Clip], rotations: tuple[np.ndarray, np.ndarray],
                    notes: list[str]) -> tuple[list[Poses], list[dict], EulerRepair]:
    """Both clips' poses as the analysis reads them, from their (F, K) rotation channels in A's
    column order: unwrapped, single-frame capture spikes repaired (said in ``notes``), Euler
    triples continuous along time and B's on A's branch; the spikes found and the triples
    repaired."""
    poses, spikes = [], []
    for label, clip, values in (("A", clips[0], rotations[0]), ("B", clips[1], rotations[1])):
        repaired, found = _repair_spikes(layout, poses_from_angles(layout, unwrap(values)))
        poses.append(repaired)
        for joint, frames in found.items():
            spikes.append({"clip": label, "joint": joint, "frames": frames})
            shown = ", ".join(str(f) for f in frames[:8]) + (" ..." if len(frames) > 8 else "")
            notes.append(f"{label} ({clip.source or clip.name}): joint '{joint}' flips for single frames at "
                         f"{shown} (capture glitches): the analysis uses the neighbouring frames' midpoint there")
    stable_a, stable_b, repair = stabilise_pair(poses[0].angles, poses[1].angles, clips[0].skeleton.rotation_triples())
    return [Poses(stable_a, poses[0].rotations), Poses(stable_b, poses[1].rotations)], spikes, repair


def _repair_spikes(layout: Layout, poses: Poses) -> tuple[Poses, dict[str, list[int]]]:
    """Poses with single-frame capture spikes replaced by their neighbours' midpoint, and the
    frames repaired per joint (`rotations.spikes`)."""
    found = find_spikes(poses.rotations)
    any_found = bool(found.any())
    if not any_found and not layout.single_columns.size:
        return poses, {}  # nothing to repair: no copies
    rotations = repair_spikes(poses.rotations, found)[0] if any_found else poses.rotations  # no copy for none
    angles = poses.angles.copy()
    if any_found:
        frames = np.flatnonzero(found.any(axis=1))  # never the first: a spike has two neighbours
        angles[frames] = nearest_angles(layout, rotations[frames], angles[frames - 1])
    by_joint = spikes_by_joint(found, list(layout.joints))
    if layout.single_columns.size:
        singles, channel_found = repair_channel_spikes(angles[:, layout.single_columns])
        angles[:, layout.single_columns] = singles
        labels = [layout.labels[c].rsplit(".", 1)[0] for c in layout.single_columns]
        for joint, frames in spikes_by_joint(channel_found, labels).items():
            by_joint[joint] = sorted(set(by_joint.get(joint, [])) | set(frames))
    if not by_joint:
        return poses, {}
    return Poses(angles, rotations), by_joint


def _euler_warnings(layout: Layout, poses: list[Poses]) -> list[str]:
    """Ill-conditioned Euler channels over both clips (`rotations.conditioning`)."""
    both = np.concatenate([p.angles for p in poses], axis=0)
    joints = [(name, order, both[:, columns]) for name, order, columns in zip(layout.joints, layout.orders,
                                                                              layout.triple_columns)]
    joints += [(layout.labels[c].rsplit(".", 1)[0], layout.labels[c].rsplit(".", 1)[1][0], both[:, [c]])
               for c in layout.single_columns]
    return euler_warnings(joints)


def rows_columns(pair: PreparedPair, joints) -> np.ndarray:
    """The columns of the rows (A's order, sorted) that hold the rotation channels of the
    base clip's ``joints`` (joint indices)."""
    skeleton = pair.base_clip.skeleton
    motion_columns = [column for joint in joints for column in skeleton.joint_rotation_columns(joint)]
    return np.flatnonzero(np.isin(pair.base_columns, motion_columns))


@dataclass(frozen=True)
class _Part:
    """Some joints of a pair's rows: their columns (sorted) and a space of theirs alone, whose
    rows are those columns (each joint is made and read on its own, so a part's clip channels
    are the whole rows' there)."""

    columns: np.ndarray
    space: EulerSpace | TangentSpace


def _part(pair: PreparedPair, columns) -> _Part | None:
    """The joints of the rows' ``columns``, whole; None where they turn the motion root or a
    joint above it (the heading is put on the root from every joint above it: the whole clip
    is made then)."""
    layout = pair.layout
    wanted = np.zeros(layout.channel_count, dtype=bool)
    wanted[np.asarray(columns, dtype=int)] = True
    triples = np.flatnonzero(wanted[layout.triple_columns].any(axis=1))
    singles = layout.single_columns[wanted[layout.single_columns]]
    whole = np.sort(np.concatenate([layout.triple_columns[triples].ravel(), singles]))
    if pair.facing is not None:
        skeleton = pair.base_clip.skeleton
        chain, joint = [], skeleton.joint_index(pair.facing.root)
        while joint >= 0:
            chain.extend(skeleton.joint_rotation_columns(joint))
            joint = skeleton.joints[joint].parent
        if np.isin(pair.base_columns[whole], chain).any():
            return None
    part = Layout(tuple(layout.labels[c] for c in whole), tuple(layout.joints[t] for t in triples),
                  tuple(layout.orders[t] for t in triples),
                  np.searchsorted(whole, layout.triple_columns[triples]).reshape(-1, 3),
                  np.searchsorted(whole, singles))
    space = TangentSpace(part, pair.space.means[triples]) if isinstance(pair.space, TangentSpace) else EulerSpace(part)
    return _Part(whole, space)


def result_clip(pair: PreparedPair, rows: np.ndarray, name: str, template: Clip | None = None,
                columns=None) -> Clip:
    """The base clip with a blend's rows as its rotations: its timeline, root path, hierarchy
    and heading; every joint's Euler channels continuous along time and on the branch (and
    kind of triple) nearest the base's own. ``template`` (a clip of the base's frames, e.g.
    one whose root the foot lock lowered) gives the position channels instead of the base.

    With ``columns`` (of the rows), only the joints they belong to are made from ``rows``
    (the joints a clean-up step changed), every other channel is the template's: the
    template must be a clip made from these rows elsewhere."""
    part = None if columns is None or template is None else _part(pair, columns)
    space, motion_columns = pair.space, pair.base_columns
    if part is not None:
        space, motion_columns, rows = part.space, motion_columns[part.columns], rows[:, part.columns]
    layout = space.layout
    poses = space.decode(rows)
    base_clip = pair.base_clip
    own = pair.base_angles if part is None else pair.base_angles[:, part.columns]
    # The Euler space's decode gives the rows themselves: those are not written over.
    angles = poses.angles.copy() if np.may_share_memory(poses.angles, rows) else poses.angles
    # The tangent space's decode makes each joint's channels continuous already (make_continuous).
    continuous = isinstance(space, TangentSpace)
    for order in set(layout.orders):  # the joints of one order together: (F, J, 3)
        triples = layout.triple_columns[[j for j, o in enumerate(layout.orders) if o == order]]
        joint_angles = angles[:, triples] if continuous else make_continuous(angles[:, triples], order)
        angles[:, triples] = match_branch(own[:, triples], joint_angles)[0]
    if layout.single_columns.size:
        angles[:, layout.single_columns] = align_branch(own[:, layout.single_columns], angles[:, layout.single_columns])
    motion = (base_clip if template is None else template).motion.copy()
    motion[:, motion_columns] = angles
    # The decoded rotations go along with the clip (`Clip.joint_rotations`): forward
    # kinematics and the bake need not turn these channels back into matrices.
    decoded = {base_clip.skeleton.joint_index(joint): poses.rotations[:, t] for t, joint in enumerate(layout.joints)}
    kept = None if template is None or part is None else template.joint_rotations
    carried = JointRotations(decoded) if kept is None else kept.updated(decoded)
    clip = base_clip.with_motion(motion, name=name, source="", joint_rotations=carried)
    if pair.facing is not None and part is None:
        facing = pair.facing
        # The base's own root values as reference, so the result stays on the file's Euler branch.
        reference = base_clip.motion[:, base_clip.skeleton.joint_rotation_columns(
            base_clip.skeleton.joint_index(facing.root))]
        clip = apply_heading(clip, facing.base_headings, facing.root, facing.up, reference=reference)
    return _within_value_limit(clip, None if part is None else motion_columns)


def _within_value_limit(clip: Clip, columns: np.ndarray | None = None) -> Clip:
    """The clip with rotation channels that run past ±MAX_VALUE degrees (an input near the
    limit, the result on its branch a fraction of a turn further) moved back by whole turns:
    the same rotations, in the range a file holds. Only ``columns`` (motion columns of
    rotation channels) if given."""
    columns = clip.skeleton.rotation_columns() if columns is None else columns
    angles = clip.motion[:, columns]
    if not angles.size:
        return clip
    over = np.abs(angles).max(axis=0) > np.deg2rad(MAX_VALUE)
    if not over.any():
        return clip
    centre = 0.5 * (angles[:, over].max(axis=0) + angles[:, over].min(axis=0))
    motion = clip.motion.copy()
    motion[:, columns[over]] -= 2 * np.pi * np.round(centre / (2 * np.pi))
    return clip.with_motion(motion, joint_rotations=clip.joint_rotations)  # whole turns: the same rotations


def analysed_poses(pair: PreparedPair, clip: Clip) -> Poses:
    """A result clip's rotations as the analysis sees them: the base's heading taken off the
    motion root, channels in A's column order (for figures of the cleaned result)."""
    if pair.facing is not None:
        facing = pair.facing
        clip = apply_heading(clip, -facing.base_headings, facing.root, facing.up)
    return poses_from_angles(pair.layout, unwrap(clip.motion[:, pair.base_columns]))


def result_rows(pair: PreparedPair, clip: Clip, columns=None) -> np.ndarray:
    """A result clip's rows as the analysis sees them (`analysed_poses`, encoded); only the
    rows' ``columns`` (sorted) if given, read off those joints alone where they do not turn
    the heading."""
    part = None if columns is None else _part(pair, columns)
    if part is None:
        rows = pair.space.encode(analysed_poses(pair, clip))
        return rows if columns is None else rows[:, columns]
    angles = unwrap(clip.motion[:, pair.base_columns[part.columns]])
    rows = part.space.encode(_part_poses(clip, part, angles))
    return rows[:, np.searchsorted(part.columns, columns)]


def _part_poses(clip: Clip, part: _Part, angles: np.ndarray) -> Poses:
    """The part's poses of ``clip`` (its channels ``angles``): for a tangent space's encode the
    rotations the clip carries for the part's joints (`Clip.joint_rotations`) where it
    carries them all, else those of the channels."""
    layout = part.space.layout
    if isinstance(part.space, TangentSpace) and layout.joints:
        known = [clip.known_rotations(clip.skeleton.joint_index(joint)) for joint in layout.joints]
        if all(matrices is not None for matrices in known):
            return Poses(angles, np.stack(known, axis=1))
    return poses_from_angles(layout, angles)
