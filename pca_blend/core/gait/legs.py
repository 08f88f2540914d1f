"""Which joints of a leg's chain are its hip, knee, ankle and toe.

Read from the rest pose along a chain from the body down to the foot's lowest point:

- the *ankle* is the highest joint below which less than ANKLE_SHARE of the leg's length
  remains (the foot is short next to thigh and shin; a digitigrade leg's hock counts);
- the *knee* is the joint between the chain's top and the ankle nearest halfway along the
  bones;
- the *hip* is the joint whose rotation swings the thigh: the knee's parent, or where the
  thigh is split into segments (Rigify's ``DEF-thigh.L.001``: numbered, or lying on the
  straight line of the thigh; a zero-length joint is such a segment), the first segment.
  Segments split off by name are never knee or ankle;
- the *toe* is the ankle's child towards the lowest point below it (the ball of the foot),
  or the ankle's End Site when that is the lowest; none when nothing below the ankle lies
  lower than it.

Where the rest pose shows no legs, the joint names can say the same (``leg_by_words``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..motion.clip import Skeleton
from ..motion.limbs import lowest_below
from ..motion.rest import bone_length, distance_to_segment, rest_positions
from ..motion.roots import ancestors
from .joint_names import continues_parent, leg_part

# The foot (the ankle and below) is shorter than this share of the leg (hip socket to
# toe tip along the bones). Measured: CMU 131 0.17, CMU 137/142 0.21, the samples 0.20;
# the Fox's hock 0.30; the knee leaves 0.5 or more.
ANKLE_SHARE = 1.0 / 3.0
# A joint within this share of a bone's length from the straight line of that bone only
# splits it (CMU 131's hip lies 8% off the line from its LHipJoint to the knee).
SEGMENT_TOLERANCE = 0.01


@dataclass(frozen=True)
class Leg:
    """A leg's joints (indices into the skeleton's joints), as in ``feet.Foot``."""

    hip: int
    knee: int
    ankle: int
    toe: int | None
    toe_end_site: bool


def _path_along(skeleton: Skeleton, chain: Sequence[int]) -> np.ndarray:
    """Length along the bones from above ``chain[0]`` (its bone included) to each joint."""
    return np.cumsum([bone_length(skeleton, joint) for joint in chain])


def leg_above(skeleton: Skeleton, chain: Sequence[int], ankle_at: int) -> tuple[int, int] | None:
    """(hip, knee) of a chain whose ankle is ``chain[ankle_at]``: the knee nearest halfway
    from the chain's top to the ankle, the hip at the top of the knee's thigh bone."""
    path = _path_along(skeleton, chain)
    knees = [k for k in range(1, ankle_at) if not continues_parent(skeleton, chain[k])]
    if not knees:
        return None
    halfway = 0.5 * (path[0] + path[ankle_at])
    knee_at = min(knees, key=lambda k: abs(path[k] - halfway))
    positions = rest_positions(skeleton)
    hip_at = knee_at - 1
    # Up to the thigh's first segment: split by name, or lying on the line of the thigh.
    while hip_at > 0 and (continues_parent(skeleton, chain[hip_at]) or _splits_bone(
            positions[chain[hip_at]], positions[chain[hip_at - 1]], positions[chain[knee_at]])):
        hip_at -= 1
    if continues_parent(skeleton, chain[hip_at]):
        return None  # the thigh's first segment lies above the leg's own joints
    return chain[hip_at], chain[knee_at]


def _splits_bone(point: np.ndarray, start: np.ndarray, end: np.ndarray) -> bool:
    """Whether a joint lies on the straight bone from start to end (within SEGMENT_TOLERANCE
    of its length): it only splits that bone."""
    return distance_to_segment(point, start, end) <= SEGMENT_TOLERANCE * float(np.linalg.norm(end - start))


def toe_of(skeleton: Skeleton, ankle: int, up: np.ndarray) -> tuple[int | None, bool]:
    """(toe, toe_end_site) of an ankle: its child towards the lowest point below it (the
    ball of the foot), or its End Site when that is the lowest; none when the lowest point
    lies above the ankle."""
    lowest = lowest_below(skeleton, up, ankle)
    if lowest is None or float((lowest.position - rest_positions(skeleton)[ankle]) @ up) > 0.0:
        return None, False
    if lowest.joint == ankle:
        return ankle, True
    joint = lowest.joint
    while skeleton.joints[joint].parent != ankle:
        joint = skeleton.joints[joint].parent
    return joint, False


def leg_of_limb(skeleton: Skeleton, chain: Sequence[int], tip_end_site: bool, up: np.ndarray) -> Leg | None:
    """The leg's joints along a limb's own chain, or None when it is too short for them."""
    path = _path_along(skeleton, chain)
    total = path[-1] + (float(np.linalg.norm(skeleton.joints[chain[-1]].end_site)) if tip_end_site else 0.0)
    if not total > 0.0:
        return None
    ankle_at = next(
        (k for k in range(2, len(chain))
         if not continues_parent(skeleton, chain[k]) and total - path[k] <= ANKLE_SHARE * total),
        None,
    )
    if ankle_at is None:
        return None
    above = leg_above(skeleton, chain, ankle_at)
    if above is None:
        return None
    toe, toe_end_site = toe_of(skeleton, chain[ankle_at], up)
    return Leg(above[0], above[1], chain[ankle_at], toe, toe_end_site)


def leg_by_words(skeleton: Skeleton, side: str, up: np.ndarray) -> Leg | None:
    """One side's leg as the joint names say (LeftFoot, lfoot, Foot_L; knee and hip the
    nearest so named up the chain, else the next joints up), or None."""
    parts = [leg_part(joint.name) for joint in skeleton.joints]
    on_side = [i for i, (joint_side, _) in enumerate(parts) if joint_side == side]
    ankles = [i for i in on_side if parts[i][1] == "ankle"]
    toes = [i for i in on_side if parts[i][1] == "toe"]
    if ankles:
        ankle = ankles[0]
    elif toes and skeleton.joints[toes[0]].parent >= 0:
        ankle = skeleton.joints[toes[0]].parent  # a named toe hangs from the ankle
    else:
        return None
    chain = ancestors(skeleton, ankle)
    knee = next((i for i in chain if parts[i][1] == "knee"), chain[0] if chain else None)
    above_knee = chain[chain.index(knee) + 1:] if knee is not None else []
    if not above_knee:
        return None
    hip = next((i for i in above_knee if parts[i][1] == "hip"), above_knee[0])
    toe, toe_end_site = next(((i, False) for i in toes if skeleton.joints[i].parent == ankle), None) or toe_of(skeleton, ankle, up)
    return Leg(hip, knee, ankle, toe, toe_end_site)
