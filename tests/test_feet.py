"""Feet from the skeleton's shape: hip, knee, ankle and toe of every leg, on any naming scheme."""

from dataclasses import replace

import numpy as np
import pytest

from conftest import SAMPLE_DIR, mocap_files
from pca_blend.core.errors import PcaBlendError
from pca_blend.core.gait.feet import Foot, find_feet, gait_pair, leg_length
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.motion.clip import Joint, Skeleton
from pca_blend.core.motion.limbs import LOW_SHARE
from pca_blend.core.motion.rest import rest_points, rest_positions
from skeleton_shapes import (
    HUMANS,
    SHIN,
    THIGH,
    Rig,
    blender_suffixes,
    bone_axis_rest,
    character_creator,
    gltf_skeleton,
    mixamo,
    quadruped,
    rigify,
    unnamed,
    unreal,
    z_up,
    z_up_skeleton,
)

POSES = ("T", "A", "down")
REAL = [pytest.param(path.name, id=path.stem) for path in mocap_files()]


def named(rig: Rig, feet) -> tuple:
    names = rig.skeleton.joint_names
    return tuple(
        (foot.side, names[foot.hip], names[foot.knee], names[foot.ankle], None if foot.toe is None else names[foot.toe])
        for foot in feet
    )


def variants(rig: Rig) -> list[tuple[Rig, str]]:
    """The rig Y up and Z up, named and unnamed, with its up axis."""
    return [(rig, "y"), (z_up(rig), "z"), (unnamed(rig), "y"), (z_up(unnamed(rig)), "z")]


RIGS = [
    pytest.param(rig, up, id=f"{rig.name}-{pose}-{up}")
    for make in HUMANS + (quadruped,)
    for pose in POSES
    for rig, up in variants(make(pose))
]


@pytest.mark.parametrize("rig, up", RIGS)
def test_feet_are_found_from_the_shape(rig, up):
    assert named(rig, find_feet(rig.skeleton, up)) == rig.feet


def level(skeleton: Skeleton, name: str) -> float:
    """Height of a joint's lowest point (itself or its End Site) above the rest pose's
    lowest, as a share of the skeleton's height."""
    points = rest_points(skeleton)
    heights = np.array([p.position[1] for p in points])
    index = skeleton.joint_index(name)
    own = min(p.position[1] for p in points if p.joint == index)
    return (own - heights.min()) / np.ptp(heights)


@pytest.mark.parametrize("make, twist", [(character_creator, "CC_Base_L_CalfTwist02"), (unreal, "calf_twist_01_l")])
def test_a_calf_twist_bone_ending_as_low_as_feet_is_no_foot(make, twist):
    rig = make()
    # The twist bone ends among the low ends: only its lying along the calf rules it out.
    assert level(rig.skeleton, twist) < LOW_SHARE
    feet = find_feet(rig.skeleton)
    assert twist not in [rig.skeleton.joints[j].name for foot in feet for j in (foot.hip, foot.knee, foot.ankle, foot.toe)]
    assert named(rig, feet) == rig.feet


def test_a_tail_hanging_as_low_as_feet_is_no_foot():
    rig = quadruped()
    assert level(rig.skeleton, "tail4") < LOW_SHARE
    assert len(find_feet(rig.skeleton)) == 4


def test_split_thigh_and_shin_give_the_first_segments():
    rig = rigify()
    left, right = find_feet(rig.skeleton)
    names = rig.skeleton.joint_names
    assert (names[left.hip], names[left.knee], names[left.ankle]) == ("DEF-thigh.L", "DEF-shin.L", "DEF-foot.L")


@pytest.mark.parametrize("make", [quadruped, rigify], ids=["quadruped", "rigify"])
def test_bones_named_as_blender_names_new_ones_are_bones_not_segments(make):
    """A rig whose bones kept Blender's names for new bones ('Bone', 'Bone.001', ... over the
    whole rig, under a still top joint) finds the same feet as with its own names: those
    numbers branch, where a split bone's segments make one chain."""
    rig = make()
    own = find_feet(rig.skeleton)
    names = {j.name: "Bone" if i == 0 else f"Bone.{i:03d}" for i, j in enumerate(rig.skeleton.joints)}
    renamed = Skeleton(tuple(replace(j, name=names[j.name]) for j in rig.skeleton.joints))
    found = find_feet(renamed)
    assert [(f.hip, f.knee, f.ankle, f.toe) for f in found] == [(f.hip, f.knee, f.ankle, f.toe) for f in own]


