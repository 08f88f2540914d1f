"""Facing: split the root's rotation into its heading (turn about the vertical) and the rest.

BVH files are Y-up. The heading of a root orientation R is where its forward axis (local +Z)
points on the ground: ``atan2(x, z)`` of ``R @ e_z``, so the heading of ``Ry(h)`` is ``h``.
Then ``R = Ry(heading) @ rest``, and ``rest`` faces +Z. Real walks turn as they go; blending
the rest and giving the result one clip's heading keeps a heading both clips share from being
counted twice (eq9 adds whole clips).
"""

from __future__ import annotations

import numpy as np

from .angles import axis_rotation, euler_to_matrix, make_continuous, matrix_to_euler, unwrap
from .clip import Clip
from .errors import PcaBlendError
from .gimbal import match_branch

# Below this horizontal length (the sine of 1 degree) the forward axis points within 1 degree
# of straight up or down, its ground direction is noise, and the local X axis is used instead.
MIN_FORWARD_HORIZONTAL = float(np.sin(np.radians(1.0)))


def heading_angles(root_rotations: np.ndarray) -> np.ndarray:
    """(F,) heading in radians of (F, 3, 3) root orientations, unwrapped along time.

    The heading is the angle about +Y of the forward axis (local +Z) projected on the ground,
    ``atan2(x, z)``. Where that axis is within 1 degree of vertical, the local X axis (which is
    then nearly level) gives it instead: ``Ry(h) @ e_x = (cos h, 0, -sin h)``, so
    ``h = atan2(-z, x)``. The first frame lies in (-pi, pi].
    """
    rotations = np.asarray(root_rotations, dtype=float)
    if rotations.ndim != 3 or rotations.shape[1:] != (3, 3):
        raise PcaBlendError(f"root rotations need shape (F, 3, 3), got {rotations.shape}")
    forward = rotations[:, :, 2]
    side = rotations[:, :, 0]
    level = np.hypot(forward[:, 0], forward[:, 2]) >= MIN_FORWARD_HORIZONTAL
    headings = np.where(
        level, np.arctan2(forward[:, 0], forward[:, 2]), np.arctan2(-side[:, 2], side[:, 0])
    )
    return unwrap(headings)


def heading_matrices(angles: np.ndarray) -> np.ndarray:
    """(F, 3, 3) rotations by ``angles`` (radians) about the vertical axis +Y."""
    return axis_rotation(np.asarray(angles, dtype=float), "Y")


def split_heading(root_rotations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Headings (F,) and rests (F, 3, 3) with ``root = heading_matrices(headings) @ rest``."""
    rotations = np.asarray(root_rotations, dtype=float)
    headings = heading_angles(rotations)
    rest = np.swapaxes(heading_matrices(headings), -1, -2) @ rotations  # Ry(h)^-1 = Ry(h)^T
    return headings, rest


def _root(clip: Clip) -> tuple[str, list[int], str]:
    """The root joint's name, rotation columns (motion indices) and rotation order."""
    roots = [index for index, joint in enumerate(clip.skeleton.joints) if joint.parent < 0]
    if not roots:
        raise PcaBlendError(f"clip {clip.source or clip.name}: the skeleton has no root joint")
    index = roots[0]  # a BVH file has one ROOT; were there more, the first sets the facing
    root = clip.skeleton.joints[index]
    return root.name, clip.skeleton.joint_rotation_columns(index), root.rotation_order


def _continuous_euler(
    rotations: np.ndarray, order: str, reference: np.ndarray | None = None
) -> np.ndarray:
    """(F, 3) Euler triples of (F, 3, 3) rotations, continuous along time; on the kind of
    triple and the 2*pi branches nearest ``reference`` (F_r, 3) if given."""
    triples = make_continuous(matrix_to_euler(rotations, order), order)  # ends with unwrap
    if reference is not None:
        triples, _ = match_branch(np.asarray(reference, dtype=float).reshape(-1, 3), triples)
    return triples


def remove_heading(clip: Clip) -> tuple[Clip, np.ndarray]:
    """The clip with its root's rotation channels replaced by the rest, and the headings (F,).

    The rest is written as Euler angles in the root's own rotation order, continuous along
    time. Root position channels are left as they are: the blend takes the base clip's root
    translation unchanged, so it never needs them turned. A root without three rotation
    channels has no heading to remove: the clip comes back unchanged with zero headings.
    """
    _, columns, order = _root(clip)
    if len(columns) != 3:
        return clip, np.zeros(clip.frame_count)
    headings, rest = split_heading(euler_to_matrix(clip.motion[:, columns], order))
    motion = clip.motion.copy()
    motion[:, columns] = _continuous_euler(rest, order)
    return clip.with_motion(motion), headings


def apply_heading(clip: Clip, headings: np.ndarray, reference: np.ndarray | None = None) -> Clip:
    """The inverse of `remove_heading`: root rotation ``Ry(headings) @ R(root channels)``,
    written back as Euler angles in the root's order, continuous along time.

    ``reference``, e.g. the original root rotation channels (F_r, 3) of the clip whose heading
    this is, picks the kind of triple and the 2*pi branches: the result's mean triple lands
    nearest the reference's. Without it the first frame is the principal solution.
    """
    headings = np.asarray(headings, dtype=float)
    if headings.shape != (clip.frame_count,):
        raise PcaBlendError(
            f"clip {clip.source or clip.name}: headings of shape {headings.shape} given for "
            f"{clip.frame_count} frames (need one per frame)"
        )
    name, columns, order = _root(clip)
    if len(columns) != 3:
        if np.any(headings != 0.0):
            raise PcaBlendError(
                f"clip {clip.source or clip.name}: root joint '{name}' has {len(columns)} "
                "rotation channels, not the three needed to carry a heading"
            )
        return clip
    rotations = heading_matrices(headings) @ euler_to_matrix(clip.motion[:, columns], order)
    motion = clip.motion.copy()
    motion[:, columns] = _continuous_euler(rotations, order, reference)
    return clip.with_motion(motion)
