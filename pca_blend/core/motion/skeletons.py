"""Do two clips share a skeleton? Joints are matched by name, tolerating the usual prefixes.

Rigs name the same bone differently: Mixamo's ``mixamorig:Hips`` (or ``mixamorig7:Hips``
after a second import), a namespace before ``:`` or ``|`` (``Armature|Hips``), Rigify's
deform bones ``DEF-spine``. Joints match by their exact names first, then by the name left
once those prefixes are dropped (`canonical_name`), where that is unique on both sides.
Helper leaf joints that carry no motion and that the other clip lacks (the ``*_end`` bones
Blender's FBX exporter adds) can be dropped (`helper_leaves`, `without_joints`).
"""

from __future__ import annotations

import re
from dataclasses import replace
from typing import Iterable, Sequence

import numpy as np

from ..errors import PcaBlendError
from ..motion.clip import POSITION_CHANNELS, ROTATION_CHANNELS, Clip, Skeleton
from ..rotations.euler import euler_to_matrix, matrix_to_euler, unwrap
from .rest import skeleton_size

MAX_DIFFERENCES_SHOWN = 3
MAX_NAMES_SHOWN = 3
NAMESPACE_SEPARATORS = re.compile(r"[:|]")
NAME_PREFIXES = ("DEF-",)  # Rigify's deform bones
# A position channel within this fraction of the skeleton's size (plus the 6 decimals BVH
# writers print) of the joint's offset on every frame holds the offset: it moves nothing.
OFFSET_TOLERANCE = 1e-5
PRINTED_TOLERANCE = 1e-6


def canonical_name(name: str) -> str:
    """The joint name without namespace (``mixamorig:``, ``Armature|``) or ``DEF-`` prefix."""
    base = NAMESPACE_SEPARATORS.split(name)[-1]
    for prefix in NAME_PREFIXES:
        if base.startswith(prefix) and len(base) > len(prefix):
            base = base[len(prefix):]
    return base or name


def match_joint_names(names_a: Sequence[str], names_b: Sequence[str]) -> dict[str, str]:
    """A's joint name -> B's for the joints that match: equal names, then equal canonical
    names among the rest where each side has that canonical name once."""
    matched = {name: name for name in names_a if name in set(names_b)}
    rest_a = [name for name in names_a if name not in matched]
    rest_b = [name for name in names_b if name not in matched.values()]

    def unique_by_canonical(names: list[str]) -> dict[str, str]:
        by_canonical: dict[str, list[str]] = {}
        for name in names:
            by_canonical.setdefault(canonical_name(name), []).append(name)
        return {canonical: found[0] for canonical, found in by_canonical.items() if len(found) == 1}

    canonical_b = unique_by_canonical(rest_b)
    for canonical, name_a in unique_by_canonical(rest_a).items():
        if canonical in canonical_b:
            matched[name_a] = canonical_b[canonical]
    return matched


def _joint_pairs(skeleton_a: Skeleton, skeleton_b: Skeleton) -> dict[str, str]:
    return match_joint_names(skeleton_a.joint_names, skeleton_b.joint_names)


def _unmatched(names: list[str], here: str, there: str) -> str:
    """One line naming the first few joints of one side that the other lacks, and how many."""
    if len(names) == 1:
        return f"joint '{names[0]}' is in {here} but not in {there}"
    shown = ", ".join(f"'{name}'" for name in names[:MAX_NAMES_SHOWN])
    more = len(names) - MAX_NAMES_SHOWN
    return f"{len(names)} joints are in {here} but not in {there}: {shown}" + (f" and {more} more" if more > 0 else "")