def with_joint_inserted(rig: Rig, name: str, parent: str, offset) -> Skeleton:
    """The rig with a joint inserted below ``parent``, taking over its children."""
    joints = list(rig.skeleton.joints)
    at = rig.skeleton.joint_index(parent) + 1
    moved = [replace(j, parent=j.parent + (j.parent >= at)) for j in joints]
    moved = [replace(j, parent=at) if j.parent == at - 1 else j for j in moved]
    inserted = Joint(name, at - 1, np.array(offset, dtype=float), joints[at - 1].channels[-3:])
    return Skeleton(tuple(moved[:at] + [inserted] + moved[at:]))


def test_a_zero_length_joint_is_never_the_hip():
    # A second joint at the hip socket, between the socket and the knee (CMU's LHipJoint,
    # at the pelvis, is covered by the CMU schemes).
    rig = mixamo()
    skeleton = rig.skeleton
    for side in ("Left", "Right"):
        skeleton = with_joint_inserted(Rig("", skeleton, ()), f"mixamorig:{side}UpLegRoll", f"mixamorig:{side}UpLeg", (0, 0, 0))
    assert named(Rig("roll", skeleton, ()), find_feet(skeleton)) == rig.feet


def test_a_heel_as_low_as_the_toe_tip_is_not_the_toe():
    rig = blender_suffixes()
    joints = list(rig.skeleton.joints)
    for side, sign in (("L", 1.0), ("R", -1.0)):
        ankle = rig.skeleton.joint_index(f"Foot.{side}")
        # Half a centimetre below the toe tip: as low, within TIE_SHARE of the height.
        joints.append(Joint(f"Heel.{side}", ankle, np.array([0.0, -8.5, -5.0]), joints[ankle].channels, np.array([0.0, 0.0, -1.0])))
    skeleton = Skeleton(tuple(joints))
    assert named(Rig("heels", skeleton, rig.feet), find_feet(skeleton)) == rig.feet


@pytest.mark.parametrize("pose", POSES)
def test_hands_are_never_feet(pose):
    for make in HUMANS:
        rig = make(pose)
        ankles = {rig.skeleton.joints[foot.ankle].name for foot in find_feet(rig.skeleton)}
        assert ankles == {feet[3] for feet in rig.feet}


def test_a_quadruped_gives_hind_then_front_pairs_left_first():
    rig = quadruped()
    sides = [foot.side for foot in find_feet(rig.skeleton)]
    assert sides == ["left", "right", "left", "right"]
    assert named(rig, find_feet(rig.skeleton))[0][1:] == ("thigh_L", "stifle_L", "hock_L", "hind_paw_L")
    assert named(rig, find_feet(rig.skeleton))[2][1:] == ("humerus_L", "elbow_L", "wrist_L", "front_paw_L")


def test_names_decide_the_sides_when_every_pair_has_one_of_each():
    # Named as the viewer sees them: the character's left leg (+X) is called Right.
    rig = mixamo()
    swapped = {j.name: j.name.replace("Left", "@").replace("Right", "Left").replace("@", "Right") for j in rig.skeleton.joints}
    skeleton = Skeleton(tuple(replace(j, name=swapped[j.name]) for j in rig.skeleton.joints))
    feet = find_feet(skeleton)
    assert [skeleton.joints[foot.ankle].name for foot in feet] == ["mixamorig:LeftFoot", "mixamorig:RightFoot"]
    assert feet[0].ankle == find_feet(rig.skeleton)[1].ankle  # the joint at -X, named Left


def test_the_body_decides_the_sides_when_names_disagree():
    rig = mixamo()
    # Only the right leg keeps its name: no pair has a side for each foot.
    names = {j.name: (j.name if "Right" in j.name else f"joint{i}") for i, j in enumerate(rig.skeleton.joints)}
    skeleton = Skeleton(tuple(replace(j, name=names[j.name]) for j in rig.skeleton.joints))
    assert [f.ankle for f in find_feet(skeleton)] == [f.ankle for f in find_feet(rig.skeleton)]
    assert [f.side for f in find_feet(skeleton)] == ["left", "right"]


def test_a_character_facing_minus_z_has_its_left_at_minus_x():
    # Turned half round about Y, its toes point to -Z: up x forward, its left, is -X, and
    # its left leg is still the one it was.
    rig = unnamed(mixamo())
    turned = Skeleton(tuple(replace(j, offset=j.offset * [-1, 1, -1],
                                    end_site=None if j.end_site is None else j.end_site * [-1, 1, -1])
                            for j in rig.skeleton.joints))
    feet = find_feet(turned)
    assert named(Rig("turned", turned, rig.feet), feet) == rig.feet
    assert rest_positions(turned)[feet[0].ankle][0] < 0.0


