"""Armature actions to the core's channel arrays and back, in the BVH file's own convention.

Blender keys each pose bone in bone space: Blender's BVH importer keys ``rest⁻¹ · R_file ·
rest`` (with the Y-up to Z-up change folded into the rest matrices) and the root's location
relative to its rest head, and any other rig is keyed relative to its own rest pose. Those
values depend on the bone rolls, so two people's clips would not be comparable. Here each
bone's rotation in the file's convention is recovered, ``R_file = G⁻¹ · M · R_pose · M⁻¹ · G``
(M the bone's rest ``matrix_local``, G the importer's axis change), whatever the bone's
rotation mode (Euler of any order, quaternion, axis-angle), and put back the same way when
baking, each bone in its own mode. An action is read straight from its F-curves for the
armature's slot, without assigning it and without evaluating the pose (so constraints and
drivers do not count), at its own key times (`keytimes`). Writing uses
``keyframe_points.add`` and ``foreach_set``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import bpy
import numpy as np

from ..core.errors import PcaBlendError
from ..core.motion.clip import Clip, Skeleton
from ..core.rotations.continuity import make_continuous
from ..core.rotations.euler import (blender_values, euler_from_blender, euler_to_matrix, matrix_to_euler, twin_triples,
                                    unwrap, wrap)
from ..core.rotations.so3 import (axis_angles_to_rotations, continuous_quaternions, quaternions_to_rotations,
                                  rotations_to_axis_angles, to_quaternions)
from . import compat
from .keytimes import key_times, sample_curve, sample_frames
from .rigs import (FRAME_TIME_PROPERTY, SKELETON_PROPERTY, SOURCE_PROPERTY, armature_skeleton, file_axes,  # noqa: F401
                   pose_path, rest_rotations, seconds_per_frame, store_skeleton, stored_skeleton)

_AXIS_INDEX = {"X": 0, "Y": 1, "Z": 2}
_LINEAR = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items["LINEAR"].value

# Per rotation mode: the pose bone property keyed, and its rest value (Blender's defaults).
ROTATION_PROPERTIES = {
    "QUATERNION": ("rotation_quaternion", (1.0, 0.0, 0.0, 0.0)),
    "AXIS_ANGLE": ("rotation_axis_angle", (0.0, 0.0, 1.0, 0.0)),  # (angle, x, y, z)
}
EULER_PROPERTY = ("rotation_euler", (0.0, 0.0, 0.0))
_ROTATION_PATHS = ("rotation_euler", "rotation_quaternion", "rotation_axis_angle")


def rotation_property(mode: str) -> tuple[str, tuple[float, ...]]:
    """The property a bone in `mode` is keyed on, and its rest value."""
    return ROTATION_PROPERTIES.get(mode, EULER_PROPERTY)


def bone_rotations(mode: str, values: np.ndarray) -> np.ndarray:
    """(F, 3, 3) rotations of a pose bone's keyed values in its rotation mode, as Blender
    plays them (quaternions and axes normalised)."""
    if mode == "QUATERNION":
        return quaternions_to_rotations(values)
    if mode == "AXIS_ANGLE":
        return axis_angles_to_rotations(values)
    return euler_from_blender(values, mode)


def bone_values(mode: str, rotations: np.ndarray, *, start_near_zero: bool = False) -> np.ndarray:
    """(F, ..., n) a pose bone's values in its rotation mode for (F, ..., 3, 3) rotations,
    continuous along time: quaternions sign-continuous, axis-angle with a continuous axis,
    Euler angles on the triple and 2π branches nearest the frame before.

    Euler angles start on the principal triple (middle angle within ±90°), or, with
    `start_near_zero`, on whichever of the two triples has the smaller sum of absolute
    angles, as Blender's importer starts (``to_euler(mode, (0, 0, 0))``)."""
    if mode == "QUATERNION":
        return continuous_quaternions(to_quaternions(rotations))
    if mode == "AXIS_ANGLE":
        return rotations_to_axis_angles(rotations)
    order = mode[::-1]  # Blender names the order of application, the file the reverse
    angles = matrix_to_euler(rotations, order)
    if start_near_zero and len(angles):
        twins = wrap(twin_triples(angles))
        takes_twin = np.abs(twins[0]).sum(axis=-1) < np.abs(angles[0]).sum(axis=-1)
        angles = np.where(takes_twin[..., None], twins, angles)
    return blender_values(make_continuous(angles, order), mode)


