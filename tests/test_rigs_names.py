"""Rig bone names matched across prefixes, clips conformed to another's layout, and the
quaternion and axis-angle conversions the Blender layer reads and bakes with."""

from dataclasses import replace

import numpy as np
import pytest

from conftest import SAMPLE_DIR
from helpers import joint_positions
from pca_blend.core.errors import PcaBlendError
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.motion.clip import Skeleton
from pca_blend.core.motion.skeletons import (canonical_name, check_same_layout, conformed, match_joint_names,
                                             rotation_columns_matching)
from pca_blend.core.rotations import so3
from pca_blend.core.rotations.euler import euler_to_matrix
from variants import with_orders


@pytest.fixture(scope="module")
def walk():
    return read_bvh(SAMPLE_DIR / "walk_a.bvh")


def renamed(clip, rename):
    joints = tuple(replace(j, name=rename(j.name)) for j in clip.skeleton.joints)
    return clip.with_motion(clip.motion, skeleton=Skeleton(joints))


@pytest.mark.parametrize("name, canonical", [
    ("mixamorig:Hips", "Hips"), ("mixamorig7:LeftUpLeg", "LeftUpLeg"), ("Armature|Spine", "Spine"),
    ("Char:Rig|DEF-thigh.L", "thigh.L"), ("DEF-spine.001", "spine.001"), ("Hips", "Hips"),
    ("DEF-", "DEF-"), ("ORG-spine", "ORG-spine"),
])
def test_canonical_names_drop_namespaces_and_the_deform_prefix(name, canonical):
    assert canonical_name(name) == canonical


def test_exact_names_match_first_and_a_canonical_name_only_where_it_is_unique():
    # Rigify keeps a control 'spine' beside its deform bone 'DEF-spine': the exact name wins
    names_a = ["spine", "DEF-spine", "DEF-thigh.L", "DEF-thigh.R", "hand"]
    names_b = ["spine", "thigh.L", "mixamorig:thigh.R", "mixamorig7:thigh.R", "hand"]
    assert match_joint_names(names_a, names_b) == {"spine": "spine", "hand": "hand", "DEF-thigh.L": "thigh.L"}


@pytest.mark.parametrize("prefix_a, prefix_b", [("mixamorig:", ""), ("mixamorig:", "mixamorig7:"),
                                                ("DEF-", "Armature|")])
def test_clips_whose_bones_differ_by_prefix_share_a_layout_and_line_up(walk, prefix_a, prefix_b):
    clip_a = renamed(walk, lambda name: prefix_a + name)
    shifted = walk.with_motion(np.roll(walk.motion, 7, axis=0))  # B's frames differ from A's
    clip_b = renamed(shifted, lambda name: prefix_b + name)
    check_same_layout(clip_a, clip_b)
    columns = rotation_columns_matching(clip_a, clip_b)
    np.testing.assert_array_equal(clip_b.motion[:, columns], shifted.rotations)


def test_unmatched_bones_of_both_sides_are_named_on_one_line_with_counts(walk):
    clip_a = renamed(walk, lambda name: "mixamorig:" + name)
    clip_b = renamed(walk, lambda name: name.replace("Left", "L_").replace("Hand", "Paw"))
    with pytest.raises(PcaBlendError) as error:
        check_same_layout(clip_a, clip_b)
    message = str(error.value)
    assert "\n" not in message
    only_a = [j.name for j in clip_a.skeleton.joints if "Left" in j.name or "Hand" in j.name]
    only_b = [j.name for j in clip_b.skeleton.joints if "L_" in j.name or "Paw" in j.name]
    assert f"{len(only_a)} joints are in A but not in B: '{only_a[0]}', '{only_a[1]}', '{only_a[2]}' " \
           f"and {len(only_a) - 3} more" in message
    assert f"{len(only_b)} joints are in B but not in A: '{only_b[0]}'" in message


def test_a_single_unmatched_joint_is_named_as_before(walk):
    clip_b = renamed(walk, lambda name: name.replace("RightHand", "RightPaw"))
    with pytest.raises(PcaBlendError, match="joint 'RightHand' is in A but not in B; "
                                            "joint 'RightPaw' is in B but not in A"):
        check_same_layout(walk, clip_b)