@pytest.mark.parametrize("make", HUMANS)
def test_leg_length_is_thigh_plus_shin(make):
    rig = make()
    expected = np.linalg.norm(THIGH) + np.linalg.norm(SHIN)
    for foot in find_feet(rig.skeleton):
        assert leg_length(rig.skeleton, foot) == pytest.approx(expected, rel=1e-12)


def test_quadruped_leg_lengths():
    rig = quadruped()
    hind, _, front, _ = find_feet(rig.skeleton)
    assert leg_length(rig.skeleton, hind) == pytest.approx(2 * np.sqrt(16 ** 2 + 6 ** 2), rel=1e-12)
    assert leg_length(rig.skeleton, front) == pytest.approx(np.sqrt(15 ** 2 + 3 ** 2) + np.sqrt(15 ** 2 + 1), rel=1e-12)


@pytest.mark.parametrize("name", ["walk_a", "walk_b"])
def test_sample_feet_are_the_same_z_up(name):
    skeleton = read_bvh(SAMPLE_DIR / f"{name}.bvh").skeleton
    assert find_feet(z_up_skeleton(skeleton), "z") == find_feet(skeleton)


@pytest.mark.mocap
@pytest.mark.parametrize("name", REAL)
def test_real_feet_are_the_same_z_up(mocap, name):
    skeleton = read_bvh(mocap / name).skeleton
    assert find_feet(z_up_skeleton(skeleton), "z") == find_feet(skeleton)


FOX_FEET = (
    ("left", "b_LeftLeg01_015", "b_LeftLeg02_016", "b_LeftFoot01_017", "b_LeftFoot02_018"),
    ("right", "b_RightLeg01_019", "b_RightLeg02_020", "b_RightFoot01_021", "b_RightFoot02_022"),
    ("left", "b_LeftUpperArm_09", "b_LeftForeArm_010", "b_LeftHand_011", None),
    ("right", "b_RightUpperArm_06", "b_RightForeArm_07", "b_RightHand_08", None),
)


@pytest.mark.mocap
def test_the_fox_has_four_feet(rigs):
    skeleton = gltf_skeleton(rigs / "Fox.glb")
    fox = Rig("fox", skeleton, FOX_FEET)
    assert named(fox, find_feet(skeleton)) == FOX_FEET
    assert named(fox, find_feet(z_up_skeleton(skeleton), "z")) == FOX_FEET
    assert gait_pair(find_feet(skeleton), skeleton) == (0, 1)


# --- naming the ankles


def test_named_ankles_are_used_in_the_order_given():
    rig = mixamo()
    feet = find_feet(rig.skeleton, names=["mixamorig:RightFoot", "mixamorig:LeftFoot"])
    assert named(rig, feet) == (rig.feet[1], rig.feet[0])


def test_named_ankles_of_unnamed_joints_get_their_sides_from_the_body():
    rig = unnamed(mixamo())
    ankles = [rig.feet[1][3], rig.feet[0][3]]
    assert named(rig, find_feet(rig.skeleton, names=ankles)) == (rig.feet[1], rig.feet[0])


def test_named_ankles_on_a_z_up_quadruped():
    rig = z_up(quadruped())
    feet = find_feet(rig.skeleton, "z", names=["wrist_L", "wrist_R", "hock_L", "hock_R"])
    assert named(rig, feet) == (rig.feet[2], rig.feet[3], rig.feet[0], rig.feet[1])


def test_a_single_named_ankle():
    rig = unreal()
    assert named(rig, find_feet(rig.skeleton, names=["foot_r"])) == (rig.feet[1],)


def test_a_name_that_is_no_joint_is_refused_with_the_joints_listed():
    rig = mixamo()
    with pytest.raises(PcaBlendError, match=r"no joint named 'LeftFoot'.*joints are mixamorig:Hips, .*mixamorig:RightToe_End"):
        find_feet(rig.skeleton, names=["LeftFoot", "mixamorig:RightFoot"])


@pytest.mark.parametrize("name, where", [
    ("mixamorig:Hips", "it is the top joint"),
    ("mixamorig:Spine1", "no knee and hip joints between it and 'mixamorig:Hips'"),
])
def test_a_joint_with_no_leg_above_it_is_refused(name, where):
    rig = mixamo()
    with pytest.raises(PcaBlendError, match=rf"joint '{name}' has no leg above it \({where}\): .*joints are mixamorig:Hips"):
        find_feet(rig.skeleton, names=[name])