@dataclass(frozen=True)
class ReadAction:
    """One action read off an armature as a clip."""

    clip: Clip
    unanimated_joints: tuple[str, ...]  # joints the action keys neither rotation nor location of: at rest
    frames: np.ndarray  # (F,) the action's frames sampled, one per clip frame


def _curves_by_path(action: bpy.types.Action, slot) -> dict[tuple[str, int], bpy.types.FCurve]:
    """The action's curves for the slot by (data path, index); muted curves do not play."""
    return {(c.data_path, c.array_index): c for c in compat.action_fcurves(action, slot) if not c.mute}


def read_action(obj: bpy.types.Object, action: bpy.types.Action, slot=None, *,
                skeleton: Skeleton | None = None, scene: bpy.types.Scene | None = None,
                frame_step: float | None = None, name: str | None = None) -> ReadAction:
    """The action as a clip of the armature, read from its F-curves (see the module note).

    `slot` defaults to the action's slot for the armature (`compat.slot_for`); `skeleton` to
    `rigs.armature_skeleton(obj, [action])`. Samples are the action's key times when evenly
    spaced, else its range at its mean key spacing, or `frame_step` frames apart if given; the
    clip's frame time is that spacing in seconds (`rigs.seconds_per_frame`). Bones the action
    does not animate hold their rest (identity rotation, rest offset) and are listed.
    """
    scene = scene or bpy.context.scene
    if slot is None and compat.is_slotted():
        slot = compat.slot_for(obj, action)
        if slot is None:
            raise PcaBlendError(f"action '{action.name}' has no slot for armature '{obj.name}'")
    skeleton = skeleton or armature_skeleton(obj, [action])
    curves = _curves_by_path(action, slot)
    times = key_times(list(curves.values()))
    if times.size == 0:
        raise PcaBlendError(f"action '{action.name}' has no keys for armature '{obj.name}'")
    frames, step = sample_frames(times, frame_step)
    rests = rest_rotations(obj, skeleton)
    motion = np.zeros((frames.size, skeleton.channel_count))
    unanimated = []

    for index, joint in enumerate(skeleton.joints):
        pose_bone = obj.pose.bones[joint.name]
        keyed = False

        def values(prop: str, rest: tuple[float, ...]) -> np.ndarray:
            nonlocal keyed
            out = np.empty((frames.size, len(rest)))
            for axis, rest_value in enumerate(rest):
                curve = curves.get((pose_path(joint.name, prop), axis))
                keyed |= curve is not None
                out[:, axis] = sample_curve(curve, frames) if curve is not None else rest_value
            return out

        order = joint.rotation_order
        if order:
            if len(order) != 3:
                raise PcaBlendError(
                    f"joint '{joint.name}' has {len(order)} rotation channels; pca_blend reads bones "
                    "with 0 or 3"
                )
            mode = pose_bone.rotation_mode
            prop, rest = rotation_property(mode)
            bone_values_keyed = values(prop, rest)
            if not keyed:
                _check_mode_is_keyed(obj, action, curves, joint.name, mode)
            # R_file = M0 · R_pose · M0⁻¹ (M0 is a rotation, so its inverse is its transpose)
            file_rotations = rests[index] @ bone_rotations(mode, bone_values_keyed) @ rests[index].T
            # The principal triple (middle angle within ±90°) is what BVH files hold; only 2π
            # jumps are removed, so values match the file's modulo 360°.
            motion[:, skeleton.joint_rotation_columns(index)] = unwrap(matrix_to_euler(file_rotations, order))
        if joint.has_position:
            # Blender keys M0⁻¹ · (p - offset); undo it.
            positions = values("location", (0.0, 0.0, 0.0)) @ rests[index].T + joint.offset
            for column, channel in zip(skeleton.channel_columns(index), joint.channels):
                if channel.endswith("position"):
                    motion[:, column] = positions[:, _AXIS_INDEX[channel[0]]]
        elif curves.keys() & {(pose_path(joint.name, "location"), axis) for axis in range(3)}:
            keyed = True  # moved, though this layout keeps no position for it
        if not keyed:
            unanimated.append(joint.name)
    frame_time = step * seconds_per_frame(obj, scene)
    clip = Clip(name or action.name, skeleton, frame_time, motion)
    return ReadAction(clip, tuple(unanimated), frames)


