"""The heading split on whole clips: the motion root's turn about the vertical taken off and
given back (see `rotations.facing` for the split of one orientation).

The heading is measured on the motion root's global orientation G = P L (P the orientation
of its parent, L its own local rotation), so a walking hips below a still, or rotated, top
joint loses exactly its heading: its local rotation becomes P^T H(-h) P L. Only the motion
root's rotation channels change; position channels stay (the blend takes the base clip's
root path unchanged, so it never needs them turned).
"""

from __future__ import annotations

import numpy as np

from ..errors import PcaBlendError
from ..motion.clip import Clip
from ..motion.kinematics import parent_orientations
from ..motion.roots import top_joint
from ..rotations.continuity import make_continuous, match_branch
from ..rotations.euler import euler_to_matrix, matrix_to_euler
from ..rotations.facing import heading_matrices, split_heading


def _root(clip: Clip, root: str | None) -> tuple[int, list[int], str]:
    """The motion root's index, rotation columns (motion indices) and rotation order."""
    index = top_joint(clip.skeleton) if root is None else clip.skeleton.joint_index(root)
    return index, clip.skeleton.joint_rotation_columns(index), clip.skeleton.joints[index].rotation_order


def _global(clip: Clip, index: int, columns: list[int], order: str, motion: np.ndarray | None = None):
    known = clip.known_rotations(index) if motion is None else None
    motion = clip.motion if motion is None else motion
    local = euler_to_matrix(motion[:, columns], order) if known is None else known
    return parent_orientations(clip, index, motion), local


def _continuous_euler(rotations: np.ndarray, order: str, reference: np.ndarray | None = None) -> np.ndarray:
    """(F, 3) Euler triples of (F, 3, 3) rotations, continuous along time; on the kind of
    triple and the 2*pi branches nearest ``reference`` (F_r, 3) if given."""
    triples = make_continuous(matrix_to_euler(rotations, order), order)  # ends with unwrap
    if reference is not None:
        triples, _ = match_branch(np.asarray(reference, dtype=float).reshape(-1, 3), triples)
    return triples


def remove_heading(clip: Clip, root: str | None = None, up: str = "y") -> tuple[Clip, np.ndarray]:
    """The clip with its motion root's rotation channels replaced by the heading-free rest,
    and the headings (F,).

    ``root`` names the motion root (default the top joint). The rest is written
    as Euler angles in the root's own rotation order, continuous along time. A root without
    three rotation channels has no heading to remove: the clip comes back unchanged with zero
    headings.
    """
    index, columns, order = _root(clip, root)
    if len(columns) != 3:
        return clip, np.zeros(clip.frame_count)
    parent, local = _global(clip, index, columns, order)
    headings, _ = split_heading(parent @ local, up)
    turn = np.swapaxes(parent, -1, -2) @ np.swapaxes(heading_matrices(headings, up), -1, -2) @ parent
    motion = clip.motion.copy()
    motion[:, columns] = _continuous_euler(turn @ local, order)
    return clip.with_motion(motion), headings


def apply_heading(clip: Clip, headings: np.ndarray, root: str | None = None, up: str = "y",
                  reference: np.ndarray | None = None) -> Clip:
    """The inverse of `remove_heading`: the motion root's local rotation P^T H(h) P L, P its
    parent's orientation in this clip, written back in the root's order, continuous along time.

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
    index, columns, order = _root(clip, root)
    if len(columns) != 3:
        if np.any(headings != 0.0):
            raise PcaBlendError(
                f"clip {clip.source or clip.name}: the motion root '{clip.skeleton.joints[index].name}' has "
                f"{len(columns)} rotation channels, not the three needed to carry a heading"
            )
        return clip
    parent, local = _global(clip, index, columns, order)
    turn = np.swapaxes(parent, -1, -2) @ heading_matrices(headings, up) @ parent
    turned = turn @ local
    motion = clip.motion.copy()
    motion[:, columns] = _continuous_euler(turned, order, reference)
    carried = None if clip.joint_rotations is None else clip.joint_rotations.updated({index: turned})
    return clip.with_motion(motion, joint_rotations=carried)
