"""Generated skeletons in the naming schemes of common rigs, and ways to turn them.

Every rig is built Y up, facing +Z (left is +X), in centimetres with human (or dog-like)
proportions; ``z_up`` turns one as Blender's BVH exporter writes it (Z up, facing -Y, every
joint with 6 channels). Each rig knows the feet find_feet must give: (side, hip, knee,
ankle, toe) joint names, pair by pair from the back, each pair (left, right).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from pca_blend.core.motion.clip import Clip, Joint, Skeleton
from pca_blend.core.motion.rest import rest_positions
from pca_blend.core.rotations.euler import euler_to_matrix, matrix_to_euler

POSITIONS = ("Xposition", "Yposition", "Zposition")
ROTATIONS = ("Zrotation", "Xrotation", "Yrotation")
# Y up, facing +Z  ->  Z up, facing -Y: a quarter turn about +X.
TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

# Legs (left side; the right mirrors X). The socket is where the thigh starts, from the pelvis.
SOCKET = np.array([9.0, -6.0, 1.0])
THIGH = np.array([1.0, -43.0, 1.0])
SHIN = np.array([0.0, -42.0, -2.0])
ANKLE_TO_BALL = np.array([0.0, -6.0, 13.0])
BALL_TO_TIP = np.array([0.0, -2.0, 6.0])
HIP_HEIGHT = -(SOCKET + THIGH + SHIN + ANKLE_TO_BALL + BALL_TO_TIP)[1]  # pelvis above the toe tips: 99
# Upper body.
SPINE = np.array([0.0, 11.0, -1.0])  # three of these from the pelvis to the chest
NECK = np.array([0.0, 14.0, 1.0])
HEAD = np.array([0.0, 10.0, 2.0])
HEAD_TOP = np.array([0.0, 18.0, 0.0])
CLAVICLE = np.array([3.0, 10.0, 0.0])  # from the chest
SHOULDER = np.array([14.0, 0.0, 0.0])  # from the clavicle to the upper arm's joint
UPPER_ARM, FOREARM, HAND = 28.0, 25.0, 18.0
ARM_DIRECTIONS = {  # the left arm's direction per rest pose
    "T": np.array([1.0, 0.0, 0.0]),
    "A": np.array([np.sqrt(0.5), -np.sqrt(0.5), 0.0]),
    "down": np.array([0.15, -1.0, 0.0]) / np.linalg.norm([0.15, -1.0, 0.0]),
}


@dataclass(frozen=True)
class Rig:
    """A generated skeleton and the feet find_feet must find on it."""

    name: str
    skeleton: Skeleton
    feet: tuple[tuple[str, str, str, str, str | None], ...]  # (side, hip, knee, ankle, toe) names


class _Builder:
    def __init__(self) -> None:
        self.joints: list[Joint] = []

    def add(self, name: str, parent: str | None, offset, end=None) -> str:
        parent_index = -1 if parent is None else [j.name for j in self.joints].index(parent)
        channels = POSITIONS + ROTATIONS if parent is None else ROTATIONS
        site = None if end is None else np.array(end, dtype=float)
        self.joints.append(Joint(name, parent_index, np.array(offset, dtype=float), channels, site))
        return name

    def chain(self, parent: str, links) -> str:
        """Joints one below the other: (name, offset) pairs, the last may carry an End Site."""
        for link in links:
            parent = self.add(link[0], parent, link[1], link[2] if len(link) > 2 else None)
        return parent

    def skeleton(self) -> Skeleton:
        # Depth-first order as a file lists it (children in the order they were added).
        order: list[int] = []

        def visit(index: int) -> None:
            order.append(index)
            for child, joint in enumerate(self.joints):
                if joint.parent == index:
                    visit(child)

        for index, joint in enumerate(self.joints):
            if joint.parent < 0:
                visit(index)
        new_index = {old: new for new, old in enumerate(order)}
        return Skeleton(tuple(
            replace(self.joints[old], parent=-1 if self.joints[old].parent < 0 else new_index[self.joints[old].parent])
            for old in order
        ))


def _mirror(vector, sign: float) -> np.ndarray:
    return np.array([sign * vector[0], vector[1], vector[2]], dtype=float)


def _arm(b: _Builder, parent: str, names: list[str], sign: float, pose: str) -> None:
    """Clavicle, upper arm, forearm, hand (with an End Site) from the chest."""
    direction = _mirror(ARM_DIRECTIONS[pose], sign)
    b.chain(parent, [
        (names[0], _mirror(CLAVICLE, sign)),
        (names[1], _mirror(SHOULDER, sign)),
        (names[2], UPPER_ARM * direction),
        (names[3], FOREARM * direction, HAND * direction),
    ])


SIDE_SIGNS = (("left", 1.0), ("right", -1.0))


def _human(name: str, build, pose: str) -> Rig:
    b = _Builder()
    feet = build(b, pose)
    return Rig(name, b.skeleton(), tuple(feet))


def cmu_3dsmax(pose: str = "T") -> Rig:
    """CMU's 3dsMax-friendly release (131): a zero-length LHipJoint above the hip."""
    def build(b: _Builder, pose: str):
        b.add("Hips", None, (0, 0, 0))
        chest = b.chain("Hips", [("lowerback", (0, 0, 0)), ("Spine", SPINE), ("Spine1", SPINE), ("Chest", SPINE)])
        b.chain(chest, [("Neck", NECK), ("Head", HEAD, HEAD_TOP)])
        feet = []
        for (side, sign), prefix, short in zip(SIDE_SIGNS, ("Left", "Right"), "LR"):
            b.chain("Hips", [(f"{short}HipJoint", (0, 0, 0)), (f"{prefix}Hip", _mirror(SOCKET, sign)),
                             (f"{prefix}Knee", _mirror(THIGH, sign)), (f"{prefix}Ankle", _mirror(SHIN, sign)),
                             (f"{prefix}Toe", ANKLE_TO_BALL, BALL_TO_TIP)])
            _arm(b, chest, [f"{prefix}Collar", f"{prefix}Shoulder", f"{prefix}Elbow", f"{prefix}Wrist"], sign, pose)
            feet.append((side, f"{prefix}Hip", f"{prefix}Knee", f"{prefix}Ankle", f"{prefix}Toe"))
        return feet
    return _human("cmu_3dsmax", build, pose)