def test_conformed_takes_the_references_names_and_orders_keeping_every_joint_in_place(walk):
    orders = {"Hips": "XYZ", "LeftUpLeg": "YZX", "Spine": "ZYX"}
    other = renamed(with_orders(walk, orders), lambda name: "mixamorig:" + name)
    with pytest.raises(PcaBlendError, match="rotates"):
        check_same_layout(walk, other)
    result = conformed(walk, other)
    check_same_layout(walk, result)
    assert result.skeleton.channel_labels() == walk.skeleton.channel_labels()
    np.testing.assert_allclose(joint_positions(result), joint_positions(walk), atol=1e-9)
    for index, joint in enumerate(walk.skeleton.joints):
        columns = walk.skeleton.joint_rotation_columns(index)
        np.testing.assert_allclose(euler_to_matrix(result.motion[:, columns], joint.rotation_order),
                                   euler_to_matrix(walk.motion[:, columns], joint.rotation_order), atol=1e-12)


def test_conformed_gives_missing_position_channels_the_joints_own_offset(walk):
    stripped = list(walk.skeleton.joints)
    hips = stripped[0]
    stripped[0] = replace(hips, channels=tuple(c for c in hips.channels if c.endswith("rotation")))
    columns = [c for c, ch in zip(walk.skeleton.channel_columns(0), hips.channels) if ch.endswith("rotation")]
    keep = columns + list(range(len(hips.channels), walk.motion.shape[1]))
    in_place = walk.with_motion(walk.motion[:, keep], skeleton=Skeleton(tuple(stripped)))
    result = conformed(walk, in_place)
    assert result.skeleton.channel_labels() == walk.skeleton.channel_labels()
    positions = result.motion[:, walk.skeleton.position_columns()[:3]]
    np.testing.assert_array_equal(positions, np.broadcast_to(hips.offset, positions.shape))


# --- quaternions and axis-angle -------------------------------------------------------------

def _random_rotations(count, seed):
    rng = np.random.default_rng(seed)
    axes = rng.normal(size=(count, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    return so3.exp(axes * rng.uniform(0.0, np.pi, (count, 1)))


def test_quaternions_give_their_rotations_back_normalised_and_zero_as_identity():
    rotations = _random_rotations(300, seed=1)
    quaternions = so3.to_quaternions(rotations)
    np.testing.assert_allclose(so3.quaternions_to_rotations(quaternions), rotations, atol=1e-12)
    np.testing.assert_allclose(so3.quaternions_to_rotations(-3.0 * quaternions), rotations, atol=1e-12)
    np.testing.assert_array_equal(so3.quaternions_to_rotations(np.zeros(4)), np.eye(3))


def test_continuous_quaternions_keep_each_sign_nearest_the_one_before():
    angles = np.linspace(0.0, 4.0 * np.pi, 90)  # two whole turns: w changes sign on the way
    rotations = so3.exp(np.stack([np.zeros_like(angles), angles, np.zeros_like(angles)], axis=1))
    raw = so3.to_quaternions(rotations)
    assert (np.sum(raw[1:] * raw[:-1], axis=1) < 0.0).any()  # w >= 0 jumps to the other half
    quaternions = so3.continuous_quaternions(raw)
    assert (np.sum(quaternions[1:] * quaternions[:-1], axis=1) > 0.9).all()
    np.testing.assert_allclose(so3.quaternions_to_rotations(quaternions), rotations, atol=1e-12)
    # the smooth path (cos a/2, 0, sin a/2, 0): at 360 degrees -1, at 720 back to +1
    half = angles / 2.0
    zero = np.zeros_like(angles)
    np.testing.assert_allclose(quaternions, np.stack([np.cos(half), zero, np.sin(half), zero], axis=1), atol=1e-12)


def test_axis_angles_give_their_rotations_back_with_a_continuous_axis():
    angles = np.linspace(-2.0, 2.0, 41)  # through zero: the axis keeps its side, the angle turns negative
    axis = np.array([0.6, 0.0, 0.8])
    rotations = so3.exp(angles[:, None] * axis)
    values = so3.rotations_to_axis_angles(rotations)
    np.testing.assert_allclose(so3.axis_angles_to_rotations(values), rotations, atol=1e-12)
    np.testing.assert_allclose(values[:, 1:], np.broadcast_to(values[0, 1:], (41, 3)), atol=1e-12)
    assert abs(abs(values[0, 0]) - 2.0) < 1e-12 and np.sign(values[0, 0]) == -np.sign(values[-1, 0])
    np.testing.assert_array_equal(so3.axis_angles_to_rotations(np.array([1.0, 0.0, 0.0, 0.0])), np.eye(3))
    np.testing.assert_allclose(so3.rotations_to_axis_angles(np.eye(3)[None])[0], [0.0, 0.0, 1.0, 0.0])
