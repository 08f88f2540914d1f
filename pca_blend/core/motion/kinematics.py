"""Forward kinematics: global joint positions of a clip, in the file's axes and units."""

from __future__ import annotations

import weakref
import zlib
from collections import OrderedDict
from collections.abc import Iterable

import numpy as np

from ..rotations.blocks import blocks
from ..rotations.euler import axis_rotation, euler_to_matrix
from ..motion.clip import POSITION_CHANNELS, ROTATION_CHANNELS, Clip


def euler_channels(clip: Clip, index: int) -> tuple[list[int], str] | None:
    """A joint's three rotation columns and their order (file order, e.g. 'ZXY') where it
    has the usual three (one about each axis), else None."""
    joint = clip.skeleton.joints[index]
    rotations = [(column, channel[0]) for column, channel in zip(clip.skeleton.channel_columns(index), joint.channels)
                 if channel in ROTATION_CHANNELS]
    order = "".join(axis for _, axis in rotations)
    return ([column for column, _ in rotations], order) if sorted(order) == ["X", "Y", "Z"] else None


def local_rotations(clip: Clip, index: int, motion: np.ndarray | None = None) -> np.ndarray:
    """(F, 3, 3) a joint's local rotation from its rotation channels, composed in file order
    (R = R_c0 @ R_c1 @ R_c2, column vectors); the identity for a joint without any.
    ``motion`` (F, C) replaces the clip's own channel values; without it, rotations the clip
    carries for the joint (`Clip.known_rotations`, read-only) are returned as they are."""
    if motion is None:
        known = clip.known_rotations(index)
        if known is not None:
            return known
    motion = clip.motion if motion is None else motion
    joint = clip.skeleton.joints[index]
    usual = euler_channels(clip, index)
    if usual is not None:  # the usual three: the product's entries written out at once
        return euler_to_matrix(motion[:, usual[0]], usual[1])
    rotations = [(column, channel[0]) for column, channel in zip(clip.skeleton.channel_columns(index), joint.channels)
                 if channel in ROTATION_CHANNELS]
    local = np.broadcast_to(np.eye(3), (motion.shape[0], 3, 3)).copy()
    for column, axis in rotations:
        local = local @ axis_rotation(motion[:, column], axis)
    return local


def parent_orientations(clip: Clip, index: int, motion: np.ndarray | None = None) -> np.ndarray:
    """(F, 3, 3) the global orientation of a joint's parent: the product of its ancestors'
    local rotations, top joint first (the identity for a top joint)."""
    motion = clip.motion if motion is None else motion
    chain = []
    parent = clip.skeleton.joints[index].parent
    while parent >= 0:
        chain.append(parent)
        parent = clip.skeleton.joints[parent].parent
    orientation = np.broadcast_to(np.eye(3), (motion.shape[0], 3, 3)).copy()
    for joint in reversed(chain):
        orientation = orientation @ local_rotations(clip, joint, motion)
    return orientation


