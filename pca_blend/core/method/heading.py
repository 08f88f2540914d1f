"""The heading split on whole clips: the root's turn about the vertical taken off and given back.

See `rotations.facing` for the split itself; here it is applied to a clip's root channels.
"""

from __future__ import annotations

import numpy as np

from ..errors import PcaBlendError
from ..motion.clip import Clip
from ..rotations.continuity import match_branch
from ..rotations.euler import euler_to_matrix, make_continuous, matrix_to_euler
from ..rotations.facing import heading_matrices, split_heading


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
