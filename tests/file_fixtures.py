"""Files the batch tests make themselves, through Blender's own exporters.

A *character* is an armature made by Blender's BVH importer from a clip (so its bones carry
the importer's rolls), its bones renamed with a namespace prefix (``mixamorig:Hips``) and
turned to QUATERNION mode, with a small mesh skinned to every bone (so FBX writes a bind
pose, as a real character's file has). Each clip becomes one action of it, keyed one key a
frame at the clip's rate (the clips are resampled to 30 fps), and the whole character is
written with Blender's own exporters: a .glb and a .gltf (every action one animation), an
.fbx (every action one take; Blender adds its ``*_end`` leaf bones), a .blend, and a Z-up BVH
of one action (as Blender's BVH exporter writes: six channels a joint). Imported again into a
24 fps scene, the glTF actions have keys every 0.8 frames.

bpy 4.2 crashes at exit once the modules of its glTF exporter are loaded, so the files are
made in a Python process of their own (`character_files`) and the test process never loads
that exporter; the batch command itself leaves without Blender's exit handlers.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pca_blend.core.motion.clip import Clip, Skeleton
from pca_blend.core.motion.timing import resample

RATE = 30.0  # the characters' actions: 30 keys a second
PREFIX = "mixamorig:"


def at_rate(clip: Clip, rate: float = RATE) -> Clip:
    """The clip resampled to `rate` frames a second over its own duration (Euler channels are
    continuous in the samples, so linear interpolation is a fair motion)."""
    frame_count = int(round((clip.frame_count - 1) * clip.frame_time * rate)) + 1
    return clip.with_motion(resample(clip.motion, frame_count), frame_time=1.0 / rate)


def prefixed(clip: Clip, prefix: str) -> Clip:
    joints = tuple(type(j)(prefix + j.name, j.parent, j.offset, j.channels, j.end_site) for j in clip.skeleton.joints)
    return clip.with_motion(clip.motion, skeleton=Skeleton(joints))


@dataclass(frozen=True)
class Character:
    name: str
    actions: tuple[str, ...]  # the actions' names, one a clip
    clips: tuple[Clip, ...]  # each clip as keyed (resampled, prefixed)


def make_character(bpy, paths, *, name: str = "Char", prefix: str = PREFIX, mode: str = "QUATERNION",
                   mesh: bool = True) -> Character:
    """In a fresh scene at 30 fps: the character made from the BVH files `paths` (the first
    gives the bones), one action each, named after the file."""
    from pca_blend.blender import channels, compat, pipeline

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = int(RATE), 1.0
    clips = [at_rate(pipeline.read_checked(str(path))) for path in paths]
    imported = pipeline.import_bvh(bpy.context, str(paths[0]), clips[0])
    armature = imported.data.copy()
    armature.name = name
    for bone in armature.bones:
        bone.name = prefix + bone.name
    obj = bpy.data.objects.new(name, armature)
    scene.collection.objects.link(obj)
    old_actions = [a for a in bpy.data.actions]
    bpy.data.objects.remove(imported)
    for action in old_actions:
        bpy.data.actions.remove(action)
    bpy.context.view_layer.update()
    for pose_bone in obj.pose.bones:
        pose_bone.rotation_mode = mode
    keyed = []
    names = []
    for path, clip in zip(paths, clips):
        clip = prefixed(clip.with_motion(clip.motion, name=Path(path).stem), prefix)
        action = bpy.data.actions.new(Path(path).stem)
        action.use_fake_user = True
        channels.write_action(obj, clip, action, frames=1.0 + np.arange(clip.frame_count))
        compat.assign(obj, action)  # as a user's action once played (4.2's glTF exporter needs that)
        keyed.append(clip)
        names.append(action.name)
    compat.assign(obj, bpy.data.actions[names[0]])
    if mesh:
        _skinned_mesh(bpy, obj)
    scene.frame_start, scene.frame_end = 1, max(c.frame_count for c in keyed)
    scene.frame_set(1)
    return Character(name, tuple(names), tuple(keyed))


def _skinned_mesh(bpy, obj) -> None:
    """A small mesh, one triangle a bone near its head, each weighted to its bone, parented to
    the armature with an Armature modifier."""
    vertices, faces = [], []
    for bone in obj.data.bones:
        head = np.array(bone.head_local)
        start = len(vertices)
        vertices += [tuple(head), tuple(head + (0.5, 0, 0)), tuple(head + (0, 0, 0.5))]
        faces.append((start, start + 1, start + 2))
    data = bpy.data.meshes.new(obj.name + "_body")
    data.from_pydata(vertices, [], faces)
    body = bpy.data.objects.new(obj.name + "_body", data)
    bpy.context.scene.collection.objects.link(body)
    for index, bone in enumerate(obj.data.bones):
        group = body.vertex_groups.new(name=bone.name)
        group.add([3 * index, 3 * index + 1, 3 * index + 2], 1.0, 'REPLACE')
    body.parent = obj
    modifier = body.modifiers.new("Armature", 'ARMATURE')
    modifier.object = obj


def _select(bpy, obj) -> None:
    for other in bpy.context.view_layer.objects:
        other.select_set(other == obj or other.parent == obj)
    bpy.context.view_layer.objects.active = obj


def export_gltf(bpy, character: Character, path: Path, *, separate: bool = False) -> Path:
    """The character and every action (one animation each), with Blender's glTF exporter."""
    from pca_blend.blender.pipeline import blender_output_silenced

    _select(bpy, bpy.data.objects[character.name])
    with blender_output_silenced():
        bpy.ops.export_scene.gltf(filepath=str(path), export_format='GLTF_SEPARATE' if separate else 'GLB',
                                  use_selection=True, export_animation_mode='ACTIONS')
    return path


