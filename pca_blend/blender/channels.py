"""Armature actions to the core's channel arrays and back, in the BVH file's own convention.

Blender's BVH importer keys each pose bone in bone space, ``rest⁻¹ · R_file · rest`` (with
the Y-up to Z-up change folded into the rest matrices), and the root's location relative to
its rest head. Those values depend on the bone rolls Blender chose, so two people's clips
would not be comparable. Here the file's own local rotations are recovered,
``R_file = G⁻¹ · M · R_pose · M⁻¹ · G``, and put back the same way when baking, all
vectorised with numpy. Reading uses ``foreach_get``; writing ``keyframe_points.add`` and
``foreach_set``.
"""

from __future__ import annotations

import json

import bpy
import numpy as np
from bpy_extras.io_utils import axis_conversion

from ..core.rotations.continuity import make_continuous
from ..core.rotations.euler import blender_values, euler_from_blender, euler_to_matrix, matrix_to_euler, unwrap
from ..core.motion.clip import Clip, Skeleton, skeleton_from_dict, skeleton_to_dict
from ..core.errors import PcaBlendError
from . import compat

# Custom properties the add-on keeps on armatures it imports or bakes.
SKELETON_PROPERTY = "pca_blend_skeleton"
FRAME_TIME_PROPERTY = "pca_blend_frame_time"
SOURCE_PROPERTY = "pca_blend_source"

_AXIS_INDEX = {"X": 0, "Y": 1, "Z": 2}
_LINEAR = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items["LINEAR"].value


def file_axes() -> np.ndarray:
    """G: the importer's default axis change (BVH's -Z forward, Y up, to Blender's)."""
    return np.array(axis_conversion(from_forward='-Z', from_up='Y').to_3x3(), dtype=float)


def store_skeleton(obj: bpy.types.Object, clip: Clip) -> None:
    """Remember the file's hierarchy and frame time on the armature, for extraction and export."""
    obj[SKELETON_PROPERTY] = json.dumps(skeleton_to_dict(clip.skeleton))
    obj[FRAME_TIME_PROPERTY] = float(clip.frame_time)
    if clip.source:
        obj[SOURCE_PROPERTY] = clip.source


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


def _rest_rotations(obj: bpy.types.Object, skeleton: Skeleton) -> np.ndarray:
    """(J, 3, 3) M0 = G⁻¹ · M per joint: the bone's rest orientation in the file's axes."""
    bones = obj.data.bones
    axes_inverse = file_axes().T
    rests = np.empty((len(skeleton.joints), 3, 3))
    for index, joint in enumerate(skeleton.joints):
        bone = bones.get(joint.name)
        if bone is None:
            raise PcaBlendError(f"armature '{obj.name}' has no bone '{joint.name}'")
        rests[index] = axes_inverse @ np.array(bone.matrix_local.to_3x3(), dtype=float)
    # Blender keeps matrices in float32, so they are orthonormal only to about 1e-7. Near
    # gimbal lock Euler decomposition amplifies that into hundredths of a degree: use the
    # nearest true rotation (polar decomposition) instead.
    u, _, vt = np.linalg.svd(rests)
    return u @ vt


def _pose_path(bone_name: str, prop: str) -> str:
    return f'pose.bones["{bpy.utils.escape_identifier(bone_name)}"].{prop}'


def _action_frames(curves: list[bpy.types.FCurve]) -> np.ndarray:
    """The whole frames the action spans (keys are on whole frames after import or bake)."""
    starts, ends = [], []
    for curve in curves:
        if len(curve.keyframe_points):
            start, end = curve.range()
            starts.append(start)
            ends.append(end)
    if not starts:
        return np.zeros(0)
    return np.arange(round(min(starts)), round(max(ends)) + 1, dtype=float)


def _sample(curve: bpy.types.FCurve, frames: np.ndarray) -> np.ndarray:
    """Curve values at `frames`: straight from the keys when they sit on exactly those frames."""
    count = len(curve.keyframe_points)
    if count == len(frames):
        co = np.empty(2 * count, dtype=np.float32)
        curve.keyframe_points.foreach_get("co", co)
        if np.array_equal(co[0::2], frames.astype(np.float32)):
            return co[1::2].astype(float)
    return np.array([curve.evaluate(frame) for frame in frames])


def read_clip(obj: bpy.types.Object, name: str | None = None) -> Clip:
    """The armature's current action as a core clip, in the layout stored at import."""
    skeleton, frame_time = stored_skeleton(obj)
    curves = {(c.data_path, c.array_index): c for c in compat.fcurves_of(obj)}
    frames = _action_frames(list(curves.values()))
    if frames.size == 0:
        raise PcaBlendError(f"armature '{obj.name}' has no keyed animation to read")
    rests = _rest_rotations(obj, skeleton)
    motion = np.zeros((frames.size, skeleton.channel_count))
    pose_bones = obj.pose.bones

    for index, joint in enumerate(skeleton.joints):
        pose_bone = pose_bones[joint.name]
        columns = skeleton.channel_columns(index)

        def values(prop: str, current) -> np.ndarray:
            out = np.empty((frames.size, 3))
            for axis in range(3):
                curve = curves.get((_pose_path(joint.name, prop), axis))
                out[:, axis] = _sample(curve, frames) if curve is not None else current[axis]
            return out

        order = joint.rotation_order
        if order:
            if len(order) != 3:
                raise PcaBlendError(
                    f"joint '{joint.name}' has {len(order)} rotation channels; Blender's BVH importer "
                    "needs 0 or 3"
                )
            pose_rotations = _pose_rotation_matrices(obj, pose_bone, values)
            # R_file = M0 · R_pose · M0⁻¹ (M0 is a rotation, so its inverse is its transpose)
            file_rotations = rests[index] @ pose_rotations @ rests[index].T
            # The principal triple (middle angle within ±90°) is what BVH files hold; only 2π
            # jumps are removed, so values match the file's modulo 360°.
            angles = unwrap(matrix_to_euler(file_rotations, order))
            motion[:, skeleton.joint_rotation_columns(index)] = angles
        if joint.has_position:
            # The importer keys M0⁻¹ · (p - offset); undo it.
            positions = values("location", pose_bone.location) @ rests[index].T + joint.offset
            for column, channel in zip(columns, joint.channels):
                if channel.endswith("position"):
                    motion[:, column] = positions[:, _AXIS_INDEX[channel[0]]]
    return Clip(name or obj.name, skeleton, frame_time, motion)


