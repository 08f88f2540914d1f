"""The feet of a skeleton, from its shape: hip, knee, ankle and toe of every leg.

The legs are the limbs that hang from the body to the bottom of the rest pose in mirrored
pairs (``motion.limbs``): two for a biped, four for a quadruped; ``gait.legs`` reads hip,
knee, ankle and toe along each. Where the rest pose shows no legs, the joint names decide.

Left and right come from the joints' names when every pair has one of each; otherwise from
the side of the body: left = up x forward, forward being the way the toes point from the
ankles (when they clearly point one way) or the file convention (+Z for Y up, -Y for Z up;
either way left is +X). Feet are returned pair by pair from the back to the front, each
pair (left, right).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import PcaBlendError
from ..motion.axes import up_vector
from ..motion.clip import Skeleton
from ..motion.limbs import find_limbs
from ..motion.rest import bone_length, rest_positions
from ..motion.roots import ancestors, common_ancestor, depth, top_joint
from .joint_names import side_of
from .legs import Leg, leg_above, leg_by_words, leg_of_limb, toe_of

SIDES = ("left", "right")
# The toes point one way when the mean of their ankle-to-toe directions across the ground
# is at least this long (a unit each): more than 30 degrees from the vertical.
FORWARD_CLEAR = 0.5
_CONVENTIONAL_FORWARD = {"y": np.array([0.0, 0.0, 1.0]), "z": np.array([0.0, -1.0, 0.0])}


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


def leg_length(skeleton: Skeleton, foot: Foot) -> float:
    """Hip to ankle along the chain, in file units: the sum of the bone offsets below the hip."""
    length = 0.0
    joint = foot.ankle
    while joint != foot.hip and joint >= 0:
        length += bone_length(skeleton, joint)
        joint = skeleton.joints[joint].parent
    return length


def _toe_point(skeleton: Skeleton, leg: Leg, positions: np.ndarray) -> np.ndarray:
    if leg.toe is None:
        return positions[leg.ankle]
    if leg.toe_end_site:
        return positions[leg.toe] + np.asarray(skeleton.joints[leg.toe].end_site, dtype=float)
    return positions[leg.toe]


def _forward(skeleton: Skeleton, legs: Sequence[Leg], up: str) -> np.ndarray:
    """(3,) unit forward direction in the ground plane: the way the toes point, when they
    clearly point one way, else the file convention."""
    positions = rest_positions(skeleton)
    vertical = up_vector(up)
    total = np.zeros(3)
    for leg in legs:
        step = _toe_point(skeleton, leg, positions) - positions[leg.ankle]
        length = float(np.linalg.norm(step))
        if length > 0.0:
            total += (step - (step @ vertical) * vertical) / length
    if np.linalg.norm(total) >= FORWARD_CLEAR * len(legs) > 0:
        return total / np.linalg.norm(total)
    return _CONVENTIONAL_FORWARD[up]


def _sides_by_name(skeleton: Skeleton, leg: Leg) -> str | None:
    """The side the leg's joint names agree on (None if they give none or disagree)."""
    joints = [leg.hip, leg.knee, leg.ankle] + ([leg.toe] if leg.toe is not None else [])
    sides = {side_of(skeleton.joints[j].name) for j in joints} - {None}
    return sides.pop() if len(sides) == 1 else None


def _lateral(skeleton: Skeleton, legs: Sequence[Leg], up: str) -> np.ndarray:
    """Each leg's ankle along the body's left (up x forward) direction."""
    left = np.cross(up_vector(up), _forward(skeleton, legs, up))
    positions = rest_positions(skeleton)
    return np.array([positions[leg.ankle] @ left for leg in legs])


def _feet_of_pairs(skeleton: Skeleton, pairs: list[tuple[Leg, Leg]], up: str) -> tuple[Foot, ...]:
    """Feet pair by pair from the back to the front, each pair (left, right)."""
    legs = [leg for pair in pairs for leg in pair]
    named = [(_sides_by_name(skeleton, a), _sides_by_name(skeleton, b)) for a, b in pairs]
    if all(set(sides) == set(SIDES) for sides in named):
        ordered = [(a, b) if sides == SIDES else (b, a) for (a, b), sides in zip(pairs, named)]
    else:
        lateral = _lateral(skeleton, legs, up)
        ordered = [(a, b) if lateral[2 * k] >= lateral[2 * k + 1] else (b, a) for k, (a, b) in enumerate(pairs)]
    forward = _forward(skeleton, legs, up)
    positions = rest_positions(skeleton)
    ordered.sort(key=lambda pair: float((positions[pair[0].ankle] + positions[pair[1].ankle]) @ forward))
    return tuple(
        Foot(side, leg.hip, leg.knee, leg.ankle, leg.toe, leg.toe_end_site)
        for pair in ordered for side, leg in zip(SIDES, pair)
    )