def cmu_asf(pose: str = "T") -> Rig:
    """CMU's ASF names (137/142), with the zero-length lhipjoint other conversions keep."""
    def build(b: _Builder, pose: str):
        b.add("root", None, (0, 0, 0))
        thorax = b.chain("root", [("lowerback", (0, 0, 0)), ("upperback", SPINE), ("thorax", 2 * SPINE)])
        b.chain(thorax, [("lowerneck", (0, 0, 0)), ("upperneck", NECK), ("head", HEAD, HEAD_TOP)])
        feet = []
        for side, sign in SIDE_SIGNS:
            s = side[0]
            b.chain("root", [(f"{s}hipjoint", (0, 0, 0)), (f"{s}femur", _mirror(SOCKET, sign)),
                             (f"{s}tibia", _mirror(THIGH, sign)), (f"{s}foot", _mirror(SHIN, sign)),
                             (f"{s}toes", ANKLE_TO_BALL, BALL_TO_TIP)])
            _arm(b, thorax, [f"{s}clavicle", f"{s}humerus", f"{s}radius", f"{s}wrist"], sign, pose)
            feet.append((side, f"{s}femur", f"{s}tibia", f"{s}foot", f"{s}toes"))
        return feet
    return _human("cmu_asf", build, pose)


def mixamo(pose: str = "T") -> Rig:
    """Mixamo: a namespace, and a LeftToe_End joint below the toe."""
    def build(b: _Builder, pose: str):
        m = "mixamorig:"
        b.add(f"{m}Hips", None, (0, 0, 0))
        chest = b.chain(f"{m}Hips", [(f"{m}Spine", SPINE), (f"{m}Spine1", SPINE), (f"{m}Spine2", SPINE)])
        b.chain(chest, [(f"{m}Neck", NECK), (f"{m}Head", HEAD), (f"{m}HeadTop_End", HEAD_TOP, (0, 2, 0))])
        feet = []
        for side, sign in SIDE_SIGNS:
            s = f"{m}{side.title()}"
            b.chain(f"{m}Hips", [(f"{s}UpLeg", _mirror(SOCKET, sign)), (f"{s}Leg", _mirror(THIGH, sign)),
                                 (f"{s}Foot", _mirror(SHIN, sign)), (f"{s}ToeBase", ANKLE_TO_BALL),
                                 (f"{s}Toe_End", BALL_TO_TIP, (0, 0, 2))])
            _arm(b, chest, [f"{s}Shoulder", f"{s}Arm", f"{s}ForeArm", f"{s}Hand"], sign, pose)
            feet.append((side, f"{s}UpLeg", f"{s}Leg", f"{s}Foot", f"{s}ToeBase"))
        return feet
    return _human("mixamo", build, pose)


