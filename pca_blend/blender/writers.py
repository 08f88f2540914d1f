"""The batch command's outputs: a result written as .bvh, .glb, .gltf, .fbx or .blend.

The output's extension picks the writer (`output_kind`). A BVH is the result re-read from its
armature (so it is what Blender plays) in the result's layout: a BVH source's own file layout,
or a rig's own hierarchy (Y up, each bone's own Euler order, ZXY for quaternion and
axis-angle bones). glTF and FBX go through Blender's own exporters: the armature that plays
the result (the new armature, or the base rig with its meshes) with the result action only.
For that the exporters get, for the moment of the export, a copy of the result keyed one key
a frame from frame 0, the scene at the result's rate, and the armature playing nothing else;
everything is put back as it was afterwards, so the session (and a .blend saved after) keeps
only the result. A .blend is the whole session. Every file is written into the staging folder
of `core.io.atomic` (`StagedOutputs.fresh_path`), never at the output's own path.

What the exporters do that this works around (measured on Blender 4.2, 4.5, 5.0 and 5.3):
- glTF with sampling (which Euler and axis-angle bones need) samples whole frames only, so a
  result keyed every 0.8 frames would be resampled; hence one key a frame at the result's rate.
- glTF's exporter and importer take a frame to last ``1 / (fps * fps_base)`` seconds (Blender
  means ``fps_base / fps``), so its scene gets ``fps * fps_base`` equal to the result's rate.
- A ``.gltf`` is written embedded (one file, buffers inside as base64): the "separate" form
  writes a ``.bin`` beside it, a file outside the output's path. The embedded form is offered
  only with the add-on's preference ``allow_embedded_format``, set for the moment of the export.
- FBX stores an armature without a skinned mesh with no bind pose, and Blender's importer then
  takes the pose at the frame current during the export as the rest pose; the result is
  therefore played from an NLA strip that holds nothing outside its range (extrapolation
  Nothing), with the current frame outside it, so the bones are written at rest. Leaf bones
  are not added (``add_leaf_bones=False``) and curves not simplified.
- Blender's FBX importer places the first key at frame 1 (``anim_offset``); glTF's at 0.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from typing import Iterator

import bpy
import numpy as np

from ..core.errors import PcaBlendError
from ..core.io.atomic import StagedOutputs
from ..core.io.bvh import format_bvh
from ..core.io.formats import output_kind
from ..core.io.messages import blender_text, quote
from ..core.motion.clip import Clip
from . import channels, compat, pipeline

_GLTF_ADDON = "io_scene_gltf2"


@dataclass(frozen=True)
class Result:
    """A baked blend: the armature that plays it, the action it plays, and the clip keyed in it."""

    obj: bpy.types.Object
    action: bpy.types.Action
    clip: Clip


def bvh_text(result: Result) -> str:
    """The result re-read from its armature's action, in the result's layout, as BVH text."""
    read = channels.read_action(result.obj, result.action, skeleton=result.clip.skeleton)
    return format_bvh(read.clip.with_motion(read.clip.motion, name=result.clip.name))


def write_output(context: bpy.types.Context, staged: StagedOutputs, path: str, result: Result) -> None:
    """Write the result to `path` (staged: it takes its place when every output is ready)."""
    kind = output_kind(path)
    if kind == "BVH":
        staged.write_text(path, bvh_text(result))
    elif kind == ".blend":
        pipeline.save_blend_copy(staged.fresh_path(path), named=path)
    elif kind == "FBX":
        export_fbx(context, result, staged.fresh_path(path), named=path)
    else:
        export_gltf(context, result, staged.fresh_path(path), named=path, embedded=kind == "glTF")


def exported_objects(obj: bpy.types.Object) -> list[bpy.types.Object]:
    """The armature and what it carries: the objects below it and the meshes it deforms."""
    found = [obj, *obj.children_recursive]
    for other in bpy.data.objects:
        if other not in found and any(m.type == 'ARMATURE' and m.object == obj for m in getattr(other, "modifiers", ())):
            found.append(other)
    return found


@dataclass
class _Saved:
    """What an export changes, to put back."""

    action: bpy.types.Action | None
    slot: object
    use_nla: bool
    tracks: list[tuple[bpy.types.NlaTrack, bool, bool]]  # (track, mute, is_solo)
    had_animation_data: bool


@contextlib.contextmanager
def _scene_state(context: bpy.types.Context, frames_per_second: float, fps_base_rule: str) -> Iterator[None]:
    """The scene at `frames_per_second` by Blender's rule (fps / fps_base) or by glTF's
    (fps * fps_base, see the module note), its frame, range and selection restored after."""
    scene = context.scene
    view_layer = context.view_layer
    saved = (scene.render.fps, scene.render.fps_base, scene.frame_start, scene.frame_end, scene.frame_current)
    selected = [obj for obj in view_layer.objects if obj.select_get()]
    active = view_layer.objects.active
    fps = max(1, int(round(frames_per_second)))
    scene.render.fps = fps
    scene.render.fps_base = fps / frames_per_second if fps_base_rule == "blender" else frames_per_second / fps
    try:
        yield
    finally:
        scene.render.fps, scene.render.fps_base = saved[0], saved[1]
        scene.frame_start, scene.frame_end = saved[2], saved[3]
        scene.frame_set(saved[4])
        for obj in view_layer.objects:
            obj.select_set(obj in selected)
        view_layer.objects.active = active


def _select_only(context: bpy.types.Context, objects: list[bpy.types.Object]) -> None:
    view_layer = context.view_layer
    for obj in view_layer.objects:
        obj.select_set(False)
    for obj in objects:
        if obj.name in view_layer.objects:
            obj.select_set(True)
    view_layer.objects.active = objects[0]


@contextlib.contextmanager
def _export_action(result: Result, *, in_strip: bool) -> Iterator[bpy.types.Action]:
    """The result keyed again one key a frame from frame 0 into a new action that the armature
    plays alone: assigned, without its NLA (glTF), or from a solo NLA strip holding nothing
    outside its range (FBX, `in_strip`). Its action, slot and tracks are put back after, and
    the action removed."""
    obj = result.obj
    if obj.name not in bpy.context.view_layer.objects:
        raise PcaBlendError(f"armature {quote(obj.name)} is not in the scene: it cannot be exported")
    had_animation_data = obj.animation_data is not None
    anim = obj.animation_data or obj.animation_data_create()
    saved = _Saved(anim.action, compat.assigned_slot(obj), anim.use_nla,
                   [(track, track.mute, track.is_solo) for track in anim.nla_tracks], had_animation_data)
    action = bpy.data.actions.new(blender_text(result.clip.name))
    track = None
    try:
        slot = channels.write_action(obj, result.clip, action, frames=np.arange(result.clip.frame_count, dtype=float))
        if in_strip:
            anim.action = None
            for other, _, _ in saved.tracks:
                other.mute = True
            anim.use_nla = True
            strip = compat.push_to_nla(obj, action, slot, blender_text(result.clip.name), 0)
            strip.extrapolation = 'NOTHING'
            track = anim.nla_tracks[-1]
            track.is_solo = True
        else:
            compat.assign(obj, action, slot)
            anim.use_nla = False
        yield action
    finally:
        if track is not None:
            anim.nla_tracks.remove(track)
        for other, mute, solo in saved.tracks:
            other.mute, other.is_solo = mute, solo
        if saved.action is not None and (saved.slot is not None or not compat.is_slotted()):
            compat.assign(obj, saved.action, saved.slot)
        else:
            anim.action = saved.action
        anim.use_nla = saved.use_nla
        bpy.data.actions.remove(action)
        if not saved.had_animation_data:
            obj.animation_data_clear()


def _run_exporter(operator, kind: str, named: str, **options) -> None:
    with pipeline.blender_output_silenced():
        try:
            result = operator(**options)
        except Exception as error:  # the exporters raise tracebacks and RuntimeError alike
            raise PcaBlendError(f"{quote(named)}: Blender's {kind} exporter failed: "
                                f"{pipeline.blender_error_text(error)}") from error
    if 'FINISHED' not in result:
        raise PcaBlendError(f"{quote(named)}: Blender's {kind} exporter did not finish")


@contextlib.contextmanager
def _embedded_gltf_offered(context: bpy.types.Context) -> Iterator[None]:
    """The glTF add-on's preference that offers the embedded format, on for the block."""
    addon = context.preferences.addons.get(_GLTF_ADDON)
    preferences = addon.preferences if addon is not None else None
    if preferences is None or not hasattr(preferences, "allow_embedded_format"):
        raise PcaBlendError("Blender's glTF add-on offers no embedded .gltf here: write a .glb instead")
    before = bool(preferences.allow_embedded_format)
    preferences.allow_embedded_format = True
    try:
        yield
    finally:
        preferences.allow_embedded_format = before


