"""Facing: split a rotation into its heading (turn about the vertical) and the rest.

The heading of an orientation G is its twist about the up axis: ``G = H(heading) @ rest``
with H a turn about up and ``rest`` a swing with no twist about up (the swing-twist split).
It is exact for any turn about up, ``heading(H(t) @ G) = t + heading(G)``, and needs no
choice of a forward axis: the heading of ``Ry(h)`` is ``h``, of the identity 0. It is
undefined only for a half turn about a level axis (upside down), never a walking root.
Real walks turn as they go; blending the rest and giving the result one clip's heading
keeps a heading both clips share from being counted twice (eq9 adds whole clips), and makes
the blend independent of the direction each clip walks in.
"""

from __future__ import annotations

import numpy as np

from ..errors import PcaBlendError
from .euler import axis_rotation, unwrap
from .so3 import twist_angle

UP_AXES = ("y", "z")


def _up_vector(up: str) -> np.ndarray:
    if up not in UP_AXES:
        raise PcaBlendError(f"the up axis must be one of {', '.join(UP_AXES)}, got {up!r}")
    return np.eye(3)["xyz".index(up)]


def heading_angles(rotations: np.ndarray, up: str = "y") -> np.ndarray:
    """(F,) heading in radians of (F, 3, 3) orientations about ``up``, unwrapped along time;
    the first frame lies in (-pi, pi]."""
    rotations = np.asarray(rotations, dtype=float)
    if rotations.ndim != 3 or rotations.shape[1:] != (3, 3):
        raise PcaBlendError(f"orientations need shape (F, 3, 3), got {rotations.shape}")
    return unwrap(twist_angle(rotations, _up_vector(up)))


def heading_matrices(angles: np.ndarray, up: str = "y") -> np.ndarray:
    """(F, 3, 3) rotations by ``angles`` (radians) about the up axis."""
    _up_vector(up)
    return axis_rotation(np.asarray(angles, dtype=float), up.upper())


def split_heading(rotations: np.ndarray, up: str = "y") -> tuple[np.ndarray, np.ndarray]:
    """Headings (F,) and rests (F, 3, 3) with ``rotations = heading_matrices(headings) @ rest``."""
    rotations = np.asarray(rotations, dtype=float)
    headings = heading_angles(rotations, up)
    rest = np.swapaxes(heading_matrices(headings, up), -1, -2) @ rotations  # H(h)^-1 = H(h)^T
    return headings, rest
