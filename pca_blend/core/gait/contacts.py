"""Foot contacts: which foot stands on the ground on which frame, and how far it slides there.

The feet are found by joint name (LeftFoot, LeftAnkle, lfoot, ...) or, failing that, as the
two lowest end effectors of the rest pose. A foot is in contact on a frame when its ankle or
its toe point is both near the ground and slow; every threshold is a fraction of the leg
length and every speed is per second, so CMU units and centimetres, 120 fps and 50 fps give
the same contacts. File axes: Y is up, the ground is the XZ plane.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ..motion.clip import Clip, Skeleton
from ..errors import PcaBlendError
from ..motion.kinematics import joint_transforms

SIDES = ("left", "right")

# A point counts as on the ground within this height above its ground level, and as
# standing below this horizontal speed (both in leg lengths, the speed per second).
CONTACT_HEIGHT = 0.06
CONTACT_SPEED = 0.5
# Percentile of a point's heights over the clip taken as its ground level: low, but above
# the odd frame where a foot dips through the floor.
GROUND_PERCENTILE = 5.0
# The two feet may stand at slightly different levels (retargeted CMU 137/142: 0.025 leg
# lengths apart), but not further apart than this (leg lengths).
GROUND_SPREAD = 0.1
# Contacts shorter than MIN_CONTACT_SECONDS and gaps shorter than MIN_GAP_SECONDS are
# flicker. A real swing lasts well over 0.1 s (even the quick steps of CMU 131_02); the
# loops of CMU 137/142 slide their planted feet for up to 0.075 s at the seam.
MIN_CONTACT_SECONDS = 0.05
MIN_GAP_SECONDS = 0.08

# Name parts after the side prefix is removed, lower case, separators dropped.
_ANKLE_WORDS = ("foot", "ankle")
_TOE_WORDS = ("toe", "toes", "toebase", "ball")
_KNEE_WORDS = ("leg", "knee", "tibia", "shin", "calf", "lowerleg", "shank")
_HIP_WORDS = ("upleg", "upperleg", "hip", "femur", "thigh")
_SIDE_WORDS = {"l": "left", "r": "right"}


@dataclass(frozen=True)
class Foot:
    """One leg's joints (indices into the skeleton's joints).

    The toe point is the position of joint ``toe``, or its End Site when ``toe_end_site``
    (then ``toe`` may be the ankle itself: a foot with no toe joint). With ``toe`` None the
    toe point is the ankle.
    """

    side: str  # 'left' or 'right'
    hip: int
    knee: int
    ankle: int
    toe: int | None = None
    toe_end_site: bool = False


@dataclass(frozen=True)
class FootSkate:
    """Mean horizontal (XZ) speed of the ankle and toe points over the contact frames.

    With no contact frames both speeds are 0.0 (there is nothing that could slide).
    """

    leg_lengths_per_second: float
    units_per_second: float
    contact_frames: int  # foot-frames in contact (a frame where both feet stand counts twice)


def side_and_part(name: str) -> tuple[str | None, str]:
    """('left' | 'right' | None, the rest of the name) of a joint name, the rest in lower
    case without separators: 'LeftUpLeg' -> ('left', 'upleg'), 'rfoot' -> ('right', 'foot').

    Namespaces (``mixamorig:LeftFoot``) are dropped. The side is the word left or right
    anywhere (``Character1_LeftFoot``, ``FootLeft``), a suffix L or R after a separator
    (``Foot_L``, ``foot.r``), or a leading l or r (``lfemur``, ``RHipJoint``).
    """
    name = re.split(r"[:|]", name)[-1].lower()
    suffix = re.fullmatch(r"(.*?)[ ._\-](l|r)", name)
    if suffix:
        return _SIDE_WORDS[suffix.group(2)], re.sub(r"[ ._\-]", "", suffix.group(1))
    bare = re.sub(r"[ ._\-]", "", name)
    words = [(bare.rfind(word), word) for word in ("left", "right") if word in bare]
    if words:
        at, word = max(words)
        after = bare[at + len(word):]
        return word, after if after else bare[:at]
    if bare[:1] in ("l", "r"):
        return _SIDE_WORDS[bare[:1]], bare[1:]
    return None, bare


def _ancestors(skeleton: Skeleton, index: int) -> list[int]:
    """Parent, grandparent, ... of a joint, up to the root."""
    chain = []
    parent = skeleton.joints[index].parent
    while parent >= 0:
        chain.append(parent)
        parent = skeleton.joints[parent].parent
    return chain


def _children(skeleton: Skeleton, index: int) -> list[int]:
    return [i for i, joint in enumerate(skeleton.joints) if joint.parent == index]


def _named_foot(skeleton: Skeleton, side: str) -> Foot | None:
    """The foot of one side found by joint names, or None."""
    parts = [side_and_part(joint.name) for joint in skeleton.joints]
    on_side = [i for i, (joint_side, _) in enumerate(parts) if joint_side == side]
    ankles = [i for i in on_side if parts[i][1] in _ANKLE_WORDS]
    toes = [i for i in on_side if parts[i][1] in _TOE_WORDS]
    if ankles:
        ankle = ankles[0]
    elif toes and skeleton.joints[toes[0]].parent >= 0:
        ankle = skeleton.joints[toes[0]].parent  # a named toe hangs from the ankle
    else:
        return None
    chain = _ancestors(skeleton, ankle)
    if len(chain) < 2:
        return None
    # The nearest named knee and hip up the chain; unnamed, the next joints up.
    knee = next((i for i in chain if parts[i][1] in _KNEE_WORDS), chain[0])
    above_knee = chain[chain.index(knee) + 1:]
    if not above_knee:
        return None
    hip = next((i for i in above_knee if parts[i][1] in _HIP_WORDS), above_knee[0])
    toe = next((i for i in _children(skeleton, ankle) if i in toes), None)
    return _with_toe(skeleton, side, hip, knee, ankle, toe)


def _with_toe(skeleton: Skeleton, side: str, hip: int, knee: int, ankle: int, toe: int | None) -> Foot:
    """A Foot whose toe point is the toe joint (the ball of the foot), else the ankle's only
    child, else the ankle's End Site.

    The ball rather than the toe tip: the tip follows the toe rotation, which real captures
    (CMU) record noisily, while the ball carries the push-off as well.
    """
    if toe is None:
        children = _children(skeleton, ankle)
        if len(children) == 1:
            toe = children[0]
        elif skeleton.joints[ankle].end_site is not None:
            return Foot(side, hip, knee, ankle, ankle, True)
    return Foot(side, hip, knee, ankle, toe, False)


def rest_positions(skeleton: Skeleton) -> np.ndarray:
    """(J, 3) joint positions of the rest pose (every rotation zero, offsets only)."""
    positions = np.zeros((len(skeleton.joints), 3))
    for index, joint in enumerate(skeleton.joints):
        base = positions[joint.parent] if joint.parent >= 0 else np.zeros(3)
        positions[index] = base + np.asarray(joint.offset, dtype=float)
    return positions


def _foot_from_end_effector(skeleton: Skeleton, side: str, effector: int) -> Foot | None:
    """The leg above an end effector: the ankle ends the lowest long bone (shin) of the chain.

    Toe bones are short next to the shin and thigh, so the ankle is the joint nearest the
    effector whose bone from its parent is at least half the longest bone of the chain.
    """
    chain = [effector] + _ancestors(skeleton, effector)[:-1]  # the root has no bone above it
    lengths = [float(np.linalg.norm(skeleton.joints[i].offset)) for i in chain]
    if not chain or max(lengths) <= 0.0:
        return None
    ankle_at = next(k for k, length in enumerate(lengths) if length >= 0.5 * max(lengths))
    ankle = chain[ankle_at]
    above = _ancestors(skeleton, ankle)
    if len(above) < 2:
        return None
    toe = chain[ankle_at - 1] if ankle_at > 0 else None
    return _with_toe(skeleton, side, above[1], above[0], ankle, toe)


def _feet_by_geometry(skeleton: Skeleton) -> tuple[Foot, Foot] | str:
    """(left, right) from the two lowest end effectors of the rest pose, or why not."""
    positions = rest_positions(skeleton)
    points = []  # (height, x, joint) of every End Site and every leaf joint
    for index, joint in enumerate(skeleton.joints):
        if joint.end_site is not None:
            point = positions[index] + np.asarray(joint.end_site, dtype=float)
        elif not _children(skeleton, index):
            point = positions[index]
        else:
            continue
        points.append((float(point[1]), float(point[0]), index))
    if len(points) < 2:
        return f"the skeleton has {len(points)} end effector(s)"
    (_, x_a, a), (_, x_b, b) = sorted(points)[:2]
    names = f"'{skeleton.joints[a].name}' and '{skeleton.joints[b].name}'"
    if x_a * x_b >= 0.0:
        return f"its two lowest end effectors ({names}) are not one on each side of X = 0"
    left, right = (a, b) if x_a > 0.0 else (b, a)  # the character's left is +X (facing +Z)
    feet = (
        _foot_from_end_effector(skeleton, "left", left),
        _foot_from_end_effector(skeleton, "right", right),
    )
    if feet[0] is None or feet[1] is None:
        return f"its two lowest end effectors ({names}) do not end legs of hip, knee and ankle"
    return feet


def find_feet(skeleton: Skeleton) -> tuple[Foot, Foot]:
    """(left, right) feet: by joint name, else the two lowest end effectors of the rest pose."""
    named = (_named_foot(skeleton, "left"), _named_foot(skeleton, "right"))
    if named[0] is not None and named[1] is not None and named[0].ankle != named[1].ankle:
        return named
    feet = _feet_by_geometry(skeleton)
    if isinstance(feet, str):
        found = [foot.side for foot in named if foot is not None]
        by_name = f"only a {found[0]} foot" if found else "no joints"
        raise PcaBlendError(
            f"cannot find two feet in the skeleton (root '{skeleton.joints[0].name}'): {by_name} "
            f"named like LeftFoot/RightFoot, LeftAnkle, lfoot or LeftToe, and {feet}"
        )
    return feet


def leg_length(skeleton: Skeleton, foot: Foot) -> float:
    """Hip to ankle along the chain, in file units: the sum of the bone offsets below the hip."""
    length = 0.0
    joint = foot.ankle
    while joint != foot.hip and joint >= 0:
        length += float(np.linalg.norm(skeleton.joints[joint].offset))
        joint = skeleton.joints[joint].parent
    return length


def _feet_points(clip: Clip, feet: tuple[Foot, ...]) -> np.ndarray:
    """(F, len(feet), 2, 3) global ankle and toe points of each foot, one FK pass."""
    positions, orientations = joint_transforms(clip)
    result = np.empty((clip.frame_count, len(feet), 2, 3))
    for k, foot in enumerate(feet):
        result[:, k, 0] = positions[:, foot.ankle]
        if foot.toe is None:
            result[:, k, 1] = positions[:, foot.ankle]
        elif foot.toe_end_site:
            site = np.asarray(clip.skeleton.joints[foot.toe].end_site, dtype=float)
            result[:, k, 1] = positions[:, foot.toe] + orientations[:, foot.toe] @ site
        else:
            result[:, k, 1] = positions[:, foot.toe]
    return result


def foot_points(clip: Clip, foot: Foot) -> np.ndarray:
    """(F, 2, 3) global positions (file axes and units) of the ankle and the toe point."""
    return _feet_points(clip, (foot,))[:, 0]


def _horizontal_speed(points: np.ndarray, frame_time: float) -> np.ndarray:
    """(F, ...) XZ speed per second of (F, ..., 3) points (central differences)."""
    if points.shape[0] < 2:
        return np.zeros(points.shape[:-1])
    velocity = np.gradient(points[..., [0, 2]], frame_time, axis=0)
    return np.linalg.norm(velocity, axis=-1)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of each run of True in a 1-D bool array."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def _flip_short_runs(mask: np.ndarray, value: bool, min_frames: int, keep_ends: bool) -> np.ndarray:
    """``mask`` with runs of ``value`` shorter than ``min_frames`` flipped; with
    ``keep_ends`` the runs touching the first or last frame stay (they may go on outside)."""
    result = mask.copy()
    for start, stop in _runs(mask == value):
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
    """(F, 2) contacts with gaps shorter than MIN_GAP_SECONDS filled, then contacts shorter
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