def layout_differences(clip_a: Clip, clip_b: Clip) -> list[str]:
    """Every way the two hierarchies differ: joints only one side has (one line per side),
    then the matched joints' channel layouts or rotation orders."""
    pairs = _joint_pairs(clip_a.skeleton, clip_b.skeleton)
    joints_b = {j.name: j for j in clip_b.skeleton.joints}
    differences = []
    only_a = [j.name for j in clip_a.skeleton.joints if j.name not in pairs]
    only_b = [j.name for j in clip_b.skeleton.joints if j.name not in set(pairs.values())]
    if only_a:
        differences.append(_unmatched(only_a, "A", "B"))
    if only_b:
        differences.append(_unmatched(only_b, "B", "A"))
    for joint_a in clip_a.skeleton.joints:
        if joint_a.name not in pairs:
            continue
        joint_b = joints_b[pairs[joint_a.name]]
        name = joint_a.name if joint_a.name == joint_b.name else f"{joint_a.name}' / '{joint_b.name}"
        order_a, order_b = joint_a.rotation_order, joint_b.rotation_order
        if order_a != order_b:
            differences.append(
                f"joint '{name}' rotates {order_a or 'not at all'} in A but {order_b or 'not at all'} in B"
            )
        elif joint_a.channels != joint_b.channels:
            differences.append(
                f"joint '{name}' has channels {' '.join(joint_a.channels)} in A "
                f"but {' '.join(joint_b.channels)} in B"
            )
    return differences


def check_same_layout(clip_a: Clip, clip_b: Clip) -> None:
    """Raise naming the unmatched joints of each side and the first other differences if the
    clips cannot be blended channel by channel."""
    differences = layout_differences(clip_a, clip_b)
    if differences:
        unmatched = [d for d in differences if " but not in " in d]
        others = [d for d in differences if " but not in " not in d]
        shown = unmatched + others[:MAX_DIFFERENCES_SHOWN]
        more = len(others) - MAX_DIFFERENCES_SHOWN
        suffix = f" (and {more} more)" if more > 0 else ""
        raise PcaBlendError(
            f"the skeletons of A ({clip_a.source or clip_a.name}) and B "
            f"({clip_b.source or clip_b.name}) differ: {'; '.join(shown)}{suffix}"
        )


def rotation_columns_matching(reference: Clip, other: Clip) -> np.ndarray:
    """Rotation columns of `other`, ordered to line up with `reference`'s rotation columns.

    The layouts must already agree (`check_same_layout`); only the joint order and the names'
    prefixes may differ.
    """
    pairs = _joint_pairs(reference.skeleton, other.skeleton)
    columns_by_label = {label: i for i, label in enumerate(other.skeleton.channel_labels())}
    reference_labels = reference.skeleton.channel_labels()
    columns = []
    for column in reference.skeleton.rotation_columns():
        joint, channel = reference_labels[column].rsplit(".", 1)
        columns.append(columns_by_label[f"{pairs[joint]}.{channel}"])
    return np.array(columns, dtype=int)


def conformed(reference: Clip, other: Clip) -> Clip:
    """`other` made to `reference`'s layout where that changes no motion: its matched joints
    take the reference's names; three rotation channels in another order are the same
    rotations in the reference's order; position channels the reference has and it lacks
    hold its own offset (a BVH position channel replaces the offset), and position channels
    it has and the reference lacks are dropped where they hold the offset on every frame (a
    Z-up BVH of Blender's exporter gives every joint six channels). Anything else, such as
    unmatched joints, is left for `check_same_layout` to name."""
    pairs = {b: a for a, b in _joint_pairs(reference.skeleton, other.skeleton).items()}
    reference_joints = {j.name: j for j in reference.skeleton.joints}
    tolerance = OFFSET_TOLERANCE * skeleton_size(other.skeleton) + PRINTED_TOLERANCE
    joints, columns = [], []
    for index, joint in enumerate(other.skeleton.joints):
        values = dict(zip(joint.channels, other.motion[:, other.skeleton.channel_columns(index)].T))
        target = reference_joints.get(pairs.get(joint.name, ""))
        channels = joint.channels
        if target is not None:
            order, target_order = joint.rotation_order, target.rotation_order
            reordered = len(order) == 3 and len(target_order) == 3 and order != target_order
            if reordered:
                angles = np.stack([values.pop(f"{axis}rotation") for axis in order], axis=-1)
                turned = unwrap(matrix_to_euler(euler_to_matrix(angles, order), target_order))
                values.update((f"{axis}rotation", turned[:, k]) for k, axis in enumerate(target_order))
            extra = {k: c for k, c in enumerate(POSITION_CHANNELS) if c not in target.channels and c in values}
            if extra and all(np.all(np.abs(values[c] - joint.offset[k]) <= tolerance) for k, c in extra.items()):
                for channel in extra.values():
                    del values[channel]  # they hold the offset: nothing is lost
            for k, channel in enumerate(POSITION_CHANNELS):
                if channel in target.channels and channel not in values:
                    values[channel] = np.full(other.frame_count, float(joint.offset[k]))
            if set(values) == set(target.channels):
                channels = target.channels
            elif reordered:  # its own layout, the rotation channels in the new order
                rotations = iter(f"{axis}rotation" for axis in target_order)
                channels = tuple(next(rotations) if c in ROTATION_CHANNELS else c for c in joint.channels)
        joints.append(replace(joint, name=target.name if target is not None else joint.name, channels=channels))
        columns.extend(values[channel] for channel in channels)
    motion = np.stack(columns, axis=1) if columns else np.zeros((other.frame_count, 0))
    return other.with_motion(motion, skeleton=Skeleton(tuple(joints)))