def _check_mode_is_keyed(obj, action, curves, bone_name: str, mode: str) -> None:
    """Refuse a bone whose rotation the action keys only in another mode than the bone's own
    (Blender plays none of it: the bone stays at rest)."""
    for prop in _ROTATION_PATHS:
        if any((pose_path(bone_name, prop), axis) in curves for axis in range(4)):
            raise PcaBlendError(
                f"bone '{bone_name}' of '{obj.name}' rotates in {mode} mode, but action '{action.name}' "
                f"keys its {prop}: set the bone's rotation mode to the one its keys are in"
            )


def read_clip(obj: bpy.types.Object, name: str | None = None) -> Clip:
    """The armature's assigned action (for its slot) as a core clip (`read_action`)."""
    action = compat.assigned_action(obj)
    if action is None:
        raise PcaBlendError(f"armature '{obj.name}' has no keyed animation to read")
    slot = compat.assigned_slot(obj)
    if compat.is_slotted() and slot is None:
        raise PcaBlendError(f"armature '{obj.name}' plays action '{action.name}' without a slot")
    read = read_action(obj, action, slot)
    return read.clip.with_motion(read.clip.motion, name=name or obj.name)


# (data path, array index, group name, values): one F-curve to key.
CurveValues = tuple[str, int, str, np.ndarray]


def _in_bone_space(rotations: list[np.ndarray], rests: np.ndarray) -> np.ndarray:
    """(F, G, 3, 3) M0⁻¹ · R · M0 of each joint g's rotations R (F, 3, 3) and its rest M0 (G, 3, 3).

    As a linear map of R's nine entries (row-major: vec(M0ᵀ R M0) = vec(R) (M0 ⊗ M0)), one
    (F, 9) @ (9, 9) product per joint instead of 2·F·G products of 3 x 3 matrices.
    """
    frames, count = rotations[0].shape[0], len(rotations)
    rests = np.asarray(rests, dtype=float)
    # Every joint's M0 ⊗ M0 at once: entry (3i + k, 3j + l) is M0[i, j] M0[k, l] (np.kron's values).
    maps = (rests[:, :, None, :, None] * rests[:, None, :, None, :]).reshape(count, 9, 9)
    result = np.empty((frames, count, 3, 3))
    for g in range(count):
        result[:, g] = (rotations[g].reshape(frames, 9) @ maps[g]).reshape(frames, 3, 3)
    return result


def _file_rotations(clip: Clip, joints: list[int], order: str) -> list[np.ndarray]:
    """The local rotations (F, 3, 3) of `joints` (of one rotation order) in the file's
    convention: those the clip carries (`Clip.known_rotations`, e.g. a blend's decoded
    rotations), the others from their Euler channels."""
    rotations = [clip.known_rotations(index) for index in joints]
    missing = [position for position, matrices in enumerate(rotations) if matrices is None]
    if missing:
        columns = np.array([clip.skeleton.joint_rotation_columns(joints[p]) for p in missing])  # (G, 3)
        computed = euler_to_matrix(clip.motion[:, columns], order)  # (F, G, 3, 3)
        for place, position in enumerate(missing):
            rotations[position] = computed[:, place]
    return rotations


