"""Limbs that hang from the body to the bottom of the rest pose, in mirrored pairs.

What a leg looks like, whatever the joints are called: in the rest pose it leaves the body
downwards (along the up axis) and ends at the bottom of the skeleton, and it has a mirror
image on the other side of the body. Read from the rest pose:

- the *low ends* are the End Sites and the joints without children within LOW_SHARE of
  the skeleton's height above its lowest point; ends whose joints hang from one low joint
  (toes and heel from the ankle) form one *foot*, ending in its lowest point;
- *helper bones* are side branches lying along a sibling's bone (twist and share bones of
  the thigh or calf): never a foot;
- a foot is a limb's end when another foot mirrors it (the same bones, as long and as
  steep, hanging from a common joint, ending at the same height elsewhere): a tail or a
  head hanging low has no mirror image;
- the limb's own joints are those below the joint it shares with the nearest other limb,
  and the limb must hang: it drops along up by at least HANG_SHARE of its length.

Both the up axis (``axes.find_up_axis``) and the feet (``gait.feet``) are read from these.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .clip import Skeleton
from .rest import RestPoint, bone_length, rest_points, rest_positions
from .roots import ancestors, common_ancestor

# Share of the skeleton's height (along up) above its lowest point where feet end. Feet end
# at the bottom (the Fox's front paws 8% up); hands hanging at the sides end 35% up or more.
LOW_SHARE = 0.2
# A side branch is a helper bone when all of it lies within this share of a sibling's bone
# length from that bone.
HELPER_TOLERANCE = 0.05
# Mirror images have bones as long and as steep, and ends as high, within this share of
# the longer limb's length (CMU 131's legs differ by 8% in one toe bone: 0.9% of the leg).
MIRROR_TOLERANCE = 0.1
# Points this close in height (share of the skeleton's height) are as low as each other.
TIE_SHARE = 0.01
# A limb hangs when its end lies below the joint it hangs from by at least this share of
# its length along the bones (legs: 0.65-0.8; an arm read along a wrong up axis: near 0).
HANG_SHARE = 0.5


@dataclass(frozen=True)
class Limb:
    """A chain hanging from the body to a low end."""

    chain: tuple[int, ...]  # its own joints, top to bottom (below ``branch``), ending at ``tip.joint``
    branch: int  # the joint it hangs from, shared with the nearest other limb
    tip: RestPoint  # its lowest point: a joint or an End Site of ``chain[-1]``


@dataclass(frozen=True)
class LimbSearch:
    """The limbs found, and what was seen on the way (to say why there are none)."""

    limbs: tuple[Limb, ...]  # limbs 2i and 2i + 1 are mirror images
    low_ends: tuple[int, ...]  # joints that carry the lowest point of each low foot
    paired_ends: tuple[int, ...]  # those of them with a mirror image


class _Shape:
    """The rest pose of a skeleton seen along one up direction."""

    def __init__(self, skeleton: Skeleton, up: np.ndarray):
        self.skeleton = skeleton
        self.up = np.asarray(up, dtype=float)
        self.positions = rest_positions(skeleton)
        self.points = rest_points(skeleton)
        heights = np.array([point.position @ self.up for point in self.points])
        self.ground = float(heights.min())
        self.height = float(heights.max() - self.ground)
        self.above = [ancestors(skeleton, index) for index in range(len(skeleton.joints))]
        self.points_of = [[] for _ in skeleton.joints]  # joint -> indices of its points
        for k, point in enumerate(self.points):
            self.points_of[point.joint].append(k)

    def subtree(self, index: int) -> list[int]:
        """``index`` and every joint below it, depth first."""
        joints, stack = [], [index]
        while stack:
            joint = stack.pop()
            joints.append(joint)
            stack.extend(reversed(self.skeleton.children_of(joint)))
        return joints

    def level(self, position: np.ndarray) -> float:
        """Height above the lowest point of the rest pose."""
        return float(position @ self.up) - self.ground

    def lca(self, first: int, second: int) -> int:
        return common_ancestor(self.skeleton, first, second)

    def path(self, top: int, point: RestPoint) -> float:
        """Length along the bones from joint ``top`` down to a point below it."""
        length = float(np.linalg.norm(self.skeleton.joints[point.joint].end_site)) if point.end_site else 0.0
        joint = point.joint
        while joint != top and joint >= 0:
            length += bone_length(self.skeleton, joint)
            joint = self.skeleton.joints[joint].parent
        return length

    def below(self, top: int, joint: int) -> list[int]:
        """The joints from just below ``top`` down to ``joint``, top first."""
        chain = [joint]
        for parent in self.above[joint]:
            if parent == top:
                break
            chain.append(parent)
        return chain[::-1]


def _subtree_points(shape: _Shape, index: int) -> np.ndarray:
    """(P, 3) the rest positions of a joint, the joints below it and their End Sites."""
    return np.array([shape.points[k].position for joint in shape.subtree(index) for k in shape.points_of[joint]])


def _helper_joints(shape: _Shape) -> set[int]:
    """Joints of side branches that lie along a sibling's bone (twist and share bones), with
    everything below them."""
    helpers: set[int] = set()
    for parent in range(len(shape.skeleton.joints)):
        siblings = list(shape.skeleton.children_of(parent))
        if len(siblings) < 2:
            continue
        # Every sibling's bone at once: a face or a hand has hundreds of siblings.
        start = shape.positions[parent]
        along = shape.positions[siblings] - start  # (S, 3)
        squared = np.einsum("si,si->s", along, along)
        lengths = np.sqrt(squared)
        usable = lengths > 0.0
        safe = np.where(usable, squared, 1.0)
        for position, child in enumerate(siblings):
            points = _subtree_points(shape, child) - start  # (P, 3)
            t = np.clip(points @ along.T / safe, 0.0, 1.0)  # (P, S) along each bone
            gaps = points[:, None, :] - t[:, :, None] * along[None, :, :]
            distances = np.sqrt(np.einsum("psi,psi->ps", gaps, gaps))
            along_bone = usable & (distances <= HELPER_TOLERANCE * lengths).all(axis=0)
            along_bone[position] = False
            if along_bone.any():
                helpers.add(child)
    return helpers | {j for j in range(len(shape.skeleton.joints)) if helpers & set(shape.above[j])}


def _low_feet(shape: _Shape, helpers: set[int]) -> list[RestPoint]:
    """The lowest point of each low foot: low ends grouped by a low common joint.

    Two low ends belong to one foot when the joint they share lowest (their common ancestor)
    is itself low. Found joint by joint rather than pair by pair: at a low joint, the ends
    below it that meet there (ends of the joint itself, or below two of its children) join.
    """
    low_share = LOW_SHARE * shape.height
    skeleton = shape.skeleton
    # Ends only: a joint with children (a root bone on the floor) is no foot.
    ends = [p for p in shape.points if p.end_site or not skeleton.children_of(p.joint)]
    low = [p for p in ends if p.joint not in helpers and shape.level(p.position) <= low_share]
    low_of: dict[int, list[int]] = {}
    for k, point in enumerate(low):
        low_of.setdefault(point.joint, []).append(k)
    group = list(range(len(low)))

    def find(k: int) -> int:
        while group[k] != k:
            group[k] = group[group[k]]
            k = group[k]
        return k

    def union(members: list[int]) -> None:
        for k in members[1:]:
            group[find(k)] = find(members[0])

    # Bottom up (children after parents in file order, so in reverse), each joint's ends
    # below it are known from its children's.
    below: dict[int, list[int]] = {}
    for joint in reversed(range(len(skeleton.joints))):
        own = low_of.get(joint, [])
        branches = [below[c] for c in skeleton.children_of(joint) if below.get(c)]
        members = own + [k for branch in branches for k in branch]
        if members and shape.level(shape.positions[joint]) <= low_share:
            if (own and len(members) >= 2) or len(branches) >= 2:
                union(members)
        if members:
            below[joint] = members
        for c in skeleton.children_of(joint):
            below.pop(c, None)
    feet_members: dict[int, list[RestPoint]] = {}
    for k in range(len(low)):
        feet_members.setdefault(find(k), []).append(low[k])
    # Feet in the file order of their first end.
    return [_lowest(shape, members) for members in feet_members.values()]


def _lowest(shape: _Shape, members: list[RestPoint], top: int | None = None) -> RestPoint:
    """The lowest of some points; of points as low (within TIE_SHARE of the skeleton's
    height: a toe tip and a heel), the one furthest along the bones from ``top`` (their
    common joint by default): the toe tip."""
    if top is None:
        top = members[0].joint
        for point in members[1:]:
            top = shape.lca(top, point.joint)
    bottom = min(shape.level(p.position) for p in members)
    near = [p for p in members if shape.level(p.position) <= bottom + TIE_SHARE * shape.height]
    return max(near, key=lambda p: shape.path(top, p))


def lowest_below(skeleton: Skeleton, up: np.ndarray, joint: int) -> RestPoint | None:
    """The lowest point below a joint (its End Site, the joints and End Sites under it),
    the toe tip rather than the heel (``_lowest``); None if there is none."""
    shape = _Shape(skeleton, up)
    members = [p for p in shape.points
               if (p.joint == joint and p.end_site) or joint in shape.above[p.joint]]
    return _lowest(shape, members, joint) if members else None


def _bones(shape: _Shape, top: int, tip: RestPoint) -> list[np.ndarray]:
    """Offsets of the bones from joint ``top`` down to a point (an End Site's last)."""
    bones = [np.asarray(shape.skeleton.joints[j].offset, dtype=float) for j in shape.below(top, tip.joint)]
    if tip.end_site:
        bones.append(np.asarray(shape.skeleton.joints[tip.joint].end_site, dtype=float))
    return bones


def _mirror_mismatch(shape: _Shape, first: RestPoint, second: RestPoint) -> float | None:
    """How far two feet are from mirror images (share of the longer limb), or None."""
    top = shape.lca(first.joint, second.joint)
    if top < 0 or top in (first.joint, second.joint):
        return None
    bones = _bones(shape, top, first), _bones(shape, top, second)
    if len(bones[0]) != len(bones[1]):
        return None
    length = max(sum(float(np.linalg.norm(b)) for b in chain) for chain in bones)
    if length == 0.0:
        return None
    apart = first.position - second.position
    if np.linalg.norm(apart - (apart @ shape.up) * shape.up) <= MIRROR_TOLERANCE * length:
        return None  # one point, or one above the other: not two sides of a body
    gaps = [abs(shape.level(first.position) - shape.level(second.position))]
    for a, b in zip(*bones):
        gaps += [abs(float(np.linalg.norm(a) - np.linalg.norm(b))), abs(float((a - b) @ shape.up))]
    mismatch = max(gaps) / length
    return mismatch if mismatch <= MIRROR_TOLERANCE else None


def _pairs(shape: _Shape, feet: list[RestPoint]) -> list[tuple[int, int]]:
    """Mirror pairs among the feet, the closest matches first taken."""
    scored = []
    for a in range(len(feet)):
        for b in range(a + 1, len(feet)):
            mismatch = _mirror_mismatch(shape, feet[a], feet[b])
            if mismatch is not None:
                scored.append((mismatch, a, b))
    taken: set[int] = set()
    pairs = []
    for _, a, b in sorted(scored):
        if a not in taken and b not in taken:
            pairs.append((a, b))
            taken |= {a, b}
    return pairs


def _limbs(shape: _Shape, feet: list[RestPoint], pairs: list[tuple[int, int]]) -> tuple[Limb, ...]:
    """Limbs of the paired feet, limb 2i and 2i + 1 from pair i; pairs whose limbs do not
    hang are dropped, and the others' branches found again without them."""
    while pairs:
        ends = [k for pair in pairs for k in pair]
        limbs = []
        for k in ends:
            shared = [shape.lca(feet[k].joint, feet[m].joint) for m in ends if m != k]
            branch = max(shared, key=lambda joint: len(shape.above[joint]))
            limbs.append(Limb(tuple(shape.below(branch, feet[k].joint)), branch, feet[k]))
        hanging = [_hangs(shape, limbs[2 * i]) and _hangs(shape, limbs[2 * i + 1]) for i in range(len(pairs))]
        if all(hanging):
            return tuple(limbs)
        pairs = [pair for pair, hangs in zip(pairs, hanging) if hangs]
    return ()


def _hangs(shape: _Shape, limb: Limb) -> bool:
    length = shape.path(limb.branch, limb.tip)
    drop = shape.level(shape.positions[limb.branch]) - shape.level(limb.tip.position)
    return length > 0.0 and drop >= HANG_SHARE * length


def find_limbs(skeleton: Skeleton, up: np.ndarray) -> LimbSearch:
    """The limbs hanging to the bottom of the rest pose along ``up`` (a unit (3,) vector),
    in mirrored pairs: limbs 2i and 2i + 1 are mirror images."""
    shape = _Shape(skeleton, up)
    if not shape.height > 0.0:
        return LimbSearch((), (), ())
    feet = _low_feet(shape, _helper_joints(shape))
    pairs = _pairs(shape, feet)
    return LimbSearch(
        _limbs(shape, feet, pairs),
        tuple(foot.joint for foot in feet),
        tuple(feet[k].joint for pair in pairs for k in pair),
    )
