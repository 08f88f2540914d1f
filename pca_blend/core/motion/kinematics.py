"""Forward kinematics: global joint positions of a clip, in the file's axes and units."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from ..rotations.euler import axis_rotation, euler_to_matrix
from ..motion.clip import POSITION_CHANNELS, ROTATION_CHANNELS, Clip


def local_rotations(clip: Clip, index: int, motion: np.ndarray | None = None) -> np.ndarray:
    """(F, 3, 3) a joint's local rotation from its rotation channels, composed in file order
    (R = R_c0 @ R_c1 @ R_c2, column vectors); the identity for a joint without any.
    ``motion`` (F, C) replaces the clip's own channel values."""
    motion = clip.motion if motion is None else motion
    joint = clip.skeleton.joints[index]
    rotations = [(column, channel[0]) for column, channel in zip(clip.skeleton.channel_columns(index), joint.channels)
                 if channel in ROTATION_CHANNELS]
    order = "".join(axis for _, axis in rotations)
    if sorted(order) == ["X", "Y", "Z"]:  # the usual three: the product's entries written out at once
        return euler_to_matrix(motion[:, [column for column, _ in rotations]], order)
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
    """
    skeleton = clip.skeleton
    frame_count = clip.frame_count
    needed = range(len(skeleton.joints))
    if joints is not None:
        wanted = set()
        for joint in joints:
            while joint is not None and joint >= 0 and joint not in wanted:
                wanted.add(joint)
                joint = skeleton.joints[joint].parent
        needed = sorted(wanted)
    fill = 0.0 if joints is None else np.nan
    positions = np.full((frame_count, len(skeleton.joints), 3), fill)
    orientations = np.full((frame_count, len(skeleton.joints), 3, 3), fill)
    # Joints come in file (depth-first) order, so a parent is always done before its children.
    for index in needed:
        joint = skeleton.joints[index]
        translation = np.broadcast_to(np.asarray(joint.offset, dtype=float), (frame_count, 3)).copy()
        for column, channel in zip(clip.skeleton.channel_columns(index), joint.channels):
            if channel in POSITION_CHANNELS:
                translation[:, POSITION_CHANNELS.index(channel)] = clip.motion[:, column]
        local = local_rotations(clip, index)
        if joint.parent < 0:
            positions[:, index] = translation
            orientations[:, index] = local
        else:
            parent_orientation = orientations[:, joint.parent]
            positions[:, index] = positions[:, joint.parent] + (parent_orientation @ translation[:, :, None])[:, :, 0]
            orientations[:, index] = parent_orientation @ local
    return positions, orientations
