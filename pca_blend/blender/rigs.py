"""The skeleton of any armature, as BVH-style joints in the file's axes.

An armature imported (or baked) by pca_blend keeps its BVH file's layout as a custom property
and uses it, so that its export gives the file's layout back; it also keeps the axes it was
imported with (a Z-up BVH, as Blender's exporter writes, is imported as it stands), so that
reading and export invert exactly those. Any other armature's skeleton
is read from the armature itself: joints are its bones, parents before children; offsets
are the rest heads' differences and End Sites the leaf bones' tails, in armature space
turned to the file's axes (Y up) by G⁻¹; each bone rotates in its own Euler order (the mode
reversed: Blender names the order of application) or ZXY for quaternion and axis-angle bones;
position channels go to the bones the actions move by ``location`` keys.
"""

from __future__ import annotations

import json
from typing import Iterable

import bpy
import numpy as np
from bpy_extras.io_utils import axis_conversion

from ..core.errors import PcaBlendError
from ..core.motion.clip import POSITION_CHANNELS, Clip, Joint, Skeleton, skeleton_from_dict, skeleton_to_dict
from ..core.rotations.so3 import nearest_rotation
from . import compat

# Custom properties the add-on keeps on armatures it imports or bakes.
SKELETON_PROPERTY = "pca_blend_skeleton"
FRAME_TIME_PROPERTY = "pca_blend_frame_time"
SOURCE_PROPERTY = "pca_blend_source"
AXES_PROPERTY = "pca_blend_axes"  # "forward,up": the BVH importer's axis_forward and axis_up

# The BVH importer's default axes: a Y-up file facing +Z stands up facing -Y in Blender.
DEFAULT_AXES = ("-Z", "Y")
# A Z-up file, as Blender's BVH exporter writes it (Blender's own axes), imported unturned.
Z_UP_AXES = ("Y", "Z")
AXIS_NAMES = ("X", "Y", "Z", "-X", "-Y", "-Z")

EULER_MODES = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
NON_EULER_ORDER = "ZXY"  # file order for quaternion and axis-angle bones (the usual BVH one)


def axes_matrix(axes: tuple[str, str] = DEFAULT_AXES) -> np.ndarray:
    """G: the change from a file's axes (`axes` = the importer's axis_forward, axis_up) to Blender's."""
    forward, up = axes
    return np.array(axis_conversion(from_forward=forward, from_up=up).to_3x3(), dtype=float)


def stored_axes(obj: bpy.types.Object | None) -> tuple[str, str]:
    """The axes the armature's file was imported with (the default where none are stored)."""
    text = obj.get(AXES_PROPERTY) if obj is not None else None
    if not isinstance(text, str):
        return DEFAULT_AXES
    forward, _, up = text.partition(",")
    if forward not in AXIS_NAMES or up not in AXIS_NAMES or forward.lstrip("-") == up.lstrip("-"):
        raise PcaBlendError(f"armature '{obj.name}': the stored file axes {text!r} are damaged")
    return forward, up


def store_axes(obj: bpy.types.Object, axes: tuple[str, str]) -> None:
    """Remember the axes the armature's file was imported with (see `stored_axes`)."""
    obj[AXES_PROPERTY] = ",".join(axes)


def file_axes(obj: bpy.types.Object | None = None) -> np.ndarray:
    """G: the change from the armature's file axes to Blender's: the axes it was imported
    with, else the BVH importer's default (-Z forward, Y up); without `obj`, the default."""
    return axes_matrix(stored_axes(obj))


def pose_path(bone_name: str, prop: str) -> str:
    """The F-curve data path of a pose bone's property, e.g. ``pose.bones["Hips"].location``."""
    return f'pose.bones["{bpy.utils.escape_identifier(bone_name)}"].{prop}'