def character_creator(pose: str = "T") -> Rig:
    """Character Creator: a root at the ground, and twist and share bones on thigh and calf
    (one calf twist reaching down near the ankle)."""
    def build(b: _Builder, pose: str):
        c = "CC_Base_"
        b.add(f"{c}BoneRoot", None, (0, 0, 0))
        b.add(f"{c}Hip", f"{c}BoneRoot", (0, HIP_HEIGHT, 0))
        b.add(f"{c}Pelvis", f"{c}Hip", (0, 0, 0))
        chest = b.chain(f"{c}Hip", [(f"{c}Waist", SPINE), (f"{c}Spine01", SPINE), (f"{c}Spine02", SPINE)])
        b.chain(chest, [(f"{c}NeckTwist01", NECK), (f"{c}Head", HEAD, HEAD_TOP)])
        feet = []
        for side, sign in SIDE_SIGNS:
            s = f"{c}{side[0].upper()}_"
            thigh, shin = _mirror(THIGH, sign), _mirror(SHIN, sign)
            b.add(f"{s}Thigh", f"{c}Pelvis", _mirror(SOCKET, sign))
            b.add(f"{s}ThighTwist01", f"{s}Thigh", (0, 0, 0), 0.45 * thigh)
            b.add(f"{s}ThighTwist02", f"{s}Thigh", 0.5 * thigh, 0.3 * thigh)
            b.add(f"{s}Calf", f"{s}Thigh", thigh)
            b.add(f"{s}CalfTwist01", f"{s}Calf", (0, 0, 0), 0.45 * shin)
            b.add(f"{s}CalfTwist02", f"{s}Calf", 0.5 * shin, 0.4 * shin)  # ends 4 cm above the ankle
            b.add(f"{s}KneeShareBone", f"{s}Calf", (0, 0, 0), 0.1 * shin)
            b.chain(f"{s}Calf", [(f"{s}Foot", shin), (f"{s}ToeBase", ANKLE_TO_BALL, BALL_TO_TIP)])
            _arm(b, chest, [f"{s}Clavicle", f"{s}Upperarm", f"{s}Forearm", f"{s}Hand"], sign, pose)
            b.add(f"{s}UpperarmTwist01", f"{s}Upperarm", (0, 0, 0), 0.4 * UPPER_ARM * _mirror(ARM_DIRECTIONS[pose], sign))
            feet.append((side, f"{s}Thigh", f"{s}Calf", f"{s}Foot", f"{s}ToeBase"))
        return feet
    return _human("character_creator", build, pose)


def unreal(pose: str = "T") -> Rig:
    """Unreal's mannequin: a root at the ground, twist bones on thigh and calf."""
    def build(b: _Builder, pose: str):
        b.add("root", None, (0, 0, 0))
        b.add("pelvis", "root", (0, HIP_HEIGHT, 0))
        chest = b.chain("pelvis", [("spine_01", SPINE), ("spine_02", SPINE), ("spine_03", SPINE)])
        b.chain(chest, [("neck_01", NECK), ("head", HEAD, HEAD_TOP)])
        feet = []
        for side, sign in SIDE_SIGNS:
            s = side[0]
            thigh, shin = _mirror(THIGH, sign), _mirror(SHIN, sign)
            b.add(f"thigh_{s}", "pelvis", _mirror(SOCKET, sign))
            b.add(f"thigh_twist_01_{s}", f"thigh_{s}", 0.5 * thigh, 0.25 * thigh)
            b.add(f"calf_{s}", f"thigh_{s}", thigh)
            b.add(f"calf_twist_01_{s}", f"calf_{s}", 0.75 * shin, 0.15 * shin)  # ends 4 cm above the ankle
            b.add(f"calf_twist_02_{s}", f"calf_{s}", 0.5 * shin, 0.1 * shin)
            b.chain(f"calf_{s}", [(f"foot_{s}", shin), (f"ball_{s}", ANKLE_TO_BALL, BALL_TO_TIP)])
            _arm(b, chest, [f"clavicle_{s}", f"upperarm_{s}", f"lowerarm_{s}", f"hand_{s}"], sign, pose)
            feet.append((side, f"thigh_{s}", f"calf_{s}", f"foot_{s}", f"ball_{s}"))
        return feet
    return _human("unreal", build, pose)