def export_gltf(context: bpy.types.Context, result: Result, filepath: str, *, named: str,
                embedded: bool = False) -> None:
    """The armature with the result action only, through Blender's glTF exporter: a .glb, or a
    .gltf with its buffers inside (`embedded`). See the module note."""
    rate = 1.0 / result.clip.frame_time
    offered = _embedded_gltf_offered(context) if embedded else contextlib.nullcontext()
    with offered, _scene_state(context, rate, "gltf"), _export_action(result, in_strip=False):
        _select_only(context, exported_objects(result.obj))
        _run_exporter(
            bpy.ops.export_scene.gltf, "glTF", named, filepath=filepath,
            export_format='GLTF_EMBEDDED' if embedded else 'GLB',
            use_selection=True, export_animations=True, export_animation_mode='ACTIVE_ACTIONS',
            export_anim_single_armature=False,  # True makes 4.2 gather every action that fits the armature
            export_nla_strips_merged_animation_name=blender_text(result.clip.name),
            export_force_sampling=True, export_frame_step=1, export_frame_range=False,
            export_optimize_animation_size=False, export_anim_slide_to_zero=False,
            export_cameras=False, export_lights=False, export_extras=False, will_save_settings=False,
        )


def export_fbx(context: bpy.types.Context, result: Result, filepath: str, *, named: str) -> None:
    """The armature with the result action only, through Blender's FBX exporter (one take,
    named after the result). See the module note."""
    rate = 1.0 / result.clip.frame_time
    with _scene_state(context, rate, "blender"), _export_action(result, in_strip=True):
        context.scene.frame_set(result.clip.frame_count + 10)  # outside the strip: every bone at rest
        _select_only(context, exported_objects(result.obj))
        _run_exporter(
            bpy.ops.export_scene.fbx, "FBX", named, filepath=filepath, use_selection=True,
            object_types={'ARMATURE', 'MESH', 'EMPTY', 'OTHER'}, add_leaf_bones=False,
            bake_anim=True, bake_anim_use_all_bones=True, bake_anim_use_nla_strips=True,
            bake_anim_use_all_actions=False, bake_anim_force_startend_keying=True, bake_anim_step=1.0,
            bake_anim_simplify_factor=0.0, use_custom_props=False, path_mode='AUTO', embed_textures=False,
        )