def _quoted(skeleton: Skeleton, joints: Sequence[int]) -> str:
    return ", ".join(f"'{skeleton.joints[j].name}'" for j in joints)


def _feet_by_shape(skeleton: Skeleton, up: str) -> tuple[Foot, ...] | str:
    """The feet from the rest pose's shape, or why there are none."""
    vertical = up_vector(up)
    search = find_limbs(skeleton, vertical)
    if not search.limbs:
        if not search.low_ends:
            return "no End Site or end joint lies near the bottom of the rest pose"
        if not search.paired_ends:
            return (f"the ends near the bottom of the rest pose (at {_quoted(skeleton, search.low_ends)}) "
                    f"have no mirror images on the other side of the body")
        return (f"the mirrored ends near the bottom (at {_quoted(skeleton, search.paired_ends)}) "
                f"do not hang down from the body")
    pairs = []
    for k in range(0, len(search.limbs), 2):
        legs = [leg_of_limb(skeleton, limb.chain, limb.tip.end_site, vertical) for limb in search.limbs[k:k + 2]]
        if legs[0] is not None and legs[1] is not None:
            pairs.append((legs[0], legs[1]))
    if not pairs:
        ends = [limb.tip.joint for limb in search.limbs]
        return f"the limbs ending at {_quoted(skeleton, ends)} are too short for hip, knee and ankle"
    return _feet_of_pairs(skeleton, pairs, up)


def _feet_by_words(skeleton: Skeleton, up: str) -> tuple[Foot, Foot] | None:
    """(left, right) as the joint names say, or None."""
    legs = [leg_by_words(skeleton, side, up_vector(up)) for side in SIDES]
    if legs[0] is None or legs[1] is None:
        return None
    if {legs[0].hip, legs[0].knee, legs[0].ankle} & {legs[1].hip, legs[1].knee, legs[1].ankle}:
        return None  # a joint of both legs (the pelvis as a hip): not two legs
    return tuple(Foot(side, leg.hip, leg.knee, leg.ankle, leg.toe, leg.toe_end_site) for side, leg in zip(SIDES, legs))


def _all_joints(skeleton: Skeleton) -> str:
    return "the skeleton's joints are " + ", ".join(joint.name for joint in skeleton.joints)


def _feet_by_name(skeleton: Skeleton, up: str, names: Sequence[str]) -> tuple[Foot, ...]:
    """The feet whose ankles are named, in that order; hip and knee found up each chain."""
    known = {joint.name: index for index, joint in enumerate(skeleton.joints)}
    ankles = []
    for name in names:
        if name not in known:
            raise PcaBlendError(f"no joint named '{name}' to use as an ankle: {_all_joints(skeleton)}")
        if known[name] in ankles:
            raise PcaBlendError(f"ankle joint '{name}' is named twice")
        ankles.append(known[name])
    vertical = up_vector(up)
    positions = rest_positions(skeleton)
    legs = []
    for ankle in ankles:
        for other in ankles:
            if other != ankle and ankle in ancestors(skeleton, other):
                raise PcaBlendError(
                    f"ankle joint '{skeleton.joints[ankle].name}' lies above the other ankle joint "
                    f"'{skeleton.joints[other].name}' in the hierarchy: name one joint per leg"
                )
        shared = [common_ancestor(skeleton, ankle, other) for other in ankles if other != ankle]
        branch = max(shared, key=lambda joint: depth(skeleton, joint)) if shared else top_joint(skeleton)
        chain = [ankle]
        for joint in ancestors(skeleton, ankle):
            if joint == branch:
                break
            chain.append(joint)
        chain.reverse()
        # The rest pose need not show a standing leg here: only the joints above count.
        above = leg_above(skeleton, chain, len(chain) - 1)
        if above is None:
            where = "it is the top joint" if branch == ankle else (
                f"no knee and hip joints between it and '{skeleton.joints[branch].name}'")
            raise PcaBlendError(
                f"joint '{skeleton.joints[ankle].name}' has no leg above it ({where}): {_all_joints(skeleton)}"
            )
        toe, toe_end_site = toe_of(skeleton, ankle, vertical)
        legs.append(Leg(above[0], above[1], ankle, toe, toe_end_site))
    sides = [_sides_by_name(skeleton, leg) for leg in legs]
    if None in sides:
        lateral = _lateral(skeleton, legs, up)
        centre = float(lateral.mean()) if len(legs) > 1 else float(
            positions[top_joint(skeleton)] @ np.cross(vertical, _forward(skeleton, legs, up)))
        sides = ["left" if value >= centre else "right" for value in lateral]
    return tuple(Foot(side, leg.hip, leg.knee, leg.ankle, leg.toe, leg.toe_end_site) for side, leg in zip(sides, legs))