def rigify(pose: str = "T") -> Rig:
    """Rigify's deform bones: thigh, shin, upper arm and forearm split in two numbered
    segments, a DEF-pelvis.L beside the thighs."""
    def build(b: _Builder, pose: str):
        b.add("DEF-spine", None, (0, 0, 0))
        chest = b.chain("DEF-spine", [("DEF-spine.001", SPINE), ("DEF-spine.002", SPINE), ("DEF-spine.003", SPINE)])
        b.chain(chest, [("DEF-spine.004", NECK), ("DEF-spine.005", HEAD), ("DEF-spine.006", 0.5 * HEAD_TOP, 0.5 * HEAD_TOP)])
        feet = []
        for side, sign in SIDE_SIGNS:
            s = side[0].upper()
            thigh, shin = _mirror(THIGH, sign), _mirror(SHIN, sign)
            b.add(f"DEF-pelvis.{s}", "DEF-spine", (0, 0, 0), _mirror((10.0, 8.0, 3.0), sign))
            b.chain("DEF-spine", [
                (f"DEF-thigh.{s}", _mirror(SOCKET, sign)), (f"DEF-thigh.{s}.001", 0.5 * thigh),
                (f"DEF-shin.{s}", 0.5 * thigh), (f"DEF-shin.{s}.001", 0.5 * shin),
                (f"DEF-foot.{s}", 0.5 * shin), (f"DEF-toe.{s}", ANKLE_TO_BALL, BALL_TO_TIP),
            ])
            direction = _mirror(ARM_DIRECTIONS[pose], sign)
            b.chain(chest, [
                (f"DEF-shoulder.{s}", _mirror(CLAVICLE, sign)), (f"DEF-upper_arm.{s}", _mirror(SHOULDER, sign)),
                (f"DEF-upper_arm.{s}.001", 0.5 * UPPER_ARM * direction), (f"DEF-forearm.{s}", 0.5 * UPPER_ARM * direction),
                (f"DEF-forearm.{s}.001", 0.5 * FOREARM * direction),
                (f"DEF-hand.{s}", 0.5 * FOREARM * direction, HAND * direction),
            ])
            feet.append((side, f"DEF-thigh.{s}", f"DEF-shin.{s}", f"DEF-foot.{s}", f"DEF-toe.{s}"))
        return feet
    return _human("rigify", build, pose)


def blender_suffixes(pose: str = "T") -> Rig:
    """Blender's own convention: .L and .R suffixes."""
    def build(b: _Builder, pose: str):
        b.add("Hips", None, (0, 0, 0))
        chest = b.chain("Hips", [("Spine", SPINE), ("Spine.001", SPINE), ("Chest", SPINE)])
        b.chain(chest, [("Neck", NECK), ("Head", HEAD, HEAD_TOP)])
        feet = []
        for side, sign in SIDE_SIGNS:
            s = side[0].upper()
            b.chain("Hips", [(f"Thigh.{s}", _mirror(SOCKET, sign)), (f"Shin.{s}", _mirror(THIGH, sign)),
                             (f"Foot.{s}", _mirror(SHIN, sign)), (f"Toe.{s}", ANKLE_TO_BALL, BALL_TO_TIP)])
            _arm(b, chest, [f"Shoulder.{s}", f"UpperArm.{s}", f"ForeArm.{s}", f"Hand.{s}"], sign, pose)
            feet.append((side, f"Thigh.{s}", f"Shin.{s}", f"Foot.{s}", f"Toe.{s}"))
        return feet
    return _human("blender_suffixes", build, pose)