def export_fbx(bpy, character: Character, path: Path, *, with_mesh: bool = True) -> Path:
    """The character and every action (one take each), with Blender's FBX exporter and its
    defaults (leaf bones added), but for the curve simplification: by default it drops keys
    it deems redundant, which moved the walks' joints by up to 0.5 degrees."""
    from pca_blend.blender.pipeline import blender_output_silenced

    obj = bpy.data.objects[character.name]
    _select(bpy, obj)
    if not with_mesh:
        for child in obj.children:
            child.select_set(False)
    with blender_output_silenced():
        bpy.ops.export_scene.fbx(filepath=str(path), use_selection=True, bake_anim_use_all_actions=True,
                                 bake_anim_use_nla_strips=False, bake_anim_simplify_factor=0.0)
    return path


def save_blend(bpy, path: Path) -> Path:
    from pca_blend.blender.pipeline import save_blend_copy

    save_blend_copy(str(path))
    return path


def export_z_up_bvh(bpy, character: Character, action_name: str, path: Path) -> Path:
    """One action of the character with Blender's BVH exporter (Z up, six channels a joint)."""
    from pca_blend.blender import compat
    from pca_blend.blender.pipeline import blender_output_silenced

    obj = bpy.data.objects[character.name]
    compat.assign(obj, bpy.data.actions[action_name])
    clip = character.clips[character.actions.index(action_name)]
    _select(bpy, obj)
    with blender_output_silenced():
        bpy.ops.export_anim.bvh(filepath=str(path), frame_start=1, frame_end=clip.frame_count)
    return path


def keyed_clips(paths, prefix: str = PREFIX) -> tuple[Clip, ...]:
    """The clips `make_character` keys, as it keys them (resampled, prefixed, named)."""
    from pca_blend.core.io.bvh import read_bvh

    clips = [at_rate(read_bvh(path)) for path in paths]
    return tuple(prefixed(clip.with_motion(clip.motion, name=Path(path).stem), prefix)
                 for clip, path in zip(clips, paths))


FILES = ("glb", "gltf", "fbx", "blend", "zup_a", "zup_b", "bare_fbx")


def write_character_files(bpy, folder: Path, paths) -> dict[str, Path]:
    """Every file of the character made from the two BVH files `paths` (in this Blender)."""
    character = make_character(bpy, paths)
    a, b = character.actions
    return {
        "glb": export_gltf(bpy, character, folder / "char.glb"),
        "gltf": export_gltf(bpy, character, folder / "char.gltf", separate=True),
        "fbx": export_fbx(bpy, character, folder / "char.fbx"),
        "blend": save_blend(bpy, folder / "char.blend"),
        "zup_a": export_z_up_bvh(bpy, character, a, folder / "zup_a.bvh"),
        "zup_b": export_z_up_bvh(bpy, character, b, folder / "zup_b.bvh"),
        "bare_fbx": export_fbx(bpy, character, folder / "bare.fbx", with_mesh=False),
    }


_SCRIPT = """
import json, os, sys
from pathlib import Path
import bpy
import file_fixtures
files = file_fixtures.write_character_files(bpy, Path(sys.argv[1]), [Path(p) for p in sys.argv[2:]])
sys.stdout.write(json.dumps({kind: str(path) for kind, path in files.items()}))
sys.stdout.flush()
os._exit(0)  # past bpy 4.2's crash at exit after a glTF export
"""


def character_files(folder: Path, paths) -> dict[str, Path]:
    """`write_character_files` in a Python process of its own (see the module note)."""
    tests = Path(__file__).resolve().parent
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tests.parent), str(tests)]),
               BLENDER_USER_RESOURCES=str(folder / "blender_user"))
    done = subprocess.run([sys.executable, "-c", _SCRIPT, str(folder), *map(str, paths)], env=env,
                          capture_output=True, text=True, timeout=600)
    if done.returncode != 0:
        raise RuntimeError(f"making the character's files failed:\n{done.stderr[-3000:]}")
    return {kind: Path(path) for kind, path in json.loads(done.stdout.strip().splitlines()[-1]).items()}
