"""Facing: split the root's rotation into its heading (turn about the vertical) and the rest.

BVH files are Y-up. The heading of a root orientation R is where its forward axis (local +Z)
points on the ground: ``atan2(x, z)`` of ``R @ e_z``, so the heading of ``Ry(h)`` is ``h``.
Then ``R = Ry(heading) @ rest``, and ``rest`` faces +Z. Real walks turn as they go; blending
the rest and giving the result one clip's heading keeps a heading both clips share from being
counted twice (eq9 adds whole clips).
"""

from __future__ import annotations

import numpy as np

from .euler import axis_rotation, unwrap
from ..errors import PcaBlendError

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
