"""Armatures and actions made in the test's own Blender, keyed through Blender's own API.

A rig is a small biped (hips, spine, neck, head, two arms, two legs) whose rest pose, bone
rolls, name prefix and rotation modes vary. A motion is given in the BVH file convention
(per joint a local rotation R_file and, on the hips, a position in file axes, Y up) and keyed
onto a rig with mathutils and ``keyframe_insert``, independently of pca_blend's own maths:
R_pose = M⁻¹ · G · R_file · G⁻¹ · M (M the bone's rest matrix, G the importer's axis change).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pca_blend.core.rotations import so3

# name, parent, head, tail (Blender axes: Z up, the character facing -Y)
_BIPED = (
    ("Hips", None, (0.0, 0.0, 1.0), (0.0, 0.0, 1.1)),
    ("Spine", "Hips", (0.0, 0.0, 1.1), (0.0, 0.02, 1.35)),
    ("Neck", "Spine", (0.0, 0.02, 1.35), (0.0, 0.0, 1.5)),
    ("Head", "Neck", (0.0, 0.0, 1.5), (0.0, -0.05, 1.7)),
    ("LeftArm", "Spine", (0.15, 0.0, 1.32), (0.42, 0.0, 1.32)),
    ("LeftForeArm", "LeftArm", (0.42, 0.0, 1.32), (0.66, -0.02, 1.32)),
    ("RightArm", "Spine", (-0.15, 0.0, 1.32), (-0.42, 0.0, 1.32)),
    ("RightForeArm", "RightArm", (-0.42, 0.0, 1.32), (-0.66, -0.02, 1.32)),
    ("LeftUpLeg", "Hips", (0.1, 0.0, 0.95), (0.1, 0.01, 0.52)),
    ("LeftLeg", "LeftUpLeg", (0.1, 0.01, 0.52), (0.1, 0.04, 0.08)),
    ("LeftFoot", "LeftLeg", (0.1, 0.04, 0.08), (0.1, -0.12, 0.0)),
    ("RightUpLeg", "Hips", (-0.1, 0.0, 0.95), (-0.1, 0.01, 0.52)),
    ("RightLeg", "RightUpLeg", (-0.1, 0.01, 0.52), (-0.1, 0.04, 0.08)),
    ("RightFoot", "RightLeg", (-0.1, 0.04, 0.08), (-0.1, -0.12, 0.0)),
)
BONE_NAMES = tuple(name for name, _, _, _ in _BIPED)
ROOT = "Hips"

ROTATION_TOLERANCE_DEG = 0.05
POSITION_TOLERANCE = 1e-5  # armature units; the rigs are about 1.7 tall
FRAMES = 24  # of a rig's actions, unless a test says otherwise

# Every rotation mode on one rig, a bone each.
MIXED = {"Hips": "ZXY", "Spine": "QUATERNION", "Neck": "AXIS_ANGLE", "Head": "YZX", "LeftArm": "XZY",
         "LeftForeArm": "ZYX", "RightArm": "YXZ", "RightForeArm": "QUATERNION", "LeftUpLeg": "AXIS_ANGLE",
         "LeftLeg": "XYZ", "LeftFoot": "YXZ"}


def _a_pose(name: str, head: np.ndarray, tail: np.ndarray, shoulder: np.ndarray | None) -> tuple:
    """Arms turned 40 degrees down about the shoulder (the other rest pose)."""
    if shoulder is None:
        return head, tail
    side = 1.0 if "Left" in name else -1.0
    turn = so3.exp(np.array([0.0, side * np.radians(40.0), 0.0]))
    return shoulder + turn @ (head - shoulder), shoulder + turn @ (tail - shoulder)


@dataclass(frozen=True)
class RigSpec:
    """How one generated rig differs from the plain biped."""

    name: str = "Rig"
    prefix: str = ""  # e.g. "mixamorig:" or "DEF-"
    modes: dict | str = "QUATERNION"  # one rotation mode for every bone, or per bone name
    roll_seed: int | None = None  # random bone rolls; None: Blender's roll 0
    a_pose: bool = False  # arms down (another rest pose)

    def mode(self, bone: str) -> str:
        return self.modes if isinstance(self.modes, str) else self.modes.get(bone, "XYZ")


def make_rig(bpy, spec: RigSpec):
    """A new armature object in the scene, made in edit mode as a user would."""
    armature = bpy.data.armatures.new(spec.name)
    obj = bpy.data.objects.new(spec.name, armature)
    bpy.context.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode='EDIT')
    rng = np.random.default_rng(spec.roll_seed)
    left_shoulder, right_shoulder = np.array(_BIPED[4][2]), np.array(_BIPED[6][2])
    for name, parent, head, tail in _BIPED:
        head, tail = np.array(head), np.array(tail)
        if spec.a_pose and "Arm" in name:
            head, tail = _a_pose(name, head, tail, left_shoulder if "Left" in name else right_shoulder)
        bone = armature.edit_bones.new(spec.prefix + name)
        bone.head, bone.tail = head, tail
        bone.roll = float(rng.uniform(-np.pi, np.pi)) if spec.roll_seed is not None else 0.0
        if parent is not None:
            bone.parent = armature.edit_bones[spec.prefix + parent]
    bpy.ops.object.mode_set(mode='OBJECT')
    for name in BONE_NAMES:
        obj.pose.bones[spec.prefix + name].rotation_mode = spec.mode(name)
    return obj


@dataclass(frozen=True)
class Motion:
    """A motion in the file convention: per frame and joint a local rotation, and the root's
    position (file axes, armature units)."""

    rotations: dict  # bone name (no prefix) -> (F, 3, 3)
    root_positions: np.ndarray  # (F, 3)

    @property
    def frame_count(self) -> int:
        return len(self.root_positions)


def make_motion(frame_count: int, seed: int, bones=BONE_NAMES, amplitude: float = 1.2) -> Motion:
    """Smooth, sizeable rotations of every bone in `bones` (up to `amplitude` rad about
    random axes) and a root that walks forward and bobs."""
    rng = np.random.default_rng(seed)
    phase = np.linspace(0.0, 2.0 * np.pi, frame_count)[:, None]
    rotations = {}
    for name in bones:
        vectors = rng.uniform(-amplitude, amplitude, 3) * np.sin(phase * rng.uniform(0.5, 2.0, 3)
                                                                + rng.uniform(0, 6, 3))
        rotations[name] = so3.exp(vectors)
    positions = np.stack([0.05 * np.sin(phase[:, 0]), 1.0 + 0.04 * np.cos(2 * phase[:, 0]),
                          np.linspace(0.0, 1.5, frame_count)], axis=1)
    return Motion(rotations, positions)


def key_motion(bpy, obj, spec: RigSpec, motion: Motion, action_name: str, frames) -> object:
    """Key the motion on `frames` into a new action assigned to the rig, with
    ``keyframe_insert``; every bone in `motion.rotations` in its own rotation mode (continuous),
    the root's location too. Returns the action."""
    from mathutils import Matrix, Vector
    from bpy_extras.io_utils import axis_conversion

    axes = axis_conversion(from_forward='-Z', from_up='Y').to_3x3()
    anim = obj.animation_data or obj.animation_data_create()
    action = bpy.data.actions.new(action_name)
    anim.action = action
    if hasattr(anim, "action_slot") and anim.action_slot is None:
        anim.action_slot = action.slots.new(id_type='OBJECT', name=obj.name)
    root_bone = obj.data.bones[spec.prefix + ROOT]
    root_rest = root_bone.matrix_local.to_3x3()
    root_head = Vector(root_bone.head_local)
    previous = {}
    for frame_index, frame in enumerate(frames):
        for name, rotations in motion.rotations.items():
            bone = obj.data.bones[spec.prefix + name]
            pose_bone = obj.pose.bones[bone.name]
            rest = bone.matrix_local.to_3x3()
            pose = rest.inverted() @ axes @ Matrix(rotations[frame_index].tolist()) @ axes.inverted() @ rest
            mode = pose_bone.rotation_mode
            if mode == 'QUATERNION':
                value = pose.to_quaternion()
                if name in previous:
                    value.make_compatible(previous[name])
                pose_bone.rotation_quaternion = value
                prop = "rotation_quaternion"
            elif mode == 'AXIS_ANGLE':
                value = pose.to_quaternion()
                if name in previous:
                    value.make_compatible(previous[name])
                axis, angle = value.to_axis_angle()
                pose_bone.rotation_axis_angle = (angle, *axis)
                prop = "rotation_axis_angle"
            else:
                value = pose.to_euler(mode, previous[name]) if name in previous else pose.to_euler(mode)
                pose_bone.rotation_euler = value
                prop = "rotation_euler"
            previous[name] = value
            pose_bone.keyframe_insert(prop, frame=float(frame), group=bone.name)
        # location = M⁻¹ · (head_posed - head_rest), in Blender's axes
        pose_bone = obj.pose.bones[root_bone.name]
        pose_bone.location = root_rest.inverted() @ (axes @ Vector(motion.root_positions[frame_index]) - root_head)
        pose_bone.keyframe_insert("location", frame=float(frame), group=root_bone.name)
    return action


def posed_heads(bpy, obj, frames) -> np.ndarray:
    """(F, bones, 3) Blender's own evaluated bone heads (armature space, Blender axes) at
    `frames` (fractional frames through the scene's subframe), bones in BONE-order of the rig."""
    scene = bpy.context.scene
    heads = np.empty((len(frames), len(obj.pose.bones), 3))
    for index, frame in enumerate(frames):
        whole = int(np.floor(frame))
        scene.frame_set(whole, subframe=float(frame - whole))
        heads[index] = [tuple(pose_bone.head) for pose_bone in obj.pose.bones]
    return heads
