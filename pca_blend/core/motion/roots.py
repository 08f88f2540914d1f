"""The hierarchy's top joint, the joint that carries a clip's travel, and walking the tree.

The top joint is the file's ROOT. The motion root is the joint whose position channels
carry the travel: the top joint on most rigs, but some keep a still top joint and move a
child (``joint_Root`` -> ``Hips``, as the Bandai Namco dataset does). Facing, the root path,
the foot lock's root drop and the preview belong on the motion root, not the top joint.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import PcaBlendError
from .clip import POSITION_CHANNELS, Clip, Skeleton
from .rest import skeleton_size

# A position channel moves when its values span more than this fraction of the skeleton's
# size: far above the rounding of files that repeat the OFFSET in every frame (CMU 142: 0),
# far below a step or a hip bob (several per cent).
MOVE_FRACTION = 1e-3


def top_joint(skeleton: Skeleton) -> int:
    """Index of the top joint: the first joint without a parent (a BVH file's ROOT)."""
    for index, joint in enumerate(skeleton.joints):
        if joint.parent < 0:
            return index
    raise PcaBlendError("the skeleton has no top joint (every joint has a parent)")


def ancestors(skeleton: Skeleton, index: int) -> list[int]:
    """Parent, grandparent, ... of a joint, up to and including the top joint."""
    chain = []
    parent = skeleton.joints[index].parent
    while parent >= 0:
        chain.append(parent)
        parent = skeleton.joints[parent].parent
    return chain


def children(skeleton: Skeleton, index: int) -> list[int]:
    """The joints whose parent is ``index``, in file order."""
    return list(skeleton.children_of(index))


def depth(skeleton: Skeleton, index: int) -> int:
    """Number of ancestors of a joint: 0 for the top joint."""
    return skeleton.depth_of(index)


def common_ancestor(skeleton: Skeleton, first: int, second: int) -> int:
    """The deepest joint that is ``first`` or one of its ancestors and ``second`` or one of
    its ancestors (-1 if they lie in different trees)."""
    above_first = [first] + ancestors(skeleton, first)
    above_second = set([second] + ancestors(skeleton, second))
    return next((joint for joint in above_first if joint in above_second), -1)


def _moving_joints(clip: Clip) -> set[str]:
    """Names of the joints of a clip whose position channels move."""
    skeleton = clip.skeleton
    threshold = MOVE_FRACTION * skeleton_size(skeleton)
    moving = set()
    for index, joint in enumerate(skeleton.joints):
        columns = [column for column, channel in zip(skeleton.channel_columns(index), joint.channels)
                   if channel in POSITION_CHANNELS]
        if columns and clip.frame_count and np.ptp(clip.motion[:, columns], axis=0).max() > threshold:
            moving.add(joint.name)
    return moving


def motion_root(clips: Sequence[Clip]) -> str:
    """Name of the joint that carries the clips' travel.

    The shallowest joint whose position channels move (by more than MOVE_FRACTION of the
    skeleton's size) in any of the clips; among joints equally deep, the first in the
    first clip's order. With none, the top joint of the first clip. Joints are matched by
    name (the clips may list them in different orders; they share one layout).
    """
    if not clips:
        raise PcaBlendError("the motion root needs at least one clip")
    moving = set().union(*(_moving_joints(clip) for clip in clips))
    skeleton = clips[0].skeleton
    candidates = [index for index, joint in enumerate(skeleton.joints) if joint.name in moving]
    if not candidates:
        return skeleton.joints[top_joint(skeleton)].name
    shallowest = min(candidates, key=lambda index: depth(skeleton, index))
    return skeleton.joints[shallowest].name
