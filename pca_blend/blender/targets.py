"""Where a blend is baked: a new armature copied from the base rig, or the base rig itself.

*New armature* (the default) copies the base's armature object (rest pose, bone names, its
own copy of the armature data) and gives the copy a new action; the sources are untouched.
*Onto the base rig* adds a new action to the base armature itself (its own slot on 4.4+)
and pushes it onto a new NLA track named after the blend, so the character's meshes and
constraints play it at once. The base's assigned action, its slot and every track it had
stay as they were: the new track is *soloed* (Blender's star), which makes Blender evaluate
that track alone, with neither the active action nor the other tracks; un-starring it
gives back exactly what played before.

A rig's result is keyed on its base action's own timeline: from the base action's first key,
at the base clip's frame time on the scene's rate (so a glTF clip keyed every 0.8 frames
gets its keys every 0.8 frames again, and the scene's frame rate is left alone). An armature
imported by pca_blend (a BVH layout stored on it) keeps one key per file frame from frame 1.
"""

from __future__ import annotations

from dataclasses import replace

import bpy
import numpy as np

from ..core.errors import PcaBlendError
from ..core.io.bvh import write_bvh
from ..core.io.messages import blender_text, quote
from ..core.motion.clip import Clip, Skeleton
from ..core.motion.skeletons import match_joint_names
from . import channels, compat, pipeline, rigs
from .keytimes import key_times
from .sources import Source

NEW_ARMATURE = 'NEW'
ONTO_BASE = 'BASE'
RESULT_PROPERTY = pipeline.RESULT_PROPERTY  # on a result armature or action: the base armature's name


def clip_on_armature(clip: Clip, obj: bpy.types.Object) -> Clip:
    """The clip with its joints named as the armature's bones (matched up to the usual
    prefixes: a blend takes A's names, its base may be B); refuses joints it lacks."""
    bones = [bone.name for bone in obj.data.bones]
    names = match_joint_names(clip.skeleton.joint_names, bones)
    missing = [name for name in clip.skeleton.joint_names if name not in names]
    if missing:
        shown = ", ".join(quote(name) for name in missing[:3]) + (f" and {len(missing) - 3} more"
                                                                   if len(missing) > 3 else "")
        raise PcaBlendError(f"armature {quote(obj.name)} has no bone for {shown} of the blend")
    if all(names[name] == name for name in clip.skeleton.joint_names):
        return clip
    joints = tuple(replace(joint, name=names[joint.name]) for joint in clip.skeleton.joints)
    return clip.with_motion(clip.motion, skeleton=Skeleton(joints))


def base_frames(base: Source, clip: Clip, scene: bpy.types.Scene | None = None) -> np.ndarray:
    """(F,) the frames a result on the base's timeline is keyed on: from the base action's
    first key, one clip frame time apart (see the module note)."""
    scene = scene or bpy.context.scene
    action = base.resolved_action()
    curves = [curve for curve in compat.action_fcurves(action, compat.slot_for(base.obj, action)) if not curve.mute]
    times = key_times(curves)
    start = float(times[0]) if times.size else 1.0
    return start + np.arange(clip.frame_count) * (clip.frame_time / rigs.seconds_per_frame(base.obj, scene))


def _tag(action: bpy.types.Action, base_obj: bpy.types.Object) -> None:
    action[RESULT_PROPERTY] = base_obj.name


def bake_new_armature(context: bpy.types.Context, base: Source, clip: Clip,
                      name: str | None = None) -> bpy.types.Object:
    """A new armature copied from the base's, playing the clip in a new action (`name`, else
    the clip's); the sources and their actions are untouched."""
    name = blender_text(name or clip.name)
    clip = clip_on_armature(clip.with_motion(clip.motion, name=name), base.obj)
    if rigs.has_stored_skeleton(base.obj):
        return pipeline.bake_result(context, base.obj, clip)
    pipeline.check_bakeable(clip)
    frames = base_frames(base, clip, context.scene)
    with pipeline.nothing_left_on_failure():
        obj = pipeline.result_armature(context, base.obj, name)
        action = bpy.data.actions.new(name)
        slot = channels.write_action(obj, clip, action, frames=frames, scene=context.scene)
        compat.assign(obj, action, slot)
        _tag(action, base.obj)
        return obj


