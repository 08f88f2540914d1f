"""Awkward variants of a clip with the same motion: other rotation orders, bone frames that put a
joint near gimbal lock, a turn about the vertical. Each keeps every joint's world position."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from pca_blend.core.motion.clip import Clip, Skeleton
from pca_blend.core.rotations.euler import axis_rotation, euler_to_matrix, matrix_to_euler
from pca_blend.core.rotations.facing import heading_matrices


def _rotations(clip: Clip, index: int) -> tuple[list[int], str, np.ndarray]:
    columns = clip.skeleton.joint_rotation_columns(index)
    order = clip.skeleton.joints[index].rotation_order
    return columns, order, euler_to_matrix(clip.motion[:, columns], order)


def with_orders(clip: Clip, orders: dict[str, str]) -> Clip:
    """The clip with the named joints' rotation channels in other orders (the same rotations)."""
    joints = list(clip.skeleton.joints)
    values = {}
    for index, joint in enumerate(joints):
        if joint.name in orders:
            columns, _, rotations = _rotations(clip, index)
            order = orders[joint.name]
            values[joint.name] = matrix_to_euler(rotations, order)
            rotation_channels = iter(f"{axis}rotation" for axis in order)
            joints[index] = replace(joint, channels=tuple(
                next(rotation_channels) if c.endswith("rotation") else c for c in joint.channels))
    skeleton = Skeleton(tuple(joints))
    motion = clip.motion.copy()
    for index, joint in enumerate(joints):
        if joint.name in values:
            motion[:, skeleton.joint_rotation_columns(index)] = values[joint.name]
    return clip.with_motion(motion, skeleton=skeleton)


def with_joint_frame(clip: Clip, name: str, frame: np.ndarray) -> Clip:
    """The clip with a joint's bone frame turned by a constant rotation C, the motion unchanged:
    the joint's local rotation becomes R C, each child's C^T R_child, and the children's
    offsets (and the joint's End Site) C^T offset. Real rigs whose bone axes are not the
    world's hold such channels (a spine at 88 degrees in ZXY)."""
    frame = np.asarray(frame, dtype=float)
    skeleton = clip.skeleton
    index = skeleton.joint_index(name)
    joints = list(skeleton.joints)
    motion = clip.motion.copy()
    columns, order, rotations = _rotations(clip, index)
    motion[:, columns] = matrix_to_euler(rotations @ frame, order)
    if joints[index].end_site is not None:
        joints[index] = replace(joints[index], end_site=frame.T @ joints[index].end_site)
    for child, joint in enumerate(skeleton.joints):
        if joint.parent != index:
            continue
        joints[child] = replace(joint, offset=frame.T @ joint.offset)
        if joint.rotation_order:
            child_columns, child_order, child_rotations = _rotations(clip, child)
            motion[:, child_columns] = matrix_to_euler(frame.T @ child_rotations, child_order)
    return clip.with_motion(motion, skeleton=Skeleton(tuple(joints)))


def turned(clip: Clip, degrees: float, up: str = "y", joint: str | None = None) -> Clip:
    """The clip turned about the vertical through the origin: the orientation and path of its
    top joint, or of ``joint`` (a walking joint below a still top joint)."""
    skeleton = clip.skeleton
    index = 0 if joint is None else skeleton.joint_index(joint)
    columns, order, rotations = _rotations(clip, index)
    turn = heading_matrices(np.full(clip.frame_count, np.radians(degrees)), up)
    motion = clip.motion.copy()
    motion[:, columns] = matrix_to_euler(turn @ rotations, order)
    root = skeleton.joints[index]
    position = {ch[0]: c for c, ch in zip(skeleton.channel_columns(index), root.channels) if ch.endswith("position")}
    if len(position) == 3:
        xyz = np.stack([motion[:, position[a]] for a in "XYZ"], axis=1)
        xyz = np.einsum("fij,fj->fi", turn, xyz)
        for axis, column in position.items():
            motion[:, column] = xyz[:, "XYZ".index(axis)]
    return clip.with_motion(motion)


def gimbal_frame(clip: Clip, spine: str = "Spine", degrees: float = 88.0) -> np.ndarray:
    """The bone frame C that puts the spine's mean rotation at ``degrees`` about X: R̄^T Rx."""
    from pca_blend.core.rotations.so3 import karcher_mean

    _, _, rotations = _rotations(clip, clip.skeleton.joint_index(spine))
    return karcher_mean(rotations).T @ axis_rotation(np.radians(degrees), "X")


def gimbal_walk(clip: Clip, frame: np.ndarray, spine: str = "Spine") -> Clip:
    """A walk with a ZYX root heading along +X (its middle angle, the heading, near 90 degrees)
    and a ZXY spine whose bone frame is ``frame`` (`gimbal_frame`: middle angle near 88)."""
    clip = with_orders(clip, {clip.skeleton.joints[0].name: "ZYX"})
    clip = with_joint_frame(clip, spine, frame)
    return turned(clip, 90.0)
