"""What a blend reads: a source is an armature and one of its actions (any rig, any file).

The panel and the batch command both name their sources this way, so two actions of one
armature can be A and B. Reading a pair gives the core's two clips in one layout: joint names
matched up to the usual prefixes (``mixamorig:``, ``DEF-``, a namespace) and, for rigs (not
BVH files, whose channels are the data), B's rotations re-expressed in A's Euler orders and
position channels on every bone either action moves.
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy

from ..core.errors import PcaBlendError
from ..core.io.messages import quote
from ..core.motion.clip import Clip, Skeleton
from ..core.motion.skeletons import conformed, match_joint_names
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

    @property
    def notes(self) -> tuple[str, ...]:
        lines = []
        for label, joints in (("A", self.unanimated_a), ("B", self.unanimated_b)):
            if joints:
                shown = ", ".join(quote(j) for j in joints[:6]) + (f" and {len(joints) - 6} more" if len(joints) > 6 else "")
                lines.append(f"{label}'s action does not animate {shown}: held at rest")
        return tuple(lines)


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


def read_sources(a: Source, b: Source, scene: bpy.types.Scene | None = None) -> SourceClips:
    """Both sources as clips in one layout (see the module note)."""
    check_distinct(a, b)
    scene = scene or bpy.context.scene
    read = []
    for source, skeleton in zip((a, b), _skeletons(a, b)):
        result = channels.read_action(source.obj, source.resolved_action(), skeleton=skeleton, scene=scene,
                                      name=source_name(source))
        where = source.obj.get(rigs.SOURCE_PROPERTY, "") or source.describe()
        read.append((result.clip.with_motion(result.clip.motion, source=where), result.unanimated_joints))
    (clip_a, unanimated_a), (clip_b, unanimated_b) = read
    if not (rigs.has_stored_skeleton(a.obj) and rigs.has_stored_skeleton(b.obj)):
        clip_b = conformed(clip_a, clip_b)  # a rig's Euler orders are a choice, not its data
    return SourceClips(clip_a, clip_b, tuple(unanimated_a), tuple(unanimated_b))