def biped_3dsmax(pose: str = "T") -> Rig:
    """3ds Max Biped: spaces in names, thighs hanging from the spine, Nub joints at the ends."""
    def build(b: _Builder, pose: str):
        b.add("Bip01", None, (0, 0, 0))
        b.add("Bip01 Pelvis", "Bip01", (0, 0, 0))
        b.add("Bip01 Spine", "Bip01 Pelvis", (0, 8, 0))
        chest = b.chain("Bip01 Spine", [("Bip01 Spine1", SPINE), ("Bip01 Spine2", 2 * SPINE - (0, 8, 0))])
        neck = b.add("Bip01 Neck", chest, NECK)
        b.chain(neck, [("Bip01 Head", HEAD), ("Bip01 HeadNub", HEAD_TOP)])
        feet = []
        for side, sign in SIDE_SIGNS:
            s = f"Bip01 {side[0].upper()} "
            b.chain("Bip01 Spine", [(f"{s}Thigh", _mirror(SOCKET - (0, 8, 0), sign)), (f"{s}Calf", _mirror(THIGH, sign)),
                                    (f"{s}Foot", _mirror(SHIN, sign)), (f"{s}Toe0", ANKLE_TO_BALL),
                                    (f"{s}Toe0Nub", BALL_TO_TIP)])
            _arm(b, neck, [f"{s}Clavicle", f"{s}UpperArm", f"{s}Forearm", f"{s}Hand"], sign, pose)
            feet.append((side, f"{s}Thigh", f"{s}Calf", f"{s}Foot", f"{s}Toe0"))
        return feet
    return _human("biped_3dsmax", build, pose)


def bone_axis_rest(pose: str = "T") -> Rig:
    """A rig whose rest pose lays every bone along its own X axis (as the Bandai Namco
    motion dataset writes its files): spine and left limbs along +X, right limbs along -X,
    the legs beside the spine; a still joint_Root above Hips. Only the motion makes it stand."""
    del pose  # the rest pose is the same whatever the arms do
    b = _Builder()
    b.add("joint_Root", None, (0, 0, 0))
    b.add("Hips", "joint_Root", (0, HIP_HEIGHT, 0))
    b.joints[-1] = replace(b.joints[-1], channels=POSITIONS + ROTATIONS)
    chest = b.chain("Hips", [("Spine", (16, 0, 0)), ("Chest", (9, -0.4, 0))])
    b.chain(chest, [("Neck", (16, 0, 0)), ("Head", (6.5, 0, 0), (0, 0, 0))])
    feet = []
    for side, sign in SIDE_SIGNS:
        s = side[0].upper()
        b.chain(chest, [(f"Shoulder_{s}", (13, -0.2, sign * 5)), (f"UpperArm_{s}", (sign * 5.3, 0, 0)),
                        (f"LowerArm_{s}", (sign * 24, 0, 0)), (f"Hand_{s}", (sign * 22, 0, 0), (0, 0, 0))])
        b.chain("Hips", [(f"UpperLeg_{s}", (-2.2, -sign * 6.5, 0)), (f"LowerLeg_{s}", (sign * 39, 0, 0)),
                         (f"Foot_{s}", (sign * 41, 0, 0)), (f"Toes_{s}", (sign * 11.8, 0, 0), (0, 0, 0))])
        feet.append((side, f"UpperLeg_{s}", f"LowerLeg_{s}", f"Foot_{s}", f"Toes_{s}"))
    return Rig("bone_axis_rest", b.skeleton(), tuple(feet))


def unnamed(rig: Rig) -> Rig:
    """The rig with every joint renamed joint0, joint1, ...: nothing to learn from names."""
    names = {joint.name: f"joint{index}" for index, joint in enumerate(rig.skeleton.joints)}
    skeleton = Skeleton(tuple(replace(joint, name=names[joint.name]) for joint in rig.skeleton.joints))
    feet = tuple((side, *(None if n is None else names[n] for n in joints)) for side, *joints in rig.feet)
    return Rig(f"{rig.name}_unnamed", skeleton, feet)