def find_feet(skeleton: Skeleton, up: str = "y", names: Sequence[str] | None = None) -> tuple[Foot, ...]:
    """The feet of a skeleton whose up axis is ``up`` ('y' or 'z').

    Found from the rest pose's shape: pair by pair from the back to the front, each pair
    (left, right), so a biped gives (left, right) and a quadruped (hind left, hind right,
    front left, front right). Where the rest pose shows no legs (rigs whose rest pose lays
    every bone along one axis), (left, right) as the joint names say (LeftFoot, lfoot,
    Foot_L, ...). With ``names`` (ankle joint names), exactly those feet in that order,
    hip and knee found up each chain.
    """
    if names is not None:
        return _feet_by_name(skeleton, up, list(names))
    feet = _feet_by_shape(skeleton, up)
    if isinstance(feet, str):
        feet = _feet_by_words(skeleton, up) or feet
    if isinstance(feet, str):
        top = skeleton.joints[top_joint(skeleton)].name
        raise PcaBlendError(
            f"cannot find the feet of the skeleton (top joint '{top}', up axis {up.upper()}): looked "
            f"for legs (hip, knee, ankle) hanging down from the body in mirrored pairs to the bottom "
            f"of the rest pose, but {feet}; nor are a left and a right foot named (LeftFoot, lfoot, "
            f"Foot_L, ...); name the ankle joints to use instead"
        )
    return feet


def _pair_distance(skeleton: Skeleton, root: int, joint: int) -> int:
    """Joints between two joints of the tree, counting steps both ways."""
    shared = common_ancestor(skeleton, root, joint)
    return depth(skeleton, root) + depth(skeleton, joint) - 2 * depth(skeleton, shared)


def gait_pair(feet: Sequence[Foot], skeleton: Skeleton, root: str | None = None) -> tuple[int, int]:
    """Indices (left, right) of the pair of feet that sets the gait cycles: of the left and
    right feet matched into pairs (those hanging from the deepest common joint, of equal
    leg length), the pair hanging nearest ``root`` (a joint name; the top joint by default)."""
    lefts = [k for k, foot in enumerate(feet) if foot.side == "left"]
    rights = [k for k, foot in enumerate(feet) if foot.side == "right"]
    if not lefts or not rights:
        present = ", ".join(f"{foot.side} '{skeleton.joints[foot.ankle].name}'" for foot in feet) or "none"
        raise PcaBlendError(f"gait cycles need a left and a right foot; the feet are: {present}")
    names = skeleton.joint_names
    if root is not None and root not in names:
        raise PcaBlendError(f"no joint named '{root}' to take as the root of the gait pair")
    root_index = top_joint(skeleton) if root is None else names.index(root)
    pairs = []
    free = list(rights)
    for left in lefts:
        if not free:
            break

        def match(right: int) -> tuple[int, float]:
            shared = common_ancestor(skeleton, feet[left].ankle, feet[right].ankle)
            legs = abs(leg_length(skeleton, feet[left]) - leg_length(skeleton, feet[right]))
            return -depth(skeleton, shared), legs

        right = min(free, key=match)
        free.remove(right)
        pairs.append((left, right))
    return min(
        pairs,
        key=lambda pair: _pair_distance(
            skeleton, root_index, common_ancestor(skeleton, feet[pair[0]].ankle, feet[pair[1]].ankle)),
    )
