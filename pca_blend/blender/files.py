"""The batch command's input files: BVH, FBX, glTF and .blend, through Blender's own importers.

Three phases. `core.io.formats.input_kind` names a file's kind before Blender loads (a name
ending in .fbx, .glb, .gltf or .blend; any other is read as BVH, as 0.1 did). `load_inputs`
loads each distinct file once: a .blend is *opened* (it replaces the session, so it comes
first), a second, different .blend is appended from, FBX and glTF files are imported with
``import_scene.fbx`` and ``import_scene.gltf``, and BVH files go through pca_blend's own import
(strict reader, canonical copy, a Z-up skeleton imported as it stands), each path on its own
as 0.1 did. What a load made is kept under the file's own names (appending renames what
clashes: ``walk`` becomes ``walk.001``), with what one frame of its actions lasts: the scene's
at import for glTF (its importer places keys in seconds on the scene's rate), the file's rate
for FBX (its importer sets the scene's) and the rate of the scene holding the armature for a
.blend. `pick_source` then chooses the armature and the action (``--armature-a``,
``--action-a``, or the file's only one), with one line listing what the file has otherwise,
and `read_pair` reads the two sources in the base's layout, each at its own file's rate.
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass, field, replace
from typing import Iterator

import bpy

from ..core.errors import PcaBlendError
from ..core.io import temporaries
from ..core.io.formats import input_kind
from ..core.io.messages import quote
from ..core.io.paths import same_file
from ..core.motion.clip import Clip
from ..core.motion.skeletons import canonical_name
from . import compat, pipeline, rigs
from .sources import Source, SourceClips, read_sources

MAX_NAMES_SHOWN = 12


@dataclass
class LoadedFile:
    """What loading one input file made in this session, by the names the file gives."""

    path: str
    kind: str
    armatures: dict[str, bpy.types.Object] = field(default_factory=dict)
    actions: dict[str, bpy.types.Action] = field(default_factory=dict)
    frame_seconds: dict[str, float] = field(default_factory=dict)  # armature's name -> a frame of its actions
    clip: Clip | None = None  # a BVH file's clip, as the strict reader read it

    def seconds_per_frame(self, obj: bpy.types.Object, scene: bpy.types.Scene) -> float:
        """What one frame of the armature's actions lasts (see the module note)."""
        if rigs.has_stored_skeleton(obj):
            return rigs.seconds_per_frame(obj, scene)
        for name, armature in self.armatures.items():
            if armature == obj and name in self.frame_seconds:
                return self.frame_seconds[name]
        return rigs.scene_seconds(scene)


@contextlib.contextmanager
def _blender_path(path: str) -> Iterator[str]:
    """A name Blender can take for `path`: the path itself, or, where it is not valid UTF-8
    (Blender's strings are), a link to it with a valid name in a private temporary folder."""
    absolute = os.path.abspath(path)
    try:
        os.fsencode(absolute).decode("utf-8")
        yield absolute
        return
    except UnicodeDecodeError:
        pass
    folder = temporaries.make_import_folder()
    try:
        link = os.path.join(folder, "input" + os.path.splitext(os.fsdecode(path))[1].lower())
        os.symlink(absolute, link)
        yield link
    finally:
        temporaries.remove(folder)


def _run_importer(operator, path: str, kind: str, **options) -> None:
    """Run one of Blender's importers on `path`, silenced, its failure one line of ours."""
    with _blender_path(path) as filepath, pipeline.blender_output_silenced():
        try:
            result = operator(filepath=filepath, **options)
        except Exception as error:  # the importers raise tracebacks and RuntimeError alike
            raise PcaBlendError(f"{quote(path)}: Blender's {kind} importer failed: "
                                f"{pipeline.blender_error_text(error)}") from error
    if 'FINISHED' not in result:
        raise PcaBlendError(f"{quote(path)}: Blender's {kind} importer did not finish")


