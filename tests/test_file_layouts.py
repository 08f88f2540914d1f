"""What the batch command's files need of the core: a clip turned into other file axes, helper
leaf joints dropped, offset-only position channels conformed away, file kinds by extension."""

import os
from dataclasses import replace

import numpy as np
import pytest

from conftest import SAMPLE_DIR
from helpers import end_site_positions, joint_positions, max_rotation_difference_by_name_deg
from pca_blend.core.errors import PcaBlendError
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.io.formats import input_kind, output_kind
from pca_blend.core.io.inputs import check_input_file
from pca_blend.core.motion.axes import find_up_axis, reoriented
from pca_blend.core.motion.clip import Joint, Skeleton
from pca_blend.core.motion.skeletons import check_same_layout, conformed, helper_leaves, without_joints
from pca_blend.core.rotations import so3

# Blender's BVH importer turns a Y-up file (-Z forward) into Z-up: x' = x, y' = -z, z' = y.
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


@pytest.fixture(scope="module")
def walk():
    return read_bvh(SAMPLE_DIR / "walk_a.bvh")


# --- other file axes ----------------------------------------------------------------------------

@pytest.mark.parametrize("turn", [Y_UP_TO_Z_UP, so3.exp(np.array([0.3, -1.1, 2.0]))], ids=["z-up", "any"])
def test_a_turned_clip_moves_every_joint_and_end_site_by_the_turn(walk, turn):
    turned = reoriented(walk, turn)
    np.testing.assert_allclose(joint_positions(turned), joint_positions(walk) @ turn.T, atol=1e-9)
    ends, turned_ends = end_site_positions(walk), end_site_positions(turned)
    for index, positions in ends.items():
        np.testing.assert_allclose(turned_ends[index], positions @ turn.T, atol=1e-9)
    assert [j.channels for j in turned.skeleton.joints] == [j.channels for j in walk.skeleton.joints]


def test_turning_there_and_back_gives_the_clip(walk):
    back = reoriented(reoriented(walk, Y_UP_TO_Z_UP), Y_UP_TO_Z_UP.T)
    assert max_rotation_difference_by_name_deg(back, walk) < 1e-9
    np.testing.assert_allclose(back.motion[:, walk.skeleton.position_columns()],
                               walk.motion[:, walk.skeleton.position_columns()], atol=1e-9)


def test_a_y_up_skeleton_turned_to_z_up_is_found_standing_along_z(walk):
    assert find_up_axis(walk.skeleton) == "y"
    assert find_up_axis(reoriented(walk, Y_UP_TO_Z_UP).skeleton) == "z"


def test_turned_rotations_stay_free_of_whole_turn_jumps(walk):
    turned = reoriented(walk, so3.exp(np.array([0.3, -1.1, 2.0])))
    steps = np.abs(np.diff(turned.motion[:, turned.skeleton.rotation_columns()], axis=0))
    assert steps.max() < np.pi


def test_turning_refuses_what_it_cannot_turn(walk):
    with pytest.raises(PcaBlendError, match="3x3 rotation"):
        reoriented(walk, 2.0 * np.eye(3))
    joints = list(walk.skeleton.joints)
    joints[1] = replace(joints[1], channels=("Zrotation", "Xrotation"))
    columns = [c for i, j in enumerate(walk.skeleton.joints) for c in walk.skeleton.channel_columns(i)
               if not (i == 1 and j.channels[walk.skeleton.channel_columns(i).index(c)] == "Yrotation")]
    two = walk.with_motion(walk.motion[:, columns], skeleton=Skeleton(tuple(joints)))
    with pytest.raises(PcaBlendError, match=f"joint '{joints[1].name}' has 2 rotation channels"):
        reoriented(two, Y_UP_TO_Z_UP)


# --- helper leaf joints -------------------------------------------------------------------------

def with_leaves(clip, parent_name: str, names: list[str]):
    """The clip with a chain of joints `names` below `parent_name`, at rest (zero rotations)."""
    joints = list(clip.skeleton.joints)
    motion = [clip.motion]
    parent = clip.skeleton.joint_index(parent_name)
    for name in names:
        joints.append(Joint(name, parent, np.array([0.0, 5.0, 0.0]), ("Zrotation", "Xrotation", "Yrotation")))
        motion.append(np.zeros((clip.frame_count, 3)))
        parent = len(joints) - 1
    return clip.with_motion(np.concatenate(motion, axis=1), skeleton=Skeleton(tuple(joints)))


def test_unanimated_leaves_the_other_lacks_are_helpers_down_a_whole_chain(walk):
    head = walk.skeleton.joint_names[4]
    extended = with_leaves(walk, head, ["Head_end", "Head_end_end"])
    assert helper_leaves(extended, walk, ["Head_end", "Head_end_end"]) == ["Head_end", "Head_end_end"]
    # animated, or in the other clip, or with a joint below that stays: not a helper
    assert helper_leaves(extended, walk, ["Head_end"]) == []
    assert helper_leaves(extended, extended, ["Head_end", "Head_end_end"]) == []