def joint_transforms(clip: Clip, joints: Iterable[int | None] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Global positions (F, J, 3) and orientations (F, J, 3, 3) of every joint, or only of
    ``joints`` and their ancestors (the others NaN: a rig of thousands of joints has a few
    that the feet need; None entries are skipped).

    A joint's local translation is its OFFSET, except that position channels, where a joint
    has them, replace the matching OFFSET component (BVH semantics: the root's channels are
    its position; CMU 142_* files repeat the OFFSET in every joint's position channels).
    Rotation channels compose in file order (R = R_c0 @ R_c1 @ R_c2, column vectors).

    Each joint of a clip is computed once (`_memo`): alignment, clean-up and figures ask for
    the same clips' feet, legs and root many times in one blend.
    """
    known = joint_frames(clip, joints)
    count = len(clip.skeleton.joints)
    positions = np.empty((clip.frame_count, count, 3))
    orientations = np.empty((clip.frame_count, count, 3, 3))
    for index in range(count):  # each entry written once, a joint at a time (no pass over the whole first)
        if index in known:
            positions[:, index], orientations[:, index] = known[index]
        else:
            positions[:, index], orientations[:, index] = np.nan, np.nan
    return positions, orientations


def joint_frames(clip: Clip, joints: Iterable[int | None] | None = None) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Joint index -> global position (F, 3) and orientation (F, 3, 3) of ``joints`` and their
    ancestors (every joint for None; None entries skipped), as `joint_transforms` has them,
    without its (F, J, ...) arrays: read-only arrays of the memo, one joint each."""
    skeleton = clip.skeleton
    needed = range(len(skeleton.joints))
    if joints is not None:
        wanted = set()
        for joint in joints:
            while joint is not None and joint >= 0 and joint not in wanted:
                wanted.add(joint)
                joint = skeleton.joints[joint].parent
        needed = sorted(wanted)
    known = _memo.joints_of(clip)
    # Joints come in file (depth-first) order, so a parent is always done before its children.
    for index in needed:
        if index not in known:
            known[index] = _joint_transform(clip, index, known.get(skeleton.joints[index].parent))
            _memo.added(clip, known[index])
    return {index: known[index] for index in needed}


class JointArrays:
    """One part of `joint_frames` (0: positions, 1: orientations) indexed as `joint_transforms`'
    (F, J, ...) arrays are, ``array[frames, joint]`` for one joint index, without making them:
    read-only views of the memo (a joint not asked for is a KeyError, not NaN)."""

    __slots__ = ("_frames", "_part")

    def __init__(self, frames: dict[int, tuple[np.ndarray, np.ndarray]], part: int) -> None:
        self._frames, self._part = frames, part

    def __getitem__(self, key):
        rows, joint = key
        return self._frames[joint][self._part][rows]


def joint_arrays(clip: Clip, joints: Iterable[int | None] | None = None) -> tuple[JointArrays, JointArrays]:
    """`joint_transforms`' positions and orientations as `JointArrays` over `joint_frames`."""
    frames = joint_frames(clip, joints)
    return JointArrays(frames, 0), JointArrays(frames, 1)


def _joint_transform(clip: Clip, index: int, parent: tuple[np.ndarray, np.ndarray] | None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """(F, 3) global position and (F, 3, 3) orientation of one joint from its parent's
    (read-only: the memo keeps them), a block of frames at a time."""
    joint = clip.skeleton.joints[index]
    translation = np.broadcast_to(np.asarray(joint.offset, dtype=float), (clip.frame_count, 3)).copy()
    for column, channel in zip(clip.skeleton.channel_columns(index), joint.channels):
        if channel in POSITION_CHANNELS:
            translation[:, POSITION_CHANNELS.index(channel)] = clip.motion[:, column]
    local = local_rotations(clip, index)
    carried = local is clip.known_rotations(index)  # the clip's own: not written over
    if parent is not None:
        parent_position, parent_orientation = parent
        orientation = np.empty(local.shape) if carried else local
        for part in blocks(clip.frame_count):
            translation[part] = parent_position[part] + (parent_orientation[part] @ translation[part, :, None])[:, :, 0]
            orientation[part] = parent_orientation[part] @ local[part]
        local = orientation
    translation.setflags(write=False)
    local.setflags(write=False)
    return translation, local


class _Memo:
    """The joints already computed of the last few clips, by clip identity (the motion array
    and skeleton themselves, and a checksum of the motion, so that a clip whose values were
    changed in place is computed again); at most MEMO_BYTES are kept, the oldest clips go first."""

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self.held = 0  # bytes of all entries' joints
        # key -> [motion ref, skeleton, crc, joints, bytes, ref of the rotations the clip carries]
        self.entries: OrderedDict[tuple[int, int, int], list] = OrderedDict()

    @staticmethod
    def _key(clip: Clip) -> tuple[int, int, int]:
        # The rotations a clip carries count too: a copy of its motion without them is
        # computed from the channels (the same to rounding, not bit for bit).
        return id(clip.motion), id(clip.skeleton), id(clip.joint_rotations)

    def joints_of(self, clip: Clip) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        motion = np.ascontiguousarray(clip.motion)
        key = self._key(clip)
        checksum = zlib.crc32(motion.view(np.uint8).reshape(-1)) if motion.size else 0
        entry = self.entries.get(key)
        if (entry is not None and entry[0]() is clip.motion and entry[1] is clip.skeleton and entry[2] == checksum
                and entry[5]() is clip.joint_rotations):
            self.entries.move_to_end(key)
            return entry[3]
        try:
            reference = weakref.ref(clip.motion)
        except TypeError:  # not an array that takes weak references: not kept
            return {}
        carried = clip.joint_rotations
        carried_reference = (lambda: None) if carried is None else weakref.ref(carried)
        joints: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        stale = self.entries.pop(key, None)  # the same ids, other contents: computed again
        if stale is not None:
            self.held -= stale[4]
        self.entries[key] = [reference, clip.skeleton, checksum, joints, 0, carried_reference]
        return joints

    def added(self, clip: Clip, transform: tuple[np.ndarray, np.ndarray]) -> None:
        key = self._key(clip)
        entry = self.entries.get(key)
        if entry is None:
            return
        added = sum(array.nbytes for array in transform)
        entry[4] += added
        self.held += added
        while len(self.entries) > 1 and self.held > self.limit:
            self.held -= self.entries.popitem(last=False)[1][4]
        if entry[4] > self.limit and self.entries.pop(key, None) is not None:  # one clip larger than the whole memo
            self.held -= entry[4]


MEMO_BYTES = 192 << 20
_memo = _Memo(MEMO_BYTES)