def bake_onto_base(context: bpy.types.Context, base_source: Source, clip: Clip, name: str) -> bpy.types.Action:
    """A new action `name` on the base armature itself, keyed with the clip on the base
    action's timeline, in a new soloed NLA track `name` on top (see the module note).

    The armature's assigned action and slot, its tracks and the sources' keys are left as
    they are; on failure nothing is added.
    """
    obj = base_source.obj
    if obj.animation_data is not None and obj.animation_data.use_tweak_mode:
        raise PcaBlendError(f"armature {quote(obj.name)} is in NLA tweak mode: leave it (Tab in the NLA editor) "
                            "before baking onto it")
    name = blender_text(name)
    clip = clip_on_armature(clip.with_motion(clip.motion, name=name), obj)
    pipeline.check_bakeable(clip)
    frames = base_frames(base_source, clip, context.scene)
    had_animation = obj.animation_data is not None
    tracks_before = len(obj.animation_data.nla_tracks) if had_animation else 0
    with pipeline.nothing_left_on_failure():
        action = bpy.data.actions.new(name)
        name = action.name  # Blender's, if another action has that name: the track and strip take it too
        try:
            slot = channels.write_action(obj, clip, action, frames=frames, scene=context.scene)
            _tag(action, obj)
            strip = compat.push_to_nla(obj, action, slot, name, float(frames[0]))
            strip.name = name
            track = obj.animation_data.nla_tracks[-1]
            track.is_solo = True
        except BaseException:
            if not had_animation:
                obj.animation_data_clear()
            elif len(obj.animation_data.nla_tracks) > tracks_before:
                obj.animation_data.nla_tracks.remove(obj.animation_data.nla_tracks[-1])
            raise
        return action


def playing_note(obj: bpy.types.Object) -> str | None:
    """What keeps the armature from playing its NLA tracks (so a blend baked onto it), if anything."""
    anim = obj.animation_data
    if anim is not None and not anim.use_nla:
        return (f"the NLA is switched off for {quote(obj.name)}: switch it on in the NLA editor to play the "
                "blend's track")
    return None


def tracks_playing(obj: bpy.types.Object, action: bpy.types.Action) -> list[bpy.types.NlaTrack]:
    """The armature's NLA tracks with a strip that plays `action`."""
    anim = obj.animation_data
    if anim is None:
        return []
    return [track for track in anim.nla_tracks if any(strip.action == action for strip in track.strips)]


def is_onto_base_result(action: bpy.types.Action | None, base_obj: bpy.types.Object,
                        source_actions: tuple[bpy.types.Action, ...]) -> bool:
    """May `action` be keyed again in place as the blend on `base_obj`? Only an action
    baked onto that armature, that still animates it, and that neither source reads."""
    return (action is not None and action.get(RESULT_PROPERTY) == base_obj.name
            and action not in source_actions and compat.animates(base_obj, action))


def rekey(obj: bpy.types.Object, action: bpy.types.Action, base: Source, clip: Clip, name: str) -> None:
    """Key the clip again into `action` (a result's own: Live), which `obj` plays, on the base's
    timeline; the action, its NLA tracks and strips (and a result armature) take `name`.
    No data-block is added."""
    name = blender_text(name)
    clip = clip_on_armature(clip.with_motion(clip.motion, name=name), obj)
    old_name = action.name
    if rigs.has_stored_skeleton(obj) and obj is not base.obj:  # a BVH layout's result: one key per frame
        pipeline.rebake_in_place(obj, clip)  # (which checks the clip first)
        return
    pipeline.check_bakeable(clip)
    frames = base_frames(base, clip, bpy.context.scene)
    slot = compat.slot_for(obj, action)
    if compat.is_slotted() and slot is None:
        raise PcaBlendError(f"action {quote(action.name)} has no slot for armature {quote(obj.name)}")
    channels.write_action(obj, clip, action, slot, frames=frames, in_place=True)
    action.name = name
    for track in tracks_playing(obj, action):
        if track.name == old_name:
            track.name = name
        for strip in track.strips:
            if strip.action == action:
                if strip.name == old_name:
                    strip.name = name
                _fit_strip(strip, *action.frame_range)
    if obj is not base.obj:
        obj.name = name


def _fit_strip(strip: bpy.types.NlaStrip, start: float, end: float) -> None:
    """The strip plays the action's whole new range (its length follows; Blender keeps the
    action range's start at most its end, so the side that moves away goes first)."""
    if start > strip.action_frame_end:
        strip.action_frame_end = end
        strip.action_frame_start = start
    else:
        strip.action_frame_start = start
        strip.action_frame_end = end


def result_clip(obj: bpy.types.Object, action: bpy.types.Action) -> Clip:
    """The result's action read back off the armature that plays it (so later edits count)."""
    return channels.read_action(obj, action, name=action.name).clip


def export_bvh(obj: bpy.types.Object, action: bpy.types.Action, filepath: str, *, force: bool = False) -> Clip:
    """Write the result's action as BVH: in the layout of the file the armature came from, or
    in the rig's own hierarchy (Y up, each bone's Euler order, ZXY for quaternion bones)."""
    clip = result_clip(obj, action)
    write_bvh(clip, filepath, force=force)
    return clip