def test_helpers_are_never_every_joint(walk):
    lone = walk.with_motion(walk.motion[:, :6], skeleton=Skeleton((replace(walk.skeleton.joints[0], parent=-1),)))
    other = walk.with_motion(walk.motion, skeleton=Skeleton(tuple(replace(j, name=j.name + "_x")
                                                                  for j in walk.skeleton.joints)))
    assert helper_leaves(lone, other, [lone.skeleton.joints[0].name]) == []


def test_dropping_helpers_keeps_every_other_joint_and_marks_the_bone_end(walk):
    leaf = next(index for index, joint in enumerate(walk.skeleton.joints) if joint.end_site is not None)
    name = walk.skeleton.joint_names[leaf]
    extended = with_leaves(walk, name, ["Head_end"])
    extended = extended.with_motion(extended.motion, skeleton=Skeleton(tuple(
        replace(j, end_site=None) if j.name == name else j for j in extended.skeleton.joints)))
    dropped = without_joints(extended, ["Head_end"])
    assert dropped.skeleton.joint_names == walk.skeleton.joint_names
    np.testing.assert_array_equal(dropped.motion, walk.motion)
    np.testing.assert_allclose(dropped.skeleton.joints[leaf].end_site, [0.0, 5.0, 0.0])
    check_same_layout(dropped, walk)


def test_dropping_a_joint_with_a_kept_child_is_refused(walk):
    with pytest.raises(PcaBlendError, match="below it stays"):
        without_joints(walk, [walk.skeleton.joint_names[1]])
    with pytest.raises(PcaBlendError, match="no such joint"):
        without_joints(walk, ["Tail"])


# --- position channels that hold the offset ---------------------------------------------------

def six_channels(clip, moving: str | None = None):
    """Every joint with position channels holding its offset (as Blender's BVH exporter
    writes), `moving` drifting away from it."""
    joints, columns = [], []
    for index, joint in enumerate(clip.skeleton.joints):
        values = dict(zip(joint.channels, clip.motion[:, clip.skeleton.channel_columns(index)].T))
        if not joint.has_position:
            for k, channel in enumerate(("Xposition", "Yposition", "Zposition")):
                drift = np.linspace(0.0, 3.0, clip.frame_count) if joint.name == moving and k == 0 else 0.0
                values[channel] = joint.offset[k] + drift + 2e-7 * np.sin(np.arange(clip.frame_count))
            joint = replace(joint, channels=("Xposition", "Yposition", "Zposition") + joint.channels)
        joints.append(joint)
        columns.extend(values[c] for c in joint.channels)
    return clip.with_motion(np.stack(columns, axis=1), skeleton=Skeleton(tuple(joints)))


def test_position_channels_that_hold_the_offset_are_conformed_away(walk):
    result = conformed(walk, six_channels(walk))
    assert [j.channels for j in result.skeleton.joints] == [j.channels for j in walk.skeleton.joints]
    np.testing.assert_array_equal(result.motion, walk.motion)


def test_a_position_channel_that_moves_is_kept_for_the_layout_check_to_name(walk):
    moving = walk.skeleton.joint_names[2]
    result = conformed(walk, six_channels(walk, moving))
    expected = f"joint '{moving}' has channels Zrotation Xrotation Yrotation in A but Xposition"
    with pytest.raises(PcaBlendError, match=expected):
        check_same_layout(walk, result)


# --- file kinds -------------------------------------------------------------------------------

@pytest.mark.parametrize("name, kind", [("a.bvh", "BVH"), ("a.BVH", "BVH"), ("a.fbx", "FBX"), ("a.GLB", "glTF"),
                                        ("a.gltf", "glTF"), ("a.blend", ".blend"), ("a", "BVH"), ("a.txt", "BVH")])
def test_an_inputs_kind_is_its_extension_any_other_a_bvh(name, kind):
    assert input_kind(name) == kind


@pytest.mark.parametrize("name, kind", [("o.bvh", "BVH"), ("o.glb", "glTF binary"), ("o.gltf", "glTF"),
                                        ("o.FBX", "FBX"), ("o.blend", ".blend"), ("o", "BVH"), ("o.out", "BVH")])
def test_an_outputs_writer_is_its_extension_any_other_a_bvh(name, kind):
    assert output_kind(name) == kind


def test_binary_inputs_may_hold_nul_bytes_a_bvh_may_not(tmp_path):
    for name in ("x.fbx", "x.glb", "x.blend", "x.bvh"):
        (tmp_path / name).write_bytes(b"Kaydara\x00FBX binary")
    for kind in ("FBX", "glTF", ".blend"):
        check_input_file(tmp_path / "x.fbx", kind=kind)
    with pytest.raises(PcaBlendError, match="not a text file"):
        check_input_file(tmp_path / "x.bvh")
    with pytest.raises(PcaBlendError, match="is a folder, not a FBX file"):
        check_input_file(tmp_path, kind="FBX")
    assert os.path.exists(tmp_path / "x.glb")
