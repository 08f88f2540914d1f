"""Foot contacts: which foot stands on the ground on which frame, and how far it slides there.

The feet come from the skeleton's shape (``gait.feet``): two for a biped, four for a
quadruped, or those named. A foot is in contact on a frame when its ankle or its toe point
is both near the ground and slow; every threshold is a fraction of the leg length and every
speed is per second, so CMU units and centimetres, 120 fps and 50 fps give the same
contacts. Heights are along the up axis ('y' or 'z'), speeds in the ground plane across it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import PcaBlendError
from ..motion.axes import heights, horizontal
from ..motion.clip import Clip, Skeleton
from ..motion.kinematics import joint_frames
from ..motion.rest import rest_positions
from .feet import SIDES, Foot, find_feet, leg_length  # noqa: F401  (re-exported)
from .joint_names import side_and_part  # noqa: F401  (re-exported)

# A point counts as on the ground within this height above its ground level, and as
# standing below this horizontal speed (both in leg lengths, the speed per second).
CONTACT_HEIGHT = 0.06
CONTACT_SPEED = 0.5
# Percentile of a point's heights over the clip taken as its ground level: low, but above
# the odd frame where a foot dips through the floor.
GROUND_PERCENTILE = 5.0
# The feet may stand at slightly different levels (retargeted CMU 137/142: 0.025 leg
# lengths apart), but not further apart than this (leg lengths). Feet whose lowest points
# lie further apart in the rest pose (a quadruped's front and hind paws) stand at levels of
# their own.
GROUND_SPREAD = 0.1
# Contacts shorter than MIN_CONTACT_SECONDS and gaps shorter than MIN_GAP_SECONDS are
# flicker. A real swing lasts well over 0.1 s (even the quick steps of CMU 131_02); the
# loops of CMU 137/142 slide their planted feet for up to 0.075 s at the seam.
MIN_CONTACT_SECONDS = 0.05
MIN_GAP_SECONDS = 0.08


@dataclass(frozen=True)
class FootSkate:
    """Mean horizontal speed (in the ground plane) of the ankle and toe points over the
    contact frames.

    With no contact frames both speeds are 0.0 (there is nothing that could slide).
    """

    leg_lengths_per_second: float
    units_per_second: float
    contact_frames: int  # foot-frames in contact (a frame where two feet stand counts twice)


def feet_points(clip: Clip, feet: Sequence[Foot]) -> np.ndarray:
    """(F, len(feet), 2, 3) global ankle and toe points of each foot, one look-up in the FK memo."""
    frames = joint_frames(clip, [j for foot in feet for j in (foot.ankle, foot.toe)])
    result = np.empty((clip.frame_count, len(feet), 2, 3))
    for k, foot in enumerate(feet):
        result[:, k, 0] = frames[foot.ankle][0]
        if foot.toe is None:
            result[:, k, 1] = frames[foot.ankle][0]
        elif foot.toe_end_site:
            site = np.asarray(clip.skeleton.joints[foot.toe].end_site, dtype=float)
            position, orientation = frames[foot.toe]
            result[:, k, 1] = position + orientation @ site
        else:
            result[:, k, 1] = frames[foot.toe][0]
    return result


def foot_points(clip: Clip, foot: Foot) -> np.ndarray:
    """(F, 2, 3) global positions (file axes and units) of the ankle and the toe point."""
    return feet_points(clip, (foot,))[:, 0]


def _horizontal_speed(points: np.ndarray, frame_time: float, up: str) -> np.ndarray:
    """(F, ...) speed per second in the ground plane of (F, ..., 3) points (central differences)."""
    if points.shape[0] < 2:
        return np.zeros(points.shape[:-1])
    velocity = np.gradient(horizontal(points, up), frame_time, axis=0)
    return np.linalg.norm(velocity, axis=-1)


def true_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of each run of True in a 1-D bool array."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def _flip_short_runs(mask: np.ndarray, value: bool, min_frames: int, keep_ends: bool) -> np.ndarray:
    """``mask`` with runs of ``value`` shorter than ``min_frames`` flipped; with
    ``keep_ends`` the runs touching the first or last frame stay (they may go on outside)."""
    result = mask.copy()
    for start, stop in true_runs(mask == value):
        at_end = start == 0 or stop == mask.shape[0]
        if stop - start < min_frames and not (keep_ends and at_end):
            result[start:stop] = not value
    return result


def _drop_short_runs(mask: np.ndarray, value: bool, min_frames: int, cyclic: bool) -> np.ndarray:
    """``mask`` with short runs of ``value`` flipped; in a cyclic clip a run may span the seam."""
    if not cyclic:
        return _flip_short_runs(mask, value, min_frames, keep_ends=True)
    if mask.all() or not mask.any():
        return mask.copy()
    # Turn the loop so that it starts on a change: then no run spans the array's ends.
    shift = int(np.flatnonzero(mask != mask[0])[0])
    turned = _flip_short_runs(np.roll(mask, -shift), value, min_frames, keep_ends=False)
    return np.roll(turned, shift)


def remove_flicker(contacts: np.ndarray, frame_time: float, *, cyclic: bool = False) -> np.ndarray:
    """(F, feet) contacts with gaps shorter than MIN_GAP_SECONDS filled, then contacts shorter
    than MIN_CONTACT_SECONDS dropped. Runs at the clip's ends stay (they may go on outside
    it), unless ``cyclic``: then the last frame runs into the first."""
    contacts = np.asarray(contacts, dtype=bool)
    if not frame_time > 0.0:
        raise PcaBlendError(f"frame time {frame_time!r} is not a positive number of seconds")
    min_gap = int(np.ceil(MIN_GAP_SECONDS / frame_time - 1e-9))
    min_contact = int(np.ceil(MIN_CONTACT_SECONDS / frame_time - 1e-9))
    result = contacts.copy()
    for side in range(contacts.shape[1]):
        filled = _drop_short_runs(contacts[:, side], False, min_gap, cyclic)
        result[:, side] = _drop_short_runs(filled, True, min_contact, cyclic)
    return result


def _mean_leg(skeleton: Skeleton, feet: Sequence[Foot]) -> float:
    if not feet:
        raise PcaBlendError("contacts need at least one foot")
    leg = float(np.mean([leg_length(skeleton, foot) for foot in feet]))
    if not leg > 0.0:
        ankles = ", ".join(f"'{skeleton.joints[foot.ankle].name}'" for foot in feet)
        raise PcaBlendError(f"the legs ending in {ankles} have zero length: cannot scale contact thresholds")
    return leg


def _level_groups(skeleton: Skeleton, feet: Sequence[Foot], leg: float, up: str) -> list[list[int]]:
    """Feet that stand at one level: those whose lowest points in the rest pose lie within
    GROUND_SPREAD leg lengths of each other's (linked one to the next)."""
    positions = rest_positions(skeleton)
    lowest = []
    for foot in feet:
        points = [positions[foot.ankle]]
        if foot.toe is not None:
            site = skeleton.joints[foot.toe].end_site if foot.toe_end_site else None
            points.append(positions[foot.toe] + (0.0 if site is None else np.asarray(site, dtype=float)))
        lowest.append(float(heights(np.array(points), up).min()))
    groups: list[list[int]] = []
    for k in np.argsort(lowest, kind="stable"):
        if groups and lowest[k] - lowest[groups[-1][-1]] <= GROUND_SPREAD * leg:
            groups[-1].append(int(k))
        else:
            groups.append([int(k)])
    return groups