def store_skeleton(obj: bpy.types.Object, clip: Clip, frame_seconds: float | None = None) -> None:
    """Remember the file's hierarchy on the armature, for extraction and export, and what one
    frame of its actions lasts (`frame_seconds`; default the clip's frame time: a key a frame)."""
    layout = json.dumps(skeleton_to_dict(clip.skeleton))
    frame_time = float(clip.frame_time if frame_seconds is None else frame_seconds)
    # Set only when they change: a Live re-bake stores the same layout every time.
    if obj.get(SKELETON_PROPERTY) != layout:
        obj[SKELETON_PROPERTY] = layout
    if obj.get(FRAME_TIME_PROPERTY) != frame_time:
        obj[FRAME_TIME_PROPERTY] = frame_time
    if clip.source:
        obj[SOURCE_PROPERTY] = clip.source


def has_stored_skeleton(obj: bpy.types.Object) -> bool:
    """Was the armature imported or baked by pca_blend (does it keep a BVH layout)?"""
    return SKELETON_PROPERTY in obj


def stored_skeleton(obj: bpy.types.Object) -> tuple[Skeleton, float]:
    """The hierarchy and frame time kept on an armature imported or baked by pca_blend."""
    text = obj.get(SKELETON_PROPERTY)
    if not isinstance(text, str):
        raise PcaBlendError(
            f"armature '{obj.name}' was not imported by PCA Blend (no BVH layout stored on it); "
            "import it with 'Import BVH Pair'"
        )
    try:
        skeleton = skeleton_from_dict(json.loads(text))
    except (ValueError, KeyError, TypeError) as error:
        raise PcaBlendError(f"armature '{obj.name}': the stored BVH layout is damaged ({error})") from None
    return skeleton, float(obj.get(FRAME_TIME_PROPERTY, 1.0 / 30.0))


def rotation_order(pose_bone: bpy.types.PoseBone) -> str:
    """The file order of a bone's three rotation channels: its Euler mode reversed, or ZXY."""
    mode = pose_bone.rotation_mode
    return mode[::-1] if mode in EULER_MODES else NON_EULER_ORDER


# A location key within this fraction of the armature's size of zero holds the bone at its
# rest place: Blender's glTF and FBX importers key every bone's location, almost all at rest.
STILL_LOCATION = 1e-5


def _armature_size(obj: bpy.types.Object) -> float:
    points = np.array([p for bone in obj.data.bones for p in (bone.head_local, bone.tail_local)], dtype=float)
    return float(np.ptp(points, axis=0).max()) if len(points) else 0.0


def location_keyed_bones(obj: bpy.types.Object, action: bpy.types.Action, slot=None) -> set[str]:
    """Names of the armature's bones whose ``location`` the action keys away from the rest
    place (for the object's slot): keys that all hold the bone at rest do not count."""
    slot = slot if slot is not None else compat.slot_for(obj, action)
    paths = {pose_path(bone.name, "location"): bone.name for bone in obj.data.bones}
    tolerance = STILL_LOCATION * _armature_size(obj)
    moved = set()
    for curve in compat.action_fcurves(action, slot):
        count = len(curve.keyframe_points)
        if curve.data_path not in paths or not count or paths[curve.data_path] in moved:
            continue
        co = np.empty(2 * count, dtype=np.float32)
        curve.keyframe_points.foreach_get("co", co)
        if np.abs(co[1::2]).max() > tolerance:
            moved.add(paths[curve.data_path])
    return moved


def _bones_parents_first(obj: bpy.types.Object) -> list[bpy.types.Bone]:
    """The armature's bones depth first, each tree in the armature's order (as a BVH lists them)."""
    ordered = []
    pending = [bone for bone in reversed(list(obj.data.bones)) if bone.parent is None]
    while pending:
        bone = pending.pop()
        ordered.append(bone)
        pending.extend(reversed(list(bone.children)))
    return ordered


def built_skeleton(obj: bpy.types.Object, position_bones: Iterable[str] = ()) -> Skeleton:
    """The armature's own skeleton (see the module note); `position_bones` get position channels."""
    if obj.type != 'ARMATURE' or not len(obj.data.bones):
        raise PcaBlendError(f"'{obj.name}' is not an armature with bones")
    axes_inverse = file_axes(obj).T
    positioned = set(position_bones)
    bones = _bones_parents_first(obj)
    index_of = {bone.name: index for index, bone in enumerate(bones)}
    joints = []
    for bone in bones:
        head = np.array(bone.head_local, dtype=float)
        parent_head = np.array(bone.parent.head_local, dtype=float) if bone.parent else np.zeros(3)
        tail = np.array(bone.tail_local, dtype=float)
        order = rotation_order(obj.pose.bones[bone.name])
        channels = (POSITION_CHANNELS if bone.name in positioned else ()) + tuple(f"{a}rotation" for a in order)
        joints.append(Joint(
            name=bone.name,
            parent=index_of[bone.parent.name] if bone.parent else -1,
            offset=axes_inverse @ (head - parent_head),
            channels=channels,
            end_site=None if bone.children else axes_inverse @ (tail - head),
        ))
    return Skeleton(tuple(joints))