def _pose_rotation_matrices(obj, pose_bone, values) -> np.ndarray:
    mode = pose_bone.rotation_mode
    if mode in ("QUATERNION", "AXIS_ANGLE"):
        raise PcaBlendError(
            f"bone '{pose_bone.name}' of '{obj.name}' rotates in {mode} mode; "
            "PCA Blend reads Euler rotations as Blender's BVH importer (rotate mode Native) keys them"
        )
    xyz = values("rotation_euler", pose_bone.rotation_euler)
    return euler_from_blender(xyz, mode)


class _CurveWriter:
    """Writes whole F-curves with one key per frame, reusing its buffers from curve to curve."""

    def __init__(self, obj: bpy.types.Object, frames: np.ndarray):
        self.new_fcurve = compat.fcurve_maker(obj)
        self.count = frames.size
        self.co = np.empty(2 * frames.size, dtype=np.float32)
        self.co[0::2] = frames
        self.interpolation = np.full(frames.size, _LINEAR, dtype=np.int32)

    def write(self, data_path: str, index: int, group: str, values: np.ndarray) -> None:
        curve = self.new_fcurve(data_path, index, group)
        points = curve.keyframe_points
        points.add(self.count)
        self.co[1::2] = values
        points.foreach_set("co", self.co)
        points.foreach_set("interpolation", self.interpolation)
        curve.update()


def _pose_euler_values(obj: bpy.types.Object, clip: Clip, rests: np.ndarray) -> dict[int, np.ndarray]:
    """Blender's (x, y, z) Euler values per rotating joint: R_pose = M0⁻¹ · R_file · M0.

    Joints that share a file order and a Blender rotation mode are converted together, so the
    cost does not grow with the number of bones one numpy call at a time.
    """
    skeleton = clip.skeleton
    groups: dict[tuple[str, str], list[int]] = {}
    for index, joint in enumerate(skeleton.joints):
        if not joint.rotation_order:
            continue
        pose_bone = obj.pose.bones[joint.name]
        if pose_bone.rotation_mode in ("QUATERNION", "AXIS_ANGLE"):
            pose_bone.rotation_mode = joint.rotation_order[::-1]  # the Euler mode the importer uses
        groups.setdefault((joint.rotation_order, pose_bone.rotation_mode), []).append(index)

    values = {}
    for (order, mode), indices in groups.items():
        columns = np.array([skeleton.joint_rotation_columns(i) for i in indices])  # (G, 3)
        file_rotations = euler_to_matrix(clip.motion[:, columns], order)  # (F, G, 3, 3)
        group_rests = rests[indices]
        pose_rotations = np.swapaxes(group_rests, -1, -2) @ file_rotations @ group_rests
        ordered = make_continuous(matrix_to_euler(pose_rotations, mode[::-1]), mode[::-1])
        xyz = blender_values(ordered, mode)
        for position, index in enumerate(indices):
            values[index] = xyz[:, position]
    return values


def write_clip(obj: bpy.types.Object, clip: Clip, action_name: str, first_frame: int = 1, *,
               in_place: bool = False) -> bpy.types.Action:
    """Bake the clip into a new action on the armature (keys on every frame, LINEAR).

    With `in_place`, the armature's own action is emptied and keyed again (and renamed), so
    re-baking piles up no actions. The armature's rest pose must be the one its stored layout
    describes (a copy of the base clip's armature).
    """
    skeleton = clip.skeleton
    rests = _rest_rotations(obj, skeleton)
    frames = np.arange(clip.frame_count, dtype=float) + first_frame
    euler_values = _pose_euler_values(obj, clip, rests)  # all the maths before any key changes
    action = compat.assigned_action(obj) if in_place else None
    if action is None:
        action = compat.assign_new_action(obj, action_name)
    else:
        compat.clear_fcurves(obj)
        action.name = action_name
    writer = _CurveWriter(obj, frames)
    for index, joint in enumerate(skeleton.joints):
        if index in euler_values:
            xyz = euler_values[index]
            for axis in range(3):
                writer.write(_pose_path(joint.name, "rotation_euler"), axis, joint.name, xyz[:, axis])
        if joint.has_position:
            positions = np.zeros((clip.frame_count, 3))
            positions[:] = joint.offset  # a missing position channel keeps the rest offset
            for column, channel in zip(skeleton.channel_columns(index), joint.channels):
                if channel.endswith("position"):
                    positions[:, _AXIS_INDEX[channel[0]]] = clip.motion[:, column]
            locations = (positions - joint.offset) @ rests[index]  # M0⁻¹ · (p - offset), row-wise
            for axis in range(3):
                writer.write(_pose_path(joint.name, "location"), axis, joint.name, locations[:, axis])
    store_skeleton(obj, clip)
    return action