def _ground_levels(point_heights: np.ndarray, groups: list[list[int]], leg: float) -> np.ndarray:
    """(feet, 2) ground level of each foot's ankle and toe point: the GROUND_PERCENTILE of its
    heights, unless that lies over GROUND_SPREAD leg lengths above the lowest of its level's
    feet (a foot held up all clip long must not get a ground of its own)."""
    ground = np.percentile(point_heights, GROUND_PERCENTILE, axis=0)
    for group in groups:
        shared = ground[group].min(axis=0)
        ground[group] = np.where(ground[group] - shared > GROUND_SPREAD * leg, shared, ground[group])
    return ground


def ground_levels(clip: Clip, feet: Sequence[Foot], up: str = "y") -> np.ndarray:
    """(feet, 2) the ground level along ``up`` of each foot's ankle and toe point over the
    clip, as the contacts take it (see `detect_contacts`)."""
    feet = tuple(feet)
    if clip.frame_count == 0 or not feet:
        raise PcaBlendError(f"clip {clip.name!r} has no frames or no feet to find the floor of")
    leg = _mean_leg(clip.skeleton, feet)
    point_heights = heights(feet_points(clip, feet), up)
    return _ground_levels(point_heights, _level_groups(clip.skeleton, feet, leg, up), leg)


