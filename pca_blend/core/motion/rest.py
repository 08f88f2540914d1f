"""The rest pose: where the joints and End Sites are with every rotation zero (offsets only).

The shape of a skeleton (which way is up, where the legs are) is read from here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .clip import Skeleton


@dataclass(frozen=True)
class RestPoint:
    """A joint's position, or the End Site it carries, in the rest pose."""

    joint: int  # the joint, or the joint that carries the End Site
    position: np.ndarray  # (3,) file axes and units
    end_site: bool


def rest_positions(skeleton: Skeleton) -> np.ndarray:
    """(J, 3) joint positions of the rest pose (every rotation zero, offsets only)."""
    positions = np.zeros((len(skeleton.joints), 3))
    for index, joint in enumerate(skeleton.joints):
        base = positions[joint.parent] if joint.parent >= 0 else np.zeros(3)
        positions[index] = base + np.asarray(joint.offset, dtype=float)
    return positions


def rest_points(skeleton: Skeleton) -> list[RestPoint]:
    """Every joint and every End Site of the rest pose, joints in file order, each End Site
    after its joint."""
    positions = rest_positions(skeleton)
    points = []
    for index, joint in enumerate(skeleton.joints):
        points.append(RestPoint(index, positions[index], False))
        if joint.end_site is not None:
            points.append(RestPoint(index, positions[index] + np.asarray(joint.end_site, dtype=float), True))
    return points


def skeleton_size(skeleton: Skeleton) -> float:
    """The largest extent of the rest pose along a file axis (joints and End Sites)."""
    positions = np.array([point.position for point in rest_points(skeleton)])
    return float(np.ptp(positions, axis=0).max()) if len(positions) else 0.0


def bone_length(skeleton: Skeleton, index: int) -> float:
    """Length of the bone from a joint's parent to the joint (its OFFSET)."""
    return float(np.linalg.norm(skeleton.joints[index].offset))


def distance_to_segment(point: np.ndarray, start: np.ndarray, end: np.ndarray) -> float:
    """Distance from a point to the segment from ``start`` to ``end`` (to ``start`` when the
    segment has no length)."""
    along = end - start
    squared = float(along @ along)
    t = float(np.clip((point - start) @ along / squared, 0.0, 1.0)) if squared > 0.0 else 0.0
    return float(np.linalg.norm(point - (start + t * along)))