def test_a_rest_pose_showing_no_legs_falls_back_on_the_names():
    # Every bone along X, as the Bandai Namco dataset writes it: nothing hangs down.
    rig = bone_axis_rest()
    assert named(rig, find_feet(rig.skeleton)) == rig.feet
    assert named(rig, find_feet(rig.skeleton, names=["Foot_R", "Foot_L"])) == (rig.feet[1], rig.feet[0])
    with pytest.raises(PcaBlendError, match=r"top joint 'joint0'.*no End Site or end joint lies near the bottom.*nor are a left and a right foot named"):
        find_feet(unnamed(rig).skeleton)


def test_an_ankle_named_twice_is_refused():
    with pytest.raises(PcaBlendError, match="'mixamorig:LeftFoot' is named twice"):
        find_feet(mixamo().skeleton, names=["mixamorig:LeftFoot", "mixamorig:LeftFoot"])


def test_an_ankle_above_another_is_refused():
    with pytest.raises(PcaBlendError, match="'mixamorig:LeftLeg' lies above the other ankle joint 'mixamorig:LeftFoot'"):
        find_feet(mixamo().skeleton, names=["mixamorig:LeftLeg", "mixamorig:LeftFoot"])


# --- when there are no feet

ROTATIONS = ("Zrotation", "Xrotation", "Yrotation")


def chain_skeleton(offsets, top="Tail0") -> Skeleton:
    joints = [Joint(top, -1, np.zeros(3), ("Xposition", "Yposition", "Zposition") + ROTATIONS)]
    for k, offset in enumerate(offsets):
        joints.append(Joint(f"Tail{k + 1}", k, np.array(offset, dtype=float), ROTATIONS))
    return Skeleton(tuple(joints))


def test_a_snake_has_no_feet_and_says_why():
    snake = chain_skeleton([(0, -2, 10)] * 6)
    with pytest.raises(PcaBlendError, match=r"top joint 'Tail0', up axis Y\).*\(at 'Tail6'\) have no mirror images"):
        find_feet(snake)


def test_limbs_too_short_for_a_knee_say_so():
    rotations = ROTATIONS
    joints = [Joint("Body", -1, np.zeros(3), ("Xposition", "Yposition", "Zposition") + rotations)]
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        hip = len(joints)
        joints += [Joint(f"{side}Stilt", 0, np.array([sign * 9.0, -40.0, 0.0]), rotations),
                   Joint(f"{side}Foot", hip, np.array([0.0, -45.0, 0.0]), rotations, np.array([0.0, -8.0, 10.0]))]
    with pytest.raises(PcaBlendError, match="limbs ending at 'LeftFoot', 'RightFoot' are too short for hip, knee and ankle"):
        find_feet(Skeleton(tuple(joints)))


def test_legs_read_along_the_wrong_up_axis_do_not_hang():
    with pytest.raises(PcaBlendError, match=r"up axis Y\).*do not hang down from the body"):
        find_feet(z_up(unnamed(mixamo())).skeleton, "y")


# --- the gait pair


def test_a_bipeds_gait_pair_is_its_two_feet():
    rig = mixamo()
    feet = find_feet(rig.skeleton)
    assert gait_pair(feet, rig.skeleton) == (0, 1)
    assert gait_pair(feet[::-1], rig.skeleton) == (1, 0)


def test_a_quadrupeds_gait_pair_hangs_nearest_the_root():
    rig = quadruped()
    feet = find_feet(rig.skeleton)
    assert gait_pair(feet, rig.skeleton) == (0, 1)  # the hind legs hang from the top joint, the pelvis
    assert gait_pair(feet, rig.skeleton, root="chest") == (2, 3)
    shuffled = [feet[3], feet[0], feet[2], feet[1]]  # front right, hind left, front left, hind right
    assert gait_pair(shuffled, rig.skeleton) == (1, 3)
    assert gait_pair(shuffled, rig.skeleton, root="neck1") == (2, 0)


def test_a_gait_pair_needs_a_left_and_a_right_foot():
    rig = mixamo()
    left = find_feet(rig.skeleton)[0]
    with pytest.raises(PcaBlendError, match="need a left and a right foot; the feet are: left 'mixamorig:LeftFoot'"):
        gait_pair([left, replace(left, ankle=left.knee)], rig.skeleton)


def test_feet_keep_their_fields():
    assert Foot("left", 1, 2, 3) == Foot(side="left", hip=1, knee=2, ankle=3, toe=None, toe_end_site=False)