def detect_contacts(clip: Clip, feet: Sequence[Foot] | None = None, up: str = "y") -> np.ndarray:
    """(F, len(feet)) bool, a column per foot in the order given (found from the skeleton,
    ``find_feet``, if None): True where the foot stands on the ground.

    A point (ankle or toe) stands when its height along ``up`` above its own ground level
    is below CONTACT_HEIGHT leg lengths and its speed in the ground plane below
    CONTACT_SPEED leg lengths per second; a foot stands when either of its points does
    (heel strike on the ankle, push-off on the toe). Each point's ground level is the
    GROUND_PERCENTILE of its heights over the clip, per foot (the ankle rides higher than
    the toe, and retargeted feet may stand at different levels), unless that lies over
    GROUND_SPREAD leg lengths above the other feet's of its level. Flicker is removed
    (``remove_flicker``).
    """
    feet = find_feet(clip.skeleton, up) if feet is None else tuple(feet)
    leg = _mean_leg(clip.skeleton, feet)
    if clip.frame_count == 0:
        return np.zeros((0, len(feet)), dtype=bool)
    points = feet_points(clip, feet)  # (F, feet, 2 points, 3)
    point_heights = heights(points, up)
    ground = _ground_levels(point_heights, _level_groups(clip.skeleton, feet, leg, up), leg)
    low = point_heights - ground < CONTACT_HEIGHT * leg
    slow = _horizontal_speed(points, clip.frame_time, up) < CONTACT_SPEED * leg
    contacts = np.any(low & slow, axis=2)
    return remove_flicker(contacts, clip.frame_time)


def foot_skate(
    clip: Clip,
    contacts: np.ndarray,
    feet: Sequence[Foot] | None = None,
    exclude: np.ndarray | None = None,
    up: str = "y",
) -> FootSkate:
    """Mean speed in the ground plane of the ankle and toe points over the contact frames.

    ``contacts`` (F, len(feet)) marks the frames each foot should stand still (columns in
    the order of ``feet``, found from the skeleton if None); ``exclude``, of the same shape,
    if given, drops foot-frames from the measure. The mean runs over the two points of
    every remaining foot-frame; with none left both speeds are 0.0.
    """
    feet = find_feet(clip.skeleton, up) if feet is None else tuple(feet)
    contacts = np.asarray(contacts, dtype=bool)
    if contacts.shape != (clip.frame_count, len(feet)):
        raise PcaBlendError(
            f"contacts of shape {contacts.shape} do not fit clip {clip.name!r} "
            f"({clip.frame_count} frames, {len(feet)} feet)"
        )
    if exclude is not None:
        exclude = np.asarray(exclude, dtype=bool)
        if exclude.shape != contacts.shape:
            raise PcaBlendError(
                f"exclude mask of shape {exclude.shape} does not match contacts {contacts.shape}"
            )
        contacts = contacts & ~exclude
    leg = _mean_leg(clip.skeleton, feet)
    count = int(contacts.sum())
    if count == 0:
        return FootSkate(0.0, 0.0, 0)
    speed = _horizontal_speed(feet_points(clip, feet), clip.frame_time, up)  # (F, feet, 2 points)
    units = float(speed[contacts].mean())
    return FootSkate(units / leg, units, count)