def helper_leaves(clip: Clip, other: Clip, still: Iterable[str]) -> list[str]:
    """Joints of `clip` that carry no motion (in `still`: the action keys nothing of them),
    that `other` lacks (no name match) and that have no joints below them but such ones:
    helper bones such as the ``*_end`` leaf bones of Blender's FBX exporter. Dropping them
    (`without_joints`) changes no other joint's motion. Never every joint."""
    still = set(still)
    skeleton = clip.skeleton
    matched = set(_joint_pairs(clip.skeleton, other.skeleton))
    children: dict[int, list[int]] = {}
    for index, joint in enumerate(skeleton.joints):
        children.setdefault(joint.parent, []).append(index)
    dropped: set[int] = set()
    for index in reversed(range(len(skeleton.joints))):  # children come after their parents
        name = skeleton.joints[index].name
        if name in still and name not in matched and all(c in dropped for c in children.get(index, [])):
            dropped.add(index)
    if len(dropped) == len(skeleton.joints):
        return []
    return [skeleton.joints[index].name for index in sorted(dropped)]


def without_joints(clip: Clip, names: Iterable[str]) -> Clip:
    """The clip without the named joints and their channels. Each must have no joint below it
    but named ones; where a parent keeps no child, the first dropped child's offset becomes
    its End Site (the bone's end, as a BVH file marks it)."""
    drop = set(names)
    skeleton = clip.skeleton
    unknown = drop - set(skeleton.joint_names)
    if unknown:
        raise PcaBlendError(f"cannot drop joint '{sorted(unknown)[0]}': the clip has no such joint")
    for joint in skeleton.joints:
        if joint.parent >= 0 and skeleton.joints[joint.parent].name in drop and joint.name not in drop:
            raise PcaBlendError(f"cannot drop joint '{skeleton.joints[joint.parent].name}': "
                                f"joint '{joint.name}' below it stays")
    kept = [i for i, joint in enumerate(skeleton.joints) if joint.name not in drop]
    new_index = {old: new for new, old in enumerate(kept)}
    joints = []
    for old in kept:
        joint = skeleton.joints[old]
        end_site = joint.end_site
        below = [i for i, j in enumerate(skeleton.joints) if j.parent == old]
        if below and all(skeleton.joints[i].name in drop for i in below) and end_site is None:
            end_site = np.asarray(skeleton.joints[below[0]].offset, dtype=float).copy()
        joints.append(replace(joint, parent=new_index.get(joint.parent, -1), end_site=end_site))
    columns = [c for old in kept for c in skeleton.channel_columns(old)]
    return clip.with_motion(clip.motion[:, columns], skeleton=Skeleton(tuple(joints)))