def _import_scene_file(context: bpy.types.Context, path: str, kind: str) -> LoadedFile:
    """Import an FBX or glTF file into the session; record what it made and its rate."""
    objects, actions = set(bpy.data.objects), set(bpy.data.actions)
    operator = bpy.ops.import_scene.fbx if kind == "FBX" else bpy.ops.import_scene.gltf
    _run_importer(operator, path, kind)
    loaded = LoadedFile(path, kind)
    for obj in bpy.data.objects:
        if obj not in objects and obj.type == 'ARMATURE':
            loaded.armatures[obj.name] = obj
            loaded.frame_seconds[obj.name] = rigs.scene_seconds(context.scene)
    loaded.actions = {action.name: action for action in bpy.data.actions if action not in actions}
    return loaded


def _open_blend(context: bpy.types.Context, path: str) -> LoadedFile:
    """Open a .blend as the session (scripts in it never run); everything in it is its own."""
    with _blender_path(path) as filepath, pipeline.blender_output_silenced():
        try:
            bpy.ops.wm.open_mainfile(filepath=filepath, load_ui=False, use_scripts=False)
        except RuntimeError as error:
            raise PcaBlendError(f"{quote(path)}: Blender cannot open it: {pipeline.blender_error_text(error)}") \
                from error
    loaded = LoadedFile(path, ".blend")
    for obj in bpy.data.objects:
        if obj.type == 'ARMATURE' and obj.library is None:
            loaded.armatures[obj.name] = obj
            scenes = [bpy.context.scene] + list(bpy.data.scenes)
            scene = next((s for s in scenes if obj.name in s.objects), bpy.context.scene)
            loaded.frame_seconds[obj.name] = rigs.scene_seconds(scene)
    loaded.actions = {action.name: action for action in bpy.data.actions if action.library is None}
    return loaded


def _blend_rates(path: str) -> tuple[dict[str, float], float | None]:
    """(object name -> the rate of the first scene holding it, the first scene's rate) of a
    .blend, read by linking its scenes for a moment."""
    libraries = set(bpy.data.libraries)
    try:
        with bpy.data.libraries.load(path, link=True) as (source, target):
            target.scenes = list(source.scenes)
    except (OSError, RuntimeError) as error:
        raise PcaBlendError(f"{quote(path)}: Blender cannot read it: {pipeline.blender_error_text(error)}") from error
    rates: dict[str, float] = {}
    first = None
    try:
        for scene in (s for s in target.scenes if s is not None):
            seconds = rigs.scene_seconds(scene)
            first = seconds if first is None else first
            for obj in scene.objects:
                rates.setdefault(obj.name, seconds)
    finally:
        for library in [lib for lib in bpy.data.libraries if lib not in libraries]:
            bpy.data.libraries.remove(library)  # and everything linked from it
    return rates, first


def _append_blend(context: bpy.types.Context, path: str) -> LoadedFile:
    """Append every object and action of a second .blend into a new collection of the scene."""
    with _blender_path(path) as filepath, pipeline.blender_output_silenced():
        rates, first_rate = _blend_rates(filepath)
        libraries = set(bpy.data.libraries)
        try:
            with bpy.data.libraries.load(filepath, link=False) as (source, target):
                object_names, action_names = list(source.objects), list(source.actions)
                target.objects, target.actions = list(object_names), list(action_names)
        except (OSError, RuntimeError) as error:
            raise PcaBlendError(f"{quote(path)}: Blender cannot append from it: "
                                f"{pipeline.blender_error_text(error)}") from error
        for library in [lib for lib in bpy.data.libraries if lib not in libraries]:
            bpy.data.libraries.remove(library)  # the appended data is local: nothing links it any more
    loaded = LoadedFile(path, ".blend")
    collection = bpy.data.collections.new(pipeline.blender_text(os.path.basename(os.fsdecode(path))))
    context.scene.collection.children.link(collection)
    for name, obj in zip(object_names, target.objects):
        if obj is None:
            continue
        collection.objects.link(obj)
        if obj.type == 'ARMATURE':
            loaded.armatures[name] = obj
            seconds = rates.get(name, first_rate)
            if seconds is not None:
                loaded.frame_seconds[name] = seconds
    loaded.actions = {name: action for name, action in zip(action_names, target.actions) if action is not None}
    return loaded


def _import_bvh(context: bpy.types.Context, path: str, clip: Clip | None,
                frame_seconds: float | None = None) -> LoadedFile:
    clip = clip or pipeline.read_checked(path)
    obj = pipeline.import_bvh(context, path, clip, frame_seconds)
    action = compat.assigned_action(obj)
    return LoadedFile(path, "BVH", {obj.name: obj}, {action.name: action} if action else {}, {}, clip)


