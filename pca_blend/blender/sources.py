"""What a blend reads: a source is an armature and one of its actions (any rig, any file).

The panel and the batch command both name their sources this way, so two actions of one
armature can be A and B. Reading a pair gives the core's two clips in one layout, the base's:
the other source is turned into the base's file axes where they differ (a Z-up BVH of
Blender's exporter and a Y-up one), helper leaf bones that carry no motion and that the other
rig lacks (the ``*_end`` bones of Blender's FBX exporter) are dropped with a note, joint names
are matched up to the usual prefixes (``mixamorig:``, ``DEF-``, a namespace) and, for rigs
(not BVH files, whose channels are the data), the other's rotations are re-expressed in the
base's Euler orders and position channels go on every bone either action moves.
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from ..core.errors import PcaBlendError
from ..core.io.messages import quote
from ..core.motion.axes import reoriented
from ..core.motion.clip import Clip, Skeleton
from ..core.motion.skeletons import conformed, helper_leaves, match_joint_names, without_joints
from . import channels, compat, rigs


@dataclass(frozen=True)
class Source:
    """An armature and the action it is read from (the armature's assigned one if None)."""

    obj: bpy.types.Object
    action: bpy.types.Action | None = None

    def resolved_action(self) -> bpy.types.Action:
        action = self.action or compat.assigned_action(self.obj)
        if action is None:
            raise PcaBlendError(f"armature {quote(self.obj.name)} has no action: pick one")
        return action

    def describe(self) -> str:
        action = self.action or compat.assigned_action(self.obj)
        return f"action {quote(action.name if action else '')} of {quote(self.obj.name)}"


@dataclass(frozen=True)
class SourceClips:
    """Both sources read, in one layout, and the joints each action leaves at rest."""

    clip_a: Clip
    clip_b: Clip
    unanimated_a: tuple[str, ...]
    unanimated_b: tuple[str, ...]
    dropped_a: tuple[str, ...] = ()  # helper leaf joints left out (see the module note)
    dropped_b: tuple[str, ...] = ()
    frames_a: np.ndarray | None = None  # (F_a,) the action frames each clip frame was read at
    frames_b: np.ndarray | None = None
    still_a: tuple[str, ...] = ()  # A's unanimated joints by their names in the pair's layout
    still_b: tuple[str, ...] = ()

    @property
    def notes(self) -> tuple[str, ...]:
        lines = []
        for label, other, joints, own, theirs in (("A", "B", self.unanimated_a, self.still_a, self.still_b),
                                                  ("B", "A", self.unanimated_b, self.still_b, self.still_a)):
            joints = [j for j in joints if j not in (self.dropped_a if label == "A" else self.dropped_b)]
            by_layout = dict(zip(joints, own)) if len(own) == len(joints) else {}
            at_rest = [j for j in joints if by_layout.get(j) in theirs or j not in by_layout]
            taken = [j for j in joints if j not in at_rest]
            if at_rest:
                lines.append(f"{label}'s action does not animate {_names(at_rest)}: held at rest")
            if taken:
                lines.append(f"{label}'s action does not animate {_names(taken)}: {other}'s motion is kept there")
        for label, other, joints in (("A", "B", self.dropped_a), ("B", "A", self.dropped_b)):
            if joints:
                lines.append(f"{label}'s helper leaf bones {_names(joints)} (unanimated, not in {other}) are left out")
        return tuple(lines)


def _names(joints) -> str:
    joints = list(joints)
    return ", ".join(quote(j) for j in joints[:6]) + (f" and {len(joints) - 6} more" if len(joints) > 6 else "")


def check_distinct(a: Source, b: Source) -> None:
    """Refuse A and B being the very same action of the very same armature."""
    if a.obj == b.obj and a.resolved_action() == b.resolved_action():
        raise PcaBlendError(f"A and B are the same {a.describe()}: pick another action for one of them")


def source_name(source: Source) -> str:
    """The clip's name: the file an armature was imported from, else the action's name."""
    stored = source.obj.get(rigs.SOURCE_PROPERTY, "")
    if stored and source.action is None:
        import os

        return os.path.splitext(os.path.basename(stored))[0]
    return source.resolved_action().name


def _moved_bones(source: Source) -> set[str]:
    """Bones the source's clip gives position channels of its own: those its action keys
    ``location`` on (a stored BVH layout's own, for a pca_blend import)."""
    if rigs.has_stored_skeleton(source.obj):
        return {joint.name for joint in rigs.stored_skeleton(source.obj)[0].joints if joint.has_position}
    return rigs.location_keyed_bones(source.obj, source.resolved_action())


def _skeletons(a: Source, b: Source) -> tuple[Skeleton | None, Skeleton | None]:
    """Each rig's skeleton with position channels on the bones either action moves (matched
    across the armatures by name), so that a bone one action keys ``location`` on and the other
    does not (or not yet) is one layout; None for a stored BVH layout (the file's own)."""
    moved_a, moved_b = _moved_bones(a), _moved_bones(b)
    a_to_b = match_joint_names([bone.name for bone in a.obj.data.bones], [bone.name for bone in b.obj.data.bones])
    b_to_a = {name_b: name_a for name_a, name_b in a_to_b.items()}
    wanted = ((a, moved_a | {b_to_a[n] for n in moved_b if n in b_to_a}),
              (b, moved_b | {a_to_b[n] for n in moved_a if n in a_to_b}))
    return tuple(None if rigs.has_stored_skeleton(source.obj) else rigs.built_skeleton(source.obj, bones)
                 for source, bones in wanted)


def read_sources(a: Source, b: Source, scene: bpy.types.Scene | None = None, *, base: str = "a") -> SourceClips:
    """Both sources as clips in the layout of the `base` source, 'a' or 'b' (see the module
    note): a result of the pair then fits the base's armature."""
    if base not in ("a", "b"):
        raise PcaBlendError(f"the base must be 'a' or 'b', got {base!r}")
    check_distinct(a, b)
    scene = scene or bpy.context.scene
    read = []
    for source, skeleton in zip((a, b), _skeletons(a, b)):
        result = channels.read_action(source.obj, source.resolved_action(), skeleton=skeleton, scene=scene,
                                      name=source_name(source))
        where = source.obj.get(rigs.SOURCE_PROPERTY, "") or source.describe()
        read.append((result.clip.with_motion(result.clip.motion, source=where), result.unanimated_joints,
                     result.frames))
    (clip_a, unanimated_a, frames_a), (clip_b, unanimated_b, frames_b) = read
    read_names = (clip_a.skeleton.joint_names, clip_b.skeleton.joint_names)
    base_source, other_source = (a, b) if base == "a" else (b, a)
    turn = rigs.file_axes(base_source.obj).T @ rigs.file_axes(other_source.obj)  # other's axes -> base's
    if not np.allclose(turn, np.eye(3)):
        if base == "a":
            clip_b = reoriented(clip_b, turn)
        else:
            clip_a = reoriented(clip_a, turn)
    dropped_a = helper_leaves(clip_a, clip_b, unanimated_a)
    dropped_b = helper_leaves(clip_b, clip_a, unanimated_b)
    clip_a, clip_b = without_joints(clip_a, dropped_a), without_joints(clip_b, dropped_b)
    if not (rigs.has_stored_skeleton(a.obj) and rigs.has_stored_skeleton(b.obj)):
        # a rig's Euler orders are a choice, not its data: the other takes the base's
        if base == "a":
            clip_b = conformed(clip_a, clip_b)
        else:
            clip_a = conformed(clip_b, clip_a)
    still = []
    for names, clip, unanimated, dropped in ((read_names[0], clip_a, unanimated_a, dropped_a),
                                             (read_names[1], clip_b, unanimated_b, dropped_b)):
        renamed = match_joint_names(list(names), clip_a.skeleton.joint_names)  # the layout's names are A's
        still.append(tuple(renamed.get(j, j) for j in unanimated if j not in dropped))
    return SourceClips(clip_a, clip_b, tuple(unanimated_a), tuple(unanimated_b), tuple(dropped_a),
                       tuple(dropped_b), frames_a, frames_b, still[0], still[1])
