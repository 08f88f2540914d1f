"""The up axis of a skeleton's file axes, heights along it and the ground plane across it.

BVH files are Y up by convention (the character facing +Z); Blender's BVH exporter writes Z
up (facing -Y, every joint with 6 channels). In both the character's left is +X. A clip can
be re-expressed in other axes (`reoriented`), so that a Y-up and a Z-up source blend.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..errors import PcaBlendError
from ..rotations.euler import euler_to_matrix, matrix_to_euler, unwrap
from .clip import POSITION_CHANNELS, Clip, Skeleton
from .limbs import find_limbs

UP_AXES = ("y", "z")
_AXIS_INDEX = {"x": 0, "y": 1, "z": 2}
# Ground coordinates (a, b) per up axis, chosen so that a x b = up: an angle atan2(b, a)
# grows counterclockwise seen from above, as a positive rotation about the up axis does.
_GROUND_INDICES = {"y": (2, 0), "z": (0, 1)}


def _check(up: str) -> str:
    if up not in UP_AXES:
        raise PcaBlendError(f"up axis {up!r} is not one of {', '.join(UP_AXES)}")
    return up


def up_index(up: str) -> int:
    """The file axis (0, 1, 2) that points up."""
    return _AXIS_INDEX[_check(up)]


def up_vector(up: str) -> np.ndarray:
    """(3,) unit vector of the up axis in file axes."""
    vector = np.zeros(3)
    vector[up_index(up)] = 1.0
    return vector


def ground_indices(up: str) -> tuple[int, int]:
    """The two file axes spanning the ground plane, (a, b) with a x b = up: (Z, X) for Y up,
    (X, Y) for Z up."""
    return _GROUND_INDICES[_check(up)]


def heights(points: np.ndarray, up: str) -> np.ndarray:
    """(...,) heights along up of (..., 3) points in file axes."""
    return np.asarray(points, dtype=float)[..., up_index(up)]


def horizontal(points: np.ndarray, up: str) -> np.ndarray:
    """(..., 2) ground coordinates of (..., 3) points: the two file axes across up, in the
    order of ``ground_indices`` (distances and speeds in the ground plane are kept)."""
    return np.asarray(points, dtype=float)[..., list(ground_indices(up))]


def find_up_axis(skeleton: Skeleton) -> str:
    """'z' when the rest pose hangs its limbs (legs, in mirrored pairs) down along Z and
    not along Y; else 'y', the BVH convention (also when no limbs are found either way)."""
    hangs = {up: bool(find_limbs(skeleton, up_vector(up)).limbs) for up in UP_AXES}
    return "z" if hangs["z"] and not hangs["y"] else "y"


def reoriented(clip: Clip, turn: np.ndarray) -> Clip:
    """The same motion expressed in other file axes: `turn` (3, 3) takes vectors from the
    clip's axes to the new ones. Offsets, End Sites and positions turn with it, each joint's
    rotation R becomes ``turn · R · turnᵀ`` in the joint's own Euler order (unwrapped along
    time); channel layout and names are kept. Joints with one or two rotation channels, or
    some but not all three position channels, cannot be turned and are refused by name."""
    turn = np.asarray(turn, dtype=float)
    if turn.shape != (3, 3) or not np.allclose(turn @ turn.T, np.eye(3), atol=1e-9):
        raise PcaBlendError("a change of file axes must be a 3x3 rotation")
    skeleton = clip.skeleton
    motion = clip.motion.copy()
    joints = []
    for index, joint in enumerate(skeleton.joints):
        order = joint.rotation_order
        if len(order) not in (0, 3):
            raise PcaBlendError(f"{clip.source or clip.name}: joint '{joint.name}' has {len(order)} rotation "
                                "channels; changing its file axes needs 3")
        columns = dict(zip(joint.channels, skeleton.channel_columns(index)))
        if order:
            rotation_columns = skeleton.joint_rotation_columns(index)
            rotations = turn @ euler_to_matrix(clip.motion[:, rotation_columns], order) @ turn.T
            # the principal triples, as BVH files hold them, with only the 2π jumps removed
            motion[:, rotation_columns] = unwrap(matrix_to_euler(rotations, order))
        position_columns = [columns[c] for c in POSITION_CHANNELS if c in columns]
        if position_columns:
            if len(position_columns) != 3:
                raise PcaBlendError(f"{clip.source or clip.name}: joint '{joint.name}' has "
                                    f"{len(position_columns)} position channels; changing its file axes needs 3")
            motion[:, position_columns] = clip.motion[:, position_columns] @ turn.T
        joints.append(replace(joint, offset=turn @ np.asarray(joint.offset, dtype=float),
                              end_site=None if joint.end_site is None else turn @ np.asarray(joint.end_site, dtype=float)))
    return clip.with_motion(motion, skeleton=Skeleton(tuple(joints)))