def _load(context: bpy.types.Context, path: str, clips: dict[str, Clip], *, open_blend: bool,
          frame_seconds: float | None = None) -> LoadedFile:
    kind = input_kind(path)
    if kind == "BVH":
        return _import_bvh(context, path, clips.get(path), frame_seconds)
    if kind == ".blend":
        return _open_blend(context, path) if open_blend else _append_blend(context, path)
    return _import_scene_file(context, path, kind)


def load_inputs(context: bpy.types.Context, path_a: str, path_b: str,
                clips: dict[str, Clip] | None = None, frame_seconds: float | None = None) -> tuple[LoadedFile, LoadedFile]:
    """Load A's and B's files into one session (see the module note); the same file (not BVH)
    given twice is loaded once. `clips`: BVH files already read, by path; `frame_seconds`: what
    a scene frame will last, for BVH keys at their own times (`pipeline.import_bvh`). Returns
    what each load made, A's then B's."""
    clips = clips or {}
    kinds = input_kind(path_a), input_kind(path_b)
    once = kinds[0] != "BVH" and same_file(path_a, path_b)
    paths = [path_a] if once else [path_a, path_b]
    blends = [path for path in paths if input_kind(path) == ".blend"]
    order = blends[:1] + [path for path in paths if path not in blends[:1]]  # the .blend to open first
    if not blends:
        pipeline.reset_to_empty_file()
    loaded: dict[int, LoadedFile] = {}
    with pipeline.nothing_left_on_failure():
        for position, path in enumerate(order):
            loaded[paths.index(path)] = _load(context, path, clips, open_blend=position == 0 and bool(blends),
                                              frame_seconds=frame_seconds)
            if position == 0 and blends:
                context = bpy.context  # opening a file replaces the context's data
    first = loaded[0]
    return first, (first if once else loaded[1])


def _shown(names) -> str:
    names = sorted(names)
    shown = ", ".join(quote(name) for name in names[:MAX_NAMES_SHOWN])
    more = len(names) - MAX_NAMES_SHOWN
    return shown + (f" and {more} more" if more > 0 else "") if names else "none"


def _find(wanted: str, named: dict, extra_forms=lambda name: ()) -> object | None:
    """The entry named `wanted`: by its exact name, else the only one whose name without a
    namespace (``Armature|walk``, ``mixamorig:Hips``) or in an importer's form is `wanted`."""
    if wanted in named:
        return named[wanted]
    found = [value for name, value in named.items()
             if canonical_name(name) == wanted or wanted in extra_forms(name)]
    return found[0] if len(found) == 1 else None


def _animated_by(obj: bpy.types.Object, loaded: LoadedFile) -> dict[str, bpy.types.Action]:
    """The file's actions that animate the armature (slot-aware on 4.4+), by the file's names."""
    return {name: action for name, action in loaded.actions.items() if compat.animates(obj, action)}


def _plays(obj: bpy.types.Object, action: bpy.types.Action) -> bool:
    """Does the armature play the action (assigned, or in one of its NLA strips)?"""
    anim = obj.animation_data
    return anim is not None and (anim.action == action
                                 or any(strip.action == action for track in anim.nla_tracks for strip in track.strips))


def pick_armature(loaded: LoadedFile, label: str, flag: str, wanted: str | None,
                  action: str | None = None) -> bpy.types.Object:
    """The armature a source reads: `wanted` (the file's name for it), else the file's only
    armature, else the only one that plays the action named `action` (or, without `action`,
    any of the file's actions), else the only one such actions animate."""
    where = f"{label} ({quote(loaded.path)})"
    armatures = {name: obj for name, obj in loaded.armatures.items() if len(obj.data.bones)}
    if not armatures:
        raise PcaBlendError(f"{where} has no armature with bones")
    if wanted is not None:
        found = _find(wanted, armatures)
        if found is None:
            raise PcaBlendError(f"{where} has no armature {quote(wanted)}; its armatures: {_shown(armatures)}")
        return found
    if len(armatures) == 1:
        return next(iter(armatures.values()))

    def candidates(obj: bpy.types.Object) -> list[bpy.types.Action]:
        actions = _animated_by(obj, loaded)
        if action is None:
            return list(actions.values())
        found = _find(action, actions, _importer_forms(obj))
        return [found] if found is not None else []

    for test in (lambda obj: any(_plays(obj, a) for a in candidates(obj)), lambda obj: bool(candidates(obj))):
        chosen = [obj for obj in armatures.values() if test(obj)]
        if len(chosen) == 1:
            return chosen[0]
        if len(chosen) > 1:
            break
    raise PcaBlendError(f"{where} has {len(armatures)} armatures: {_shown(armatures)}; pick one with {flag}")