HUMANS = (cmu_3dsmax, cmu_asf, mixamo, character_creator, unreal, rigify, blender_suffixes, biped_3dsmax)


def quadruped(pose: str = "T", front_raise: float = 0.0) -> Rig:
    """A dog-like four-legged rig: a long spine, a tail drooping low, a neck; digitigrade
    hind legs (thigh, stifle, hock, paw) and front legs from shoulder blades, their paws
    ``front_raise`` above the hind paws (``pose`` is there to match the bipeds' makers)."""
    b = _Builder()
    b.add("pelvis", None, (0, 0, 0))
    chest = b.chain("pelvis", [("spine1", (0, 2, 12)), ("spine2", (0, 1, 12)), ("spine3", (0, 0, 12)), ("chest", (0, 0, 10))])
    b.chain(chest, [("neck1", (0, 10, 8)), ("neck2", (0, 8, 6)), ("head", (0, 4, 8), (0, 0, 14))])
    # The tail ends 8 cm above the paws: as low as feet, but with no mirror image.
    b.chain("pelvis", [("tail1", (0, -2, -8)), ("tail2", (0, -10, -8)), ("tail3", (0, -12, -6)),
                       ("tail4", (0, -12, -4), (0, -6, -2))])
    feet = []
    for side, sign in SIDE_SIGNS:
        s = side[0].upper()
        b.chain("pelvis", [(f"thigh_{s}", (sign * 6, -4, -2)), (f"stifle_{s}", (0, -16, 6)),
                           (f"hock_{s}", (0, -16, -6)), (f"hind_paw_{s}", (0, -12, 1), (0, -2, 4))])
        feet.append((side, f"thigh_{s}", f"stifle_{s}", f"hock_{s}", f"hind_paw_{s}"))
    for side, sign in SIDE_SIGNS:
        s = side[0].upper()
        b.chain(chest, [(f"scapula_{s}", (sign * 5, -5 + front_raise, 0)), (f"humerus_{s}", (0, -12, 2)),
                        (f"elbow_{s}", (0, -15, -3)), (f"wrist_{s}", (0, -15, 1)),
                        (f"front_paw_{s}", (0, -5, 2), (0, -1, 3))])
        feet.append((side, f"humerus_{s}", f"elbow_{s}", f"wrist_{s}", f"front_paw_{s}"))
    return Rig("quadruped", b.skeleton(), tuple(feet))


def z_up_skeleton(skeleton: Skeleton, all_six: bool = True) -> Skeleton:
    """The skeleton turned Z up, facing -Y, as Blender's exporter writes it (with
    ``all_six``, every joint with position and rotation channels)."""
    joints = []
    for joint in skeleton.joints:
        channels = POSITIONS + tuple(c for c in joint.channels if c not in POSITIONS) if all_six else joint.channels
        site = None if joint.end_site is None else TO_Z_UP @ joint.end_site
        joints.append(replace(joint, offset=TO_Z_UP @ joint.offset, channels=channels, end_site=site))
    return Skeleton(tuple(joints))


def z_up(rig: Rig) -> Rig:
    return Rig(f"{rig.name}_z_up", z_up_skeleton(rig.skeleton), rig.feet)


def z_up_clip(clip: Clip) -> Clip:
    """The clip turned Z up, facing -Y: every position a quarter turn about +X, so its
    joints move exactly as before, turned. Position channels are turned with the OFFSET
    they replace; local rotations are conjugated (R -> T R T^-1)."""
    skeleton = clip.skeleton
    turned = z_up_skeleton(skeleton, all_six=False)
    motion = clip.motion.copy()
    for index, joint in enumerate(skeleton.joints):
        columns = skeleton.channel_columns(index)
        position = [c for c, channel in zip(columns, joint.channels) if channel in POSITIONS]
        if position:
            values = np.broadcast_to(np.asarray(joint.offset, dtype=float), (clip.frame_count, 3)).copy()
            for column, channel in zip(columns, joint.channels):
                if channel in POSITIONS:
                    values[:, POSITIONS.index(channel)] = clip.motion[:, column]
            values = values @ TO_Z_UP.T
            for column, channel in zip(columns, joint.channels):
                if channel in POSITIONS:
                    motion[:, column] = values[:, POSITIONS.index(channel)]
        rotation = skeleton.joint_rotation_columns(index)
        if len(rotation) == 3:
            matrices = TO_Z_UP @ euler_to_matrix(clip.motion[:, rotation], joint.rotation_order) @ TO_Z_UP.T
            motion[:, rotation] = matrix_to_euler(matrices, joint.rotation_order)
    return replace(clip, skeleton=turned, motion=motion)


