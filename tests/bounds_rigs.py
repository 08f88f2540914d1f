"""Walks on rigs as large as pca_blend takes: the sample walk with many more joints.

A game rig's face and fingers are joints that move a little on top of the walk; here they
are extra joints under the head, each turning by a few degrees with its own smooth, seeded
oscillation, so that every channel has variance and the PCA sees K ~ 3 x joints channels.
A chain of extra joints gives the deepest nesting; the remaining extra joints hang flat
under the head. The legs and the walk are the sample's, so feet, contacts and cycles are
found as on the sample itself.
"""

from __future__ import annotations

import numpy as np

from pca_blend.core.io.bvh import format_bvh
from pca_blend.core.motion.clip import Clip, Joint, Skeleton

EXTRA_CHANNELS = ("Zrotation", "Xrotation", "Yrotation")


def _depth_of(skeleton: Skeleton, index: int) -> int:
    """Joints from the root down to ``index``, both counted (the root is at depth 1)."""
    count = 1
    while skeleton.joints[index].parent >= 0:
        index = skeleton.joints[index].parent
        count += 1
    return count


def big_rig(walk: Clip, joint_count: int, depth: int | None = None, seed: int = 0,
            amplitude_deg: float = 4.0) -> Clip:
    """``walk`` with joints added under its head until it has ``joint_count`` joints.

    ``depth`` (joints from the root down, the root at depth 1): the extra joints form a
    chain that reaches it, the rest hang flat under the head; None: all hang flat. The
    extra joints follow the head's subtree in file order, so the skeleton stays in
    depth-first order and the walk's own channels keep their columns.
    """
    skeleton = walk.skeleton
    head = skeleton.joint_index("Head")
    extra = joint_count - len(skeleton.joints)
    head_depth = _depth_of(skeleton, head)
    chain = 0 if depth is None else depth - head_depth
    if extra < 0 or chain < 0 or chain > extra:
        raise ValueError(f"cannot build {joint_count} joints {depth} deep on this walk")
    # Insert right after the head's own subtree (the head has no children in the sample, only
    # an End Site), so the new joints are its last children in depth-first order.
    insert_at = head + 1
    while insert_at < len(skeleton.joints) and _depth_of(skeleton, insert_at) > head_depth:
        insert_at += 1
    shift = lambda parent: parent + extra if parent >= insert_at else parent  # noqa: E731
    new_joints: list[Joint] = []
    for index in range(extra):
        in_chain = index < chain
        # A chain link hangs from the link before it; the flat joints from the head.
        parent = insert_at + index - 1 if in_chain and index > 0 else head
        offset = np.array([0.0, 0.5, 0.1]) if in_chain else np.array([0.3 * np.cos(index), 0.2, 0.3 * np.sin(index)])
        new_joints.append(Joint(f"Extra{index:04d}", parent, offset, EXTRA_CHANNELS,
                                np.array([0.0, 0.5, 0.0]) if index == chain - 1 or not in_chain else None))
    before = list(skeleton.joints[:insert_at])
    after = [Joint(j.name, shift(j.parent), j.offset, j.channels, j.end_site) for j in skeleton.joints[insert_at:]]
    if chain:
        head_joint = before[head]
        before[head] = Joint(head_joint.name, head_joint.parent, head_joint.offset, head_joint.channels, None)
    joints = tuple(before + new_joints + after)

    column = sum(len(j.channels) for j in skeleton.joints[:insert_at])
    rng = np.random.default_rng(seed)
    frames = np.arange(walk.frame_count)[:, None]
    period = rng.uniform(20.0, 120.0, (1, 3 * extra))
    phase = rng.uniform(0.0, 2 * np.pi, (1, 3 * extra))
    degrees = amplitude_deg * rng.uniform(0.2, 1.0, (1, 3 * extra)) * np.sin(2 * np.pi * frames / period + phase)
    motion = np.concatenate([walk.motion[:, :column], np.deg2rad(degrees), walk.motion[:, column:]], axis=1)
    return Clip(name=f"{walk.name}_{joint_count}", skeleton=Skeleton(joints), frame_time=walk.frame_time,
                motion=motion, source=walk.source)