def _importer_forms(obj: bpy.types.Object):
    """Names an importer gives an animation called `name` on this armature: glTF on Blender
    4.2 names its action ``name_<object>``."""
    suffix = "_" + obj.name
    return lambda name: (name[: -len(suffix)],) if name.endswith(suffix) and len(name) > len(suffix) else ()


def pick_source(loaded: LoadedFile, label: str, armature: str | None = None,
                action: str | None = None) -> Source:
    """The (armature, action) source of `label` ('A' or 'B') in the file (see `pick_armature`):
    the action named `action`, else the only action of the file that animates the armature.
    A bad or missing choice is one line listing what the file has."""
    letter = label.lower()
    obj = pick_armature(loaded, label, f"--armature-{letter}", armature, action)
    where = f"{label} ({quote(loaded.path)})"
    actions = _animated_by(obj, loaded)
    if action is not None:
        found = _find(action, actions, _importer_forms(obj))
        if found is None:
            elsewhere = _find(action, loaded.actions)
            if elsewhere is not None:
                raise PcaBlendError(f"{where}: action {quote(action)} does not animate armature {quote(obj.name)}; "
                                    f"its actions: {_shown(actions)}")
            raise PcaBlendError(f"{where} has no action {quote(action)} for armature {quote(obj.name)}; "
                                f"its actions: {_shown(actions)}")
        return _source(loaded, obj, found)
    if not actions:
        raise PcaBlendError(f"{where}: no action animates armature {quote(obj.name)}")
    if len(actions) > 1:
        raise PcaBlendError(f"{where} has {len(actions)} actions for armature {quote(obj.name)}: "
                            f"{_shown(actions)}; pick one with --action-{letter}")
    return _source(loaded, obj, next(iter(actions.values())))


def _source(loaded: LoadedFile, obj: bpy.types.Object, action: bpy.types.Action) -> Source:
    # A BVH armature plays its one action and is named after its file, as in 0.1.
    return Source(obj) if loaded.kind == "BVH" and action == compat.assigned_action(obj) else Source(obj, action)


def _clip_source(loaded: LoadedFile, source: Source) -> str:
    """How messages name a source: its file, and the action where the file may hold several."""
    if loaded.kind == "BVH":
        return quote(loaded.path)
    return f"{quote(loaded.path)} action {quote(source.resolved_action().name)}"


def read_pair(context: bpy.types.Context, loaded_a: LoadedFile, loaded_b: LoadedFile, source_a: Source,
              source_b: Source, base: str) -> SourceClips:
    """Both sources in the base's layout (`sources.read_sources`), each clip's frame time that
    of its own file's rate, each named for messages by its file; the scene then takes the
    base's rate, so that a result keyed on the base's timeline plays at its own."""
    scene = context.scene
    read = read_sources(source_a, source_b, scene, base=base)
    clips = []
    for loaded, source, clip in ((loaded_a, source_a, read.clip_a), (loaded_b, source_b, read.clip_b)):
        if not rigs.has_stored_skeleton(source.obj):  # read at the scene's rate: its file's may differ
            clip = replace(clip, frame_time=clip.frame_time * loaded.seconds_per_frame(source.obj, scene)
                           / rigs.scene_seconds(scene))
        clips.append(clip.with_motion(clip.motion, source=_clip_source(loaded, source)))
    base_loaded, base_source = (loaded_a, source_a) if base == "a" else (loaded_b, source_b)
    if not rigs.has_stored_skeleton(base_source.obj):
        rigs.set_scene_seconds(scene, base_loaded.seconds_per_frame(base_source.obj, scene))
    return replace(read, clip_a=clips[0], clip_b=clips[1])