def with_still_top(clip: Clip, name: str = "joint_Root") -> Clip:
    """The clip under a new top joint that stands still at the origin (6 channels, all 0),
    its old top joint (with all its motion) now the new one's child."""
    top = Joint(name, -1, np.zeros(3), POSITIONS + ROTATIONS)
    joints = (top,) + tuple(replace(j, parent=j.parent + 1) for j in clip.skeleton.joints)
    motion = np.concatenate([np.zeros((clip.frame_count, 6)), clip.motion], axis=1)
    return replace(clip, skeleton=Skeleton(joints), motion=motion)


def children_reversed(clip: Clip) -> Clip:
    """The same clip with every joint's children listed in the opposite order (as another
    file might list them): joint indices and channel columns change, the motion does not."""
    skeleton = clip.skeleton
    order: list[int] = []

    def visit(index: int) -> None:
        order.append(index)
        for child in reversed([i for i, j in enumerate(skeleton.joints) if j.parent == index]):
            visit(child)

    visit(0)
    new_index = {old: new for new, old in enumerate(order)}
    joints = tuple(replace(skeleton.joints[old], parent=-1 if skeleton.joints[old].parent < 0
                           else new_index[skeleton.joints[old].parent]) for old in order)
    columns = [c for old in order for c in skeleton.channel_columns(old)]
    return replace(clip, skeleton=Skeleton(joints), motion=clip.motion[:, columns])