def big_rig_text(walk: Clip, joint_count: int, depth: int | None = None, seed: int = 0) -> str:
    """The BVH text of `big_rig`."""
    return format_bvh(big_rig(walk, joint_count, depth, seed))


def nested_hierarchy(depth: int, channels: str = "CHANNELS 3 Zrotation Xrotation Yrotation") -> str:
    """The text of a bare hierarchy of one chain ``depth`` joints deep, with one frame."""
    lines = ["HIERARCHY"]
    for level in range(depth):
        keyword = "ROOT" if level == 0 else "JOINT"
        lines += [f"{keyword} J{level}", "{", "OFFSET 0 1 0", channels]
    lines += ["End Site", "{", "OFFSET 0 1 0", "}"]
    lines += ["}"] * depth
    lines += ["MOTION", "Frames: 1", "Frame Time: 0.04", " ".join(["0"] * (3 * depth))]
    return "\n".join(lines) + "\n"


def flat_hierarchy(joint_count: int) -> str:
    """The text of a bare hierarchy: a root with ``joint_count - 1`` children, one frame."""
    lines = ["HIERARCHY", "ROOT J0", "{", "OFFSET 0 0 0", "CHANNELS 3 Zrotation Xrotation Yrotation"]
    for index in range(1, joint_count):
        lines += [f"JOINT J{index}", "{", "OFFSET 0 1 0", "CHANNELS 3 Zrotation Xrotation Yrotation",
                  "End Site", "{", "OFFSET 0 1 0", "}", "}"]
    lines += ["}", "MOTION", "Frames: 1", "Frame Time: 0.04", " ".join(["0"] * (3 * joint_count))]
    return "\n".join(lines) + "\n"


def many_legs(pairs: int, frame_count: int = 120, seed: int = 0) -> Clip:
    """A creature of ``pairs`` mirrored pairs of legs along a horizontal spine (a centipede):
    every leg hip, knee and ankle with a toe End Site on the ground, each leg swinging with its
    own phase. The shape that gives the feet search the most legs to pair."""
    joints = [Joint("Root", -1, np.zeros(3), ("Xposition", "Yposition", "Zposition") + EXTRA_CHANNELS)]
    spine = 0
    for link in range(pairs):
        # A spine of links in a row would nest as deep as it is long: each link hangs from the
        # root instead, further forward.
        joints.append(Joint(f"Spine{link:03d}", 0, np.array([0.0, 0.0, 8.0 * link]), EXTRA_CHANNELS))
        spine = len(joints) - 1
        for side, x in (("L", 1.0), ("R", -1.0)):
            hip = len(joints)
            joints.append(Joint(f"Hip{side}{link:03d}", spine, np.array([6.0 * x, 0.0, 0.0]), EXTRA_CHANNELS))
            joints.append(Joint(f"Knee{side}{link:03d}", hip, np.array([4.0 * x, -20.0, 0.0]), EXTRA_CHANNELS))
            joints.append(Joint(f"Ankle{side}{link:03d}", hip + 1, np.array([0.0, -20.0, 1.0]), EXTRA_CHANNELS,
                                np.array([0.0, -3.0, 4.0])))
    skeleton = Skeleton(tuple(joints))
    rng = np.random.default_rng(seed)
    frames = np.arange(frame_count)[:, None]
    count = skeleton.channel_count
    phase = rng.uniform(0.0, 2 * np.pi, (1, count))
    motion = np.deg2rad(5.0 * np.sin(2 * np.pi * frames / 40.0 + phase))
    motion[:, 0] = 0.0
    motion[:, 1] = 43.0
    motion[:, 2] = 2.0 * np.arange(frame_count)  # walking along +Z
    motion[:, 3:6] = 0.0
    return Clip(name=f"legs_{pairs}", skeleton=skeleton, frame_time=1 / 30, motion=motion, source=f"legs_{pairs}.bvh")