def _joint_curves(obj: bpy.types.Object, clip: Clip, joints: Iterable[int], *,
                  start_near_zero: bool = False) -> list[CurveValues]:
    """Every F-curve that keys the clip on `joints`, each bone in its own rotation mode.

    R_pose = M0⁻¹ · R_file · M0; locations M0⁻¹ · (p - offset). Joints sharing a file order
    and a rotation mode are converted together, so the cost does not grow with the number of
    bones one numpy call at a time.
    """
    skeleton = clip.skeleton
    joints = list(joints)
    rests = rest_rotations(obj, Skeleton(tuple(skeleton.joints[i] for i in joints)))
    rest_of = dict(zip(joints, rests))
    groups: dict[tuple[str, str], list[int]] = {}
    for index in joints:
        joint = skeleton.joints[index]
        if joint.rotation_order:
            groups.setdefault((joint.rotation_order, obj.pose.bones[joint.name].rotation_mode), []).append(index)

    rotation_curves: dict[int, list[CurveValues]] = {}
    for (order, mode), indices in groups.items():
        file_rotations = _file_rotations(clip, indices, order)
        group_rests = np.array([rest_of[i] for i in indices])
        values = bone_values(mode, _in_bone_space(file_rotations, group_rests), start_near_zero=start_near_zero)
        prop = rotation_property(mode)[0]
        for position, index in enumerate(indices):
            name = skeleton.joints[index].name
            rotation_curves[index] = [(pose_path(name, prop), axis, name, values[:, position, axis])
                                      for axis in range(values.shape[-1])]

    curves: list[CurveValues] = []
    for index in joints:
        joint = skeleton.joints[index]
        curves.extend(rotation_curves.get(index, []))
        if joint.has_position:
            positions = np.zeros((clip.frame_count, 3))
            positions[:] = joint.offset  # a missing position channel keeps the rest offset
            for column, channel in zip(skeleton.channel_columns(index), joint.channels):
                if channel.endswith("position"):
                    positions[:, _AXIS_INDEX[channel[0]]] = clip.motion[:, column]
            locations = (positions - joint.offset) @ rest_of[index]  # M0⁻¹ · (p - offset), row-wise
            curves.extend((pose_path(joint.name, "location"), axis, joint.name, locations[:, axis])
                          for axis in range(3))
    return curves


def _write_curves(make: compat.FCurveMaker, curves: list[CurveValues], frames: np.ndarray) -> None:
    """Key every curve on `frames` (LINEAR), reusing one buffer from curve to curve."""
    co = np.empty(2 * frames.size, dtype=np.float32)
    co[0::2] = frames
    interpolation = np.full(frames.size, _LINEAR, dtype=np.int32)
    for data_path, index, group, values in curves:
        curve = make(data_path, index, group)
        points = curve.keyframe_points
        points.add(frames.size)
        co[1::2] = values
        points.foreach_set("co", co)
        points.foreach_set("interpolation", interpolation)
        curve.update()


def fill_imported_action(obj: bpy.types.Object, clip: Clip, frames: np.ndarray) -> None:
    """Key the clip on `frames` into the curves Blender's BVH importer made for the armature
    from a one-frame copy of the clip's file: the same curves, groups and order, LINEAR keys
    with the handles the importer leaves (it sets each key's ``co`` and never updates the
    curve), and the values the importer would key (``rest⁻¹ · R · rest``), computed in numpy
    and written with ``foreach_set`` instead of one ``co`` at a time from Python.
    """
    frames = np.asarray(frames, dtype=float)
    values = {(path, axis): curve_values
              for path, axis, _, curve_values in _joint_curves(obj, clip, range(len(clip.skeleton.joints)),
                                                               start_near_zero=True)}
    imported = compat.fcurves_of(obj)
    if {(curve.data_path, curve.array_index) for curve in imported} != values.keys():
        raise PcaBlendError(f"armature '{obj.name}': Blender's BVH importer keyed other channels than "
                            "the file's")
    co = np.empty(2 * frames.size, dtype=np.float32)
    co[0::2] = frames
    interpolation = np.full(frames.size, _LINEAR, dtype=np.int32)
    for curve in imported:
        points = curve.keyframe_points
        points.add(frames.size - len(points))
        co[1::2] = values[(curve.data_path, curve.array_index)]
        points.foreach_set("co", co)
        points.foreach_set("interpolation", interpolation)


def _rewrite_curves(action: bpy.types.Action, slot, curves: list[CurveValues], frames: np.ndarray) -> bool:
    """Overwrite the keys of the action's curves for the slot with `curves` where the action
    has exactly those curves, each with one key per frame (a re-bake of the same layout and
    length: Live); False, and nothing changed, otherwise."""
    existing = {(curve.data_path, curve.array_index): curve for curve in compat.action_fcurves(action, slot)}
    if existing.keys() != {(path, index) for path, index, _, _ in curves}:
        return False
    if any(len(curve.keyframe_points) != frames.size for curve in existing.values()):
        return False
    co = np.empty(2 * frames.size, dtype=np.float32)
    co[0::2] = frames
    for data_path, index, _, values in curves:
        curve = existing[(data_path, index)]
        co[1::2] = values
        points = curve.keyframe_points
        points.foreach_set("co", co)
        if points and points[0].interpolation != 'LINEAR':  # a user's Bezier keys: handles follow
            curve.update()  # (LINEAR keys, as baked, play no handles: a third of the time saved)
    action.update_tag()  # what plays the action is evaluated again
    return True


