"""Two-bone inverse kinematics for a leg: the hip and knee turns that put the ankle on a target.

An analytic solve in the plane of the leg, bone lengths untouched, the knee bending about
its usual hinge axis (so never backwards). A target near full
stretch is approached softly: an exact solve's knee angle goes as the square root of the
reach left, so it would snap straight; within ``soft`` of the leg's reach the aimed distance
comes ever closer to full stretch without reaching it. No axis is special: the solve works
in whatever axes the positions are in.
"""

from __future__ import annotations

import numpy as np

# Default soft zone (fraction of the leg's reach) in which a target is approached ever more slowly.
SOFT_REACH = 0.02
_TINY = 1e-12


def transpose(matrices: np.ndarray) -> np.ndarray:
    return np.swapaxes(matrices, -1, -2)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 3) a x b, element for element as ``np.cross`` computes it (which spends more time
    moving axes than multiplying on the solve's arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def normalise(vectors: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return vectors / np.maximum(norm, _TINY)


def _frame(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """(..., 3, 3) orthonormal basis (columns): ``first``'s direction, then ``second`` made
    perpendicular to it, then their cross product."""
    x = normalise(first)
    y = normalise(second - np.sum(second * x, axis=-1, keepdims=True) * x)
    return np.stack([x, y, cross(x, y)], axis=-1)


def _rotation_between_frames(old: np.ndarray, new: np.ndarray) -> np.ndarray:
    """The rotation Q with Q @ old = new for two orthonormal bases."""
    return new @ transpose(old)


def hinge_axis(thigh: np.ndarray, shin: np.ndarray, hip_orientation: np.ndarray) -> np.ndarray:
    """(3,) the knee's usual bend axis in the thigh's (hip joint's) frame: the mean of
    thigh x shin there over the clip, each frame weighted by how far it is bent.

    A knee is a hinge: the solve bends it about this axis (turned with the thigh), which is
    defined on a straight leg as on a bent one, and a knee that the blend bent backwards on a
    few frames comes out bent forwards.
    """
    bends = cross(thigh, shin) / np.maximum(
        np.linalg.norm(thigh, axis=-1) * np.linalg.norm(shin, axis=-1), _TINY
    )[:, None]
    local = np.einsum("fji,fj->fi", hip_orientation, bends).sum(axis=0)
    if np.linalg.norm(local) < _TINY:  # never bent: any axis across the thigh
        thigh_local = np.einsum("fji,fj->fi", hip_orientation, thigh).mean(axis=0)
        local = cross(thigh_local, np.eye(3)[np.argmin(np.abs(thigh_local))])
    return local / np.linalg.norm(local)


def soft_distance(distance: np.ndarray, longest: np.ndarray, soft: float = SOFT_REACH) -> np.ndarray:
    """The distance the solve aims at: ``distance`` up to ``longest * (1 - soft)``, then
    ``longest - s * exp(-(distance - start) / s)`` with ``s = soft * longest``: slope 1 where
    it starts, and it comes ever closer to full stretch without reaching it."""
    zone = soft * longest
    start = longest - zone
    excess = np.maximum(distance - start, 0.0)
    softened = longest - zone * np.exp(-excess / np.maximum(zone, _TINY))
    return np.where(distance > start, softened, distance)


def solve_leg(hip, knee, ankle, target, bend_axis, soft: float = SOFT_REACH):
    """Two-bone IK: rotations (F, 3, 3) Q_hip, Q_knee to apply (on the left) to the global
    orientations of the hip and of the knee, so that the ankle reaches ``target``, and
    (F,) whether the target lay beyond the soft reach (then the leg points at it, as long as
    the soft reach allows).

    ``bend_axis`` (F, 3) is the knee's hinge axis in world axes. The leg's plane holds the
    hip-to-target line and is the one nearest the plane normal to the hinge axis; the knee
    lies in it on the side the hinge bends to (law of cosines for the angle at the hip), so
    the knee angle follows the target continuously.
    """
    thigh, shin = knee - hip, ankle - knee
    upper = np.linalg.norm(thigh, axis=-1)
    lower = np.linalg.norm(shin, axis=-1)
    to_target = target - hip
    distance = np.linalg.norm(to_target, axis=-1)
    # A target on the hip itself has no direction: keep the ankle's.
    line = np.where((distance > _TINY)[:, None], to_target, ankle - hip)
    line = normalise(line)
    longest = upper + lower
    shortest = np.abs(upper - lower)
    reach = np.clip(soft_distance(distance, longest, soft), shortest, longest)
    unreached = reach < distance - 1e-9 * longest
    # The leg's plane: normal to the line, nearest the knee's bend axis.
    normal = bend_axis - np.sum(bend_axis * line, axis=-1, keepdims=True) * line
    fallback = cross(line, thigh)
    normal = np.where((np.linalg.norm(normal, axis=-1) > 1e-9)[:, None], normal, fallback)
    normal = normalise(normal)
    side = cross(line, normal)  # towards the knee (thigh x shin points along the normal)
    cos_hip = np.clip((upper**2 + reach**2 - lower**2) / np.maximum(2.0 * upper * reach, _TINY), -1.0, 1.0)
    sin_hip = np.sqrt(1.0 - cos_hip**2)
    new_thigh = upper[:, None] * (cos_hip[:, None] * line + sin_hip[:, None] * side)
    new_shin = reach[:, None] * line - new_thigh
    # The hip turns the thigh onto its new direction and the old bend axis onto the plane's
    # normal (the axis is across the thigh); then the knee turns about that normal.
    q_hip = _rotation_between_frames(_frame(thigh, bend_axis), _frame(new_thigh, normal))
    turned_shin = np.einsum("fij,fj->fi", q_hip, shin)
    # The shin's own direction goes exactly onto the new one (so the ankle lands on the
    # target); the normal comes along as nearly as the shin's direction allows.
    q_knee = _rotation_between_frames(_frame(turned_shin, normal), _frame(new_shin, normal))
    return q_hip, q_knee, unreached
