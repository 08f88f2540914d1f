"""The up axis of a skeleton's file axes, heights along it and the ground plane across it.

BVH files are Y up by convention (the character facing +Z); Blender's BVH exporter writes Z
up (facing -Y, every joint with 6 channels). In both the character's left is +X.
"""

from __future__ import annotations

import numpy as np

from ..errors import PcaBlendError
from .clip import Skeleton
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