def _joints_to_key(clip: Clip, bones: Iterable[str] | None) -> list[int]:
    names = None if bones is None else set(bones)
    return [i for i, joint in enumerate(clip.skeleton.joints) if names is None or joint.name in names]


def write_action(obj: bpy.types.Object, clip: Clip, action: bpy.types.Action, slot=None, *,
                 frames: np.ndarray | None = None, first_frame: float = 1.0, bones: Iterable[str] | None = None,
                 scene: bpy.types.Scene | None = None, in_place: bool = False):
    """Key the clip into `action` for the armature, each bone in its own rotation mode; returns
    the slot written (None on 4.2).

    The slot defaults to the action's slot for the armature, made if it has none
    (`compat.ensure_slot`); the armature's assigned action, slot and rotation modes are left
    as they are. Keys go on `frames`, by default one per clip frame from `first_frame` at the
    clip's frame time on this armature's timeline (`rigs.seconds_per_frame`). `bones` limits
    the keyed bones (default: every joint of the clip); curves the action already has on the
    keyed properties are replaced. With `in_place`, an action with exactly the curves the clip
    keys, each as long as `frames`, has its key values overwritten (no curve is made, its
    interpolation and groups kept); any other is emptied for the slot and keyed anew.
    """
    scene = scene or bpy.context.scene
    if frames is None:
        frames = first_frame + np.arange(clip.frame_count) * (clip.frame_time / seconds_per_frame(obj, scene))
    frames = np.asarray(frames, dtype=float)
    if frames.shape != (clip.frame_count,):
        raise PcaBlendError(f"{frames.size} key frames given for a clip of {clip.frame_count} frames")
    curves = _joint_curves(obj, clip, _joints_to_key(clip, bones))  # all the maths before any key changes
    slot = compat.ensure_slot(obj, action) if slot is None else slot
    if in_place:
        if _rewrite_curves(action, slot, curves, frames):
            return slot
        compat.remove_fcurves(action, slot)  # every curve, so joints keyed before and not now go too
    compat.remove_fcurves(action, slot, {path for path, _, _, _ in curves})
    _write_curves(compat.curve_maker(action, slot), curves, frames)
    return slot


def write_clip(obj: bpy.types.Object, clip: Clip, action_name: str, first_frame: float = 1, *,
               in_place: bool = False, frame_seconds: float | None = None) -> bpy.types.Action:
    """Bake the clip into a new action assigned to the armature (LINEAR keys), and store its
    layout on the armature.

    Keys go on every frame from `first_frame`, or, with `frame_seconds` (what one frame of the
    armature's timeline lasts, e.g. the scene's), every ``clip.frame_time / frame_seconds``
    frames, so that the action plays at the clip's rate there. With `in_place`, the armature's
    own action is keyed again (and renamed), so re-baking piles up no actions: its keys
    overwritten where it has the same curves and key count, else emptied and keyed anew.
    Each bone is keyed in its own rotation mode.
    """
    step = 1.0 if frame_seconds is None else clip.frame_time / frame_seconds
    frames = first_frame + np.arange(clip.frame_count, dtype=float) * step
    curves = _joint_curves(obj, clip, range(len(clip.skeleton.joints)))  # all the maths first
    action = compat.assigned_action(obj) if in_place else None
    if action is None:
        action = compat.assign_new_action(obj, action_name)
        _write_curves(compat.fcurve_maker(obj), curves, frames)
    else:
        if not _rewrite_curves(action, compat.assigned_slot(obj), curves, frames):
            compat.clear_fcurves(obj)
            _write_curves(compat.fcurve_maker(obj), curves, frames)
        action.name = action_name
    store_skeleton(obj, clip, frame_seconds)
    return action