def armature_skeleton(obj: bpy.types.Object, actions: Iterable[bpy.types.Action] = (),
                      position_bones: Iterable[str] = ()) -> Skeleton:
    """The stored BVH layout where the armature has one, else its own skeleton with position
    channels on the bones any of `actions` keys ``location`` on (and on `position_bones`)."""
    if has_stored_skeleton(obj):
        return stored_skeleton(obj)[0]
    positioned = set(position_bones)
    for action in actions:
        positioned |= location_keyed_bones(obj, action)
    return built_skeleton(obj, positioned)


def seconds_per_frame(obj: bpy.types.Object, scene: bpy.types.Scene) -> float:
    """What one Blender frame of the armature's actions lasts: its BVH file's frame time where
    pca_blend imported it (one key per file frame), else the scene's (fps and fps_base)."""
    if has_stored_skeleton(obj):
        return stored_skeleton(obj)[1]
    return scene_seconds(scene)


def scene_seconds(scene: bpy.types.Scene) -> float:
    """What one frame of the scene lasts (fps and fps_base)."""
    return float(scene.render.fps_base) / float(scene.render.fps)


def set_scene_seconds(scene: bpy.types.Scene, seconds: float) -> None:
    """Give the scene the frame rate at which one frame lasts `seconds` (an integer fps and
    the fps_base that makes it exact, as Blender's BVH importer sets them); a scene already
    at that rate is left as it is."""
    if abs(scene_seconds(scene) - seconds) <= 1e-12 * seconds:
        return
    rate = 1.0 / seconds
    scene.render.fps = max(1, int(round(rate)))
    scene.render.fps_base = scene.render.fps / rate


_REST_ROTATIONS_KEPT = 8  # armatures whose rests were last asked for (a Live re-bake asks every time)
_rest_rotations_kept: dict[tuple, np.ndarray] = {}


def rest_rotations(obj: bpy.types.Object, skeleton: Skeleton) -> np.ndarray:
    """(J, 3, 3) M0 = G⁻¹ · M per joint: the bone's rest orientation in the file's axes
    (read-only; kept for the same rest matrices, axes and joints)."""
    bones = obj.data.bones
    matrices = np.empty(16 * len(bones), dtype=np.float32)
    bones.foreach_get("matrix_local", matrices)  # column-major, as Blender keeps them
    axes_inverse = file_axes(obj).T
    names = tuple(joint.name for joint in skeleton.joints)
    key = (matrices.tobytes(), axes_inverse.tobytes(), tuple(bones.keys()), names)
    kept = _rest_rotations_kept.get(key)
    if kept is not None:
        return kept
    place = {name: index for index, name in enumerate(bones.keys())}
    local = np.swapaxes(matrices.reshape(-1, 4, 4)[:, :3, :3], -1, -2).astype(float)
    rests = np.empty((len(names), 3, 3))
    for index, name in enumerate(names):
        if name not in place:
            raise PcaBlendError(f"armature '{obj.name}' has no bone '{name}'")
        rests[index] = axes_inverse @ local[place[name]]
    # Blender keeps matrices in float32, so they are orthonormal only to about 1e-7. Near
    # gimbal lock Euler decomposition amplifies that into hundredths of a degree: use the
    # nearest true rotation (polar decomposition) instead.
    rests = nearest_rotation(rests)
    rests.setflags(write=False)
    if len(_rest_rotations_kept) >= _REST_ROTATIONS_KEPT:
        _rest_rotations_kept.pop(next(iter(_rest_rotations_kept)))
    _rest_rotations_kept[key] = rests
    return rests