def _mean_leg(skeleton: Skeleton, feet: tuple[Foot, Foot]) -> float:
    leg = 0.5 * (leg_length(skeleton, feet[0]) + leg_length(skeleton, feet[1]))
    if not leg > 0.0:
        raise PcaBlendError(
            f"the legs ending in '{skeleton.joints[feet[0].ankle].name}' and "
            f"'{skeleton.joints[feet[1].ankle].name}' have zero length: cannot scale contact thresholds"
        )
    return leg


def detect_contacts(clip: Clip, feet: tuple[Foot, Foot] | None = None) -> np.ndarray:
    """(F, 2) bool, columns [left, right]: True where the foot stands on the ground.

    A point (ankle or toe) stands when its height above its own ground level is below
    CONTACT_HEIGHT leg lengths and its horizontal speed below CONTACT_SPEED leg lengths per
    second; a foot stands when either of its points does (heel strike on the ankle, push-off
    on the toe). Each point's ground level is the GROUND_PERCENTILE of its heights over the
    clip, per foot (the ankle rides higher than the toe, and retargeted feet may stand at
    different levels), unless that lies over GROUND_SPREAD leg lengths above the other
    foot's. Flicker is removed (``remove_flicker``).
    """
    feet = find_feet(clip.skeleton) if feet is None else feet
    leg = _mean_leg(clip.skeleton, feet)
    if clip.frame_count == 0:
        return np.zeros((0, 2), dtype=bool)
    points = _feet_points(clip, feet)  # (F, 2 feet, 2 points, 3)
    heights = points[..., 1]
    ground = np.percentile(heights, GROUND_PERCENTILE, axis=0)  # (2 feet, 2 points)
    # A foot that never comes down (held up all clip long) must not get a ground of its own.
    shared = ground.min(axis=0)
    ground = np.where(ground - shared > GROUND_SPREAD * leg, shared, ground)
    low = heights - ground < CONTACT_HEIGHT * leg
    slow = _horizontal_speed(points, clip.frame_time) < CONTACT_SPEED * leg
    contacts = np.any(low & slow, axis=2)
    return remove_flicker(contacts, clip.frame_time)


def foot_skate(
    clip: Clip,
    contacts: np.ndarray,
    feet: tuple[Foot, Foot] | None = None,
    exclude: np.ndarray | None = None,
) -> FootSkate:
    """Mean horizontal speed of the ankle and toe points over the contact frames.

    ``contacts`` (F, 2) marks the frames each foot should stand still ([left, right]);
    ``exclude`` (F, 2), if given, drops foot-frames from the measure. The mean runs over the
    two points of every remaining foot-frame; with none left both speeds are 0.0.
    """
    feet = find_feet(clip.skeleton) if feet is None else feet
    contacts = np.asarray(contacts, dtype=bool)
    if contacts.shape != (clip.frame_count, 2):
        raise PcaBlendError(
            f"contacts of shape {contacts.shape} do not fit clip {clip.name!r} "
            f"({clip.frame_count} frames, 2 feet)"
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
    speed = _horizontal_speed(_feet_points(clip, feet), clip.frame_time)  # (F, 2 feet, 2 points)
    units = float(speed[contacts].mean())
    return FootSkate(units / leg, units, count)