def _two_bone(socket: np.ndarray, target: np.ndarray, first: np.ndarray, second: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(F,) X rotations (radians) of a hip and a knee putting the end of bones ``first``
    then ``second`` (rest offsets in the YZ plane) at ``target`` (F, 3) from ``socket``
    (F, 3), the knee bent to the side it bends at rest."""
    def angle(vectors):
        return np.arctan2(vectors[..., 2], vectors[..., 1])  # X rotation takes +Y towards +Z

    reach = target - socket
    distance = np.linalg.norm(reach[:, 1:], axis=1)
    a, b = np.linalg.norm(first[1:]), np.linalg.norm(second[1:])
    inner = np.arccos(np.clip((a * a + distance * distance - b * b) / (2 * a * distance), -1.0, 1.0))
    # The rest knee lies on this side of the line from socket to foot.
    rest_side = np.sign(first[1] * (first + second)[2] - first[2] * (first + second)[1])
    first_direction = angle(reach) - rest_side * inner
    hip = first_direction - angle(first)
    knee_position = socket[:, 1:] + a * np.stack([np.cos(first_direction), np.sin(first_direction)], axis=1)
    second_direction = np.arctan2(target[:, 2] - knee_position[:, 1], target[:, 1] - knee_position[:, 0])
    knee = second_direction - angle(second) - hip
    return hip, knee


@dataclass(frozen=True)
class QuadrupedWalk:
    clip: Clip
    stance: np.ndarray  # (F, 4) planned contacts, in the quadruped rig's feet order


def quadruped_walk(frame_rate: float = 60.0, cycles: int = 4, front_raise: float = 0.0) -> QuadrupedWalk:
    """The quadruped walking along +Z at 50 cm/s, 0.8 s a cycle, each paw standing for 60%
    of it (lateral sequence: hind left, front left, hind right, front right a quarter cycle
    apart). Standing paws stay exactly still at their rest heights; a swinging paw lifts 6 cm."""
    rig = quadruped(front_raise=front_raise)
    skeleton = rig.skeleton
    period, stance_share, speed, lift, drop = 0.8, 0.6, 50.0, 6.0, 5.0
    stride = speed * period
    frame_count = int(round(cycles * period * frame_rate))
    time = np.arange(frame_count) / frame_rate
    motion = np.zeros((frame_count, skeleton.channel_count))
    names = skeleton.joint_names

    def column(joint: str, channel: str) -> int:
        index = names.index(joint)
        return skeleton.channel_columns(index)[skeleton.joints[index].channels.index(channel)]

    root = np.stack([np.zeros(frame_count), np.full(frame_count, -drop), speed * time], axis=1)
    for axis, channel in enumerate(POSITIONS):
        motion[:, column("pelvis", channel)] = root[:, axis]
    rest = rest_positions(skeleton)
    offsets = {"hind": 0.0, "front": 0.25}
    stance = np.zeros((frame_count, 4), dtype=bool)
    for k, (side, hip, knee, ankle, toe) in enumerate(rig.feet):
        pair = "hind" if k < 2 else "front"
        phase = np.mod(time / period - offsets[pair] - (0.5 if side == "right" else 0.0), 1.0)
        standing = phase < stance_share
        stance[:, k] = standing
        swing = np.clip((phase - stance_share) / (1.0 - stance_share), 0.0, 1.0)
        # The paw relative to its rest place under the body: back through the stance, forward in the swing.
        along = np.where(standing, stride * (0.5 * stance_share - phase),
                         stride * stance_share * (-0.5 + 3 * swing ** 2 - 2 * swing ** 3))
        paw = rest[names.index(toe)] + np.stack([np.zeros(frame_count), np.where(standing, 0.0, lift * np.sin(np.pi * swing)), along], axis=1)
        paw = paw + root * [1.0, 0.0, 1.0]  # the body travels and sinks, the paws stay on their ground
        ankle_target = paw - skeleton.joints[names.index(toe)].offset
        socket = rest[names.index(hip)] + root
        first = skeleton.joints[names.index(knee)].offset
        second = skeleton.joints[names.index(ankle)].offset
        hip_angle, knee_angle = _two_bone(socket, ankle_target, first, second)
        motion[:, column(hip, "Xrotation")] = hip_angle
        motion[:, column(knee, "Xrotation")] = knee_angle
        motion[:, column(ankle, "Xrotation")] = -(hip_angle + knee_angle)  # the paw keeps its rest turn
    return QuadrupedWalk(Clip("quadruped_walk", skeleton, 1.0 / frame_rate, motion), stance)


def _quaternion_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def gltf_skeleton(path) -> Skeleton:
    """The joints of a binary glTF file's first skin in their rest pose (the nodes'
    translation, rotation and scale), glTF axes: Y up, facing +Z. Leaf joints carry no End
    Site (glTF joints have no tails)."""
    import json
    import struct

    data = open(path, "rb").read()
    length, kind = struct.unpack("<II", data[12:20])
    assert kind == 0x4E4F534A, "the first chunk of a .glb is its JSON"
    document = json.loads(data[20:20 + length])
    nodes = document["nodes"]
    joints_of_skin = set(document["skins"][0]["joints"])
    parent_of = {child: index for index, node in enumerate(nodes) for child in node.get("children", [])}
    world: dict[int, np.ndarray] = {}

    def transform(index: int) -> np.ndarray:
        if index not in world:
            node = nodes[index]
            local = np.eye(4)
            local[:3, :3] = _quaternion_matrix(*node.get("rotation", (0, 0, 0, 1))) * np.asarray(node.get("scale", (1, 1, 1)))
            local[:3, 3] = node.get("translation", (0, 0, 0))
            world[index] = (transform(parent_of[index]) if index in parent_of else np.eye(4)) @ local
        return world[index]

    order: list[int] = []

    def visit(index: int) -> None:
        order.append(index)
        for child in nodes[index].get("children", []):
            if child in joints_of_skin:
                visit(child)

    for index in sorted(joints_of_skin):
        if parent_of.get(index) not in joints_of_skin:
            visit(index)
    new_index = {old: new for new, old in enumerate(order)}
    joints = []
    for index in order:
        parent = parent_of.get(index)
        inside = parent in joints_of_skin
        base = transform(parent)[:3, 3] if inside else np.zeros(3)
        channels = ROTATIONS if inside else POSITIONS + ROTATIONS
        joints.append(Joint(nodes[index]["name"], new_index[parent] if inside else -1,
                            transform(index)[:3, 3] - base, channels))
    return Skeleton(tuple(joints))
