"""The up axis from the rest pose, heights and ground coordinates, the top joint and the motion root."""

from dataclasses import replace
from functools import lru_cache

import numpy as np
import pytest

from conftest import SAMPLE_DIR, mocap_files
from pca_blend.core.errors import PcaBlendError
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.motion.axes import (
    UP_AXES,
    find_up_axis,
    ground_indices,
    heights,
    horizontal,
    up_index,
    up_vector,
)
from pca_blend.core.motion.clip import Clip, Joint, Skeleton
from pca_blend.core.motion.rest import skeleton_size
from pca_blend.core.motion.roots import (
    MOVE_FRACTION,
    ancestors,
    children,
    common_ancestor,
    depth,
    motion_root,
    top_joint,
)
from pca_blend.core.rotations.euler import axis_rotation
from skeleton_shapes import (
    HUMANS,
    children_reversed,
    gltf_skeleton,
    quadruped,
    unnamed,
    with_still_top,
    z_up,
    z_up_clip,
    z_up_skeleton,
)

REAL = [pytest.param(path.name, id=path.stem) for path in mocap_files()]


@lru_cache(maxsize=None)
def sample(name: str) -> Clip:
    return read_bvh(SAMPLE_DIR / f"{name}.bvh")


# --- axes


def test_up_vectors_are_the_file_axes():
    assert np.array_equal(up_vector("y"), [0.0, 1.0, 0.0])
    assert np.array_equal(up_vector("z"), [0.0, 0.0, 1.0])
    assert (up_index("y"), up_index("z")) == (1, 2)
    assert UP_AXES == ("y", "z")


def test_an_unknown_up_axis_is_refused():
    with pytest.raises(PcaBlendError, match="up axis 'x' is not one of y, z"):
        up_vector("x")


def test_heights_and_ground_coordinates_pick_the_file_axes():
    points = np.arange(24.0).reshape(2, 4, 3)
    assert np.array_equal(heights(points, "y"), points[..., 1])
    assert np.array_equal(heights(points, "z"), points[..., 2])
    assert np.array_equal(horizontal(points, "y"), points[..., [2, 0]])
    assert np.array_equal(horizontal(points, "z"), points[..., [0, 1]])
    assert ground_indices("y") == (2, 0) and ground_indices("z") == (0, 1)


@pytest.mark.parametrize("up", UP_AXES)
def test_a_turn_about_up_turns_the_ground_coordinates_counterclockwise(up):
    points = np.random.default_rng(5).normal(size=(10, 3))
    angle = 0.7
    turned = points @ axis_rotation(np.array(angle), up.upper()).T
    a, b = horizontal(points, up).T
    expected = np.stack([a * np.cos(angle) - b * np.sin(angle), a * np.sin(angle) + b * np.cos(angle)], axis=1)
    assert np.allclose(horizontal(turned, up), expected, atol=1e-14)
    assert np.allclose(heights(turned, up), heights(points, up), atol=1e-14)


@pytest.mark.parametrize("pose", ["T", "A", "down"])
@pytest.mark.parametrize("make", HUMANS + (quadruped,), ids=lambda make: make.__name__)
def test_the_up_axis_of_generated_rigs(make, pose):
    for rig in (make(pose), unnamed(make(pose))):
        assert find_up_axis(rig.skeleton) == "y"
        assert find_up_axis(z_up(rig).skeleton) == "z"


@pytest.mark.parametrize("name", ["walk_a", "walk_b"])
def test_the_samples_are_y_up(name):
    skeleton = sample(name).skeleton
    assert find_up_axis(skeleton) == "y"
    assert find_up_axis(z_up_skeleton(skeleton)) == "z"


@pytest.mark.mocap
@pytest.mark.parametrize("name", REAL)
def test_the_real_clips_are_y_up(mocap, name):
    skeleton = read_bvh(mocap / name).skeleton
    assert find_up_axis(skeleton) == "y"
    assert find_up_axis(z_up_skeleton(skeleton)) == "z"


@pytest.mark.mocap
def test_the_fox_is_y_up_in_gltf_and_z_up_turned(rigs):
    skeleton = gltf_skeleton(rigs / "Fox.glb")
    assert find_up_axis(skeleton) == "y"
    assert find_up_axis(z_up_skeleton(skeleton)) == "z"


def test_a_skeleton_without_legs_is_taken_as_y_up():
    rotations = ("Zrotation", "Xrotation", "Yrotation")
    snake = [Joint("Head", -1, np.zeros(3), ("Xposition", "Yposition", "Zposition") + rotations)]
    snake += [Joint(f"Body{k}", k, np.array([0.0, 1.0, -10.0]), rotations) for k in range(6)]
    for skeleton in (Skeleton(tuple(snake)), z_up_skeleton(Skeleton(tuple(snake))), Skeleton(tuple(snake[:1]))):
        assert find_up_axis(skeleton) == "y"


# --- the tree


@pytest.mark.mocap
def test_ancestors_children_and_depth_on_cmu_131(mocap):
    skeleton = read_bvh(mocap / "131_01.bvh").skeleton
    index = skeleton.joint_index
    assert ancestors(skeleton, index("LeftToe")) == [index(n) for n in ("LeftAnkle", "LeftKnee", "LeftHip", "LHipJoint", "Hips")]
    assert children(skeleton, index("Hips")) == [index(n) for n in ("LHipJoint", "RHipJoint", "lowerback")]
    assert depth(skeleton, index("LeftToe")) == 5 and depth(skeleton, index("Hips")) == 0
    assert common_ancestor(skeleton, index("LeftToe"), index("RightToe")) == index("Hips")
    assert common_ancestor(skeleton, index("LeftKnee"), index("LeftToe")) == index("LeftKnee")


def test_the_top_joint_is_the_first_without_a_parent():
    clip = with_still_top(sample("walk_b"))
    assert top_joint(clip.skeleton) == 0
    joints = clip.skeleton.joints
    # A hand-made skeleton may list a child before its top joint.
    assert top_joint(Skeleton((replace(joints[1], parent=1), replace(joints[0], parent=-1)))) == 1


def test_a_skeleton_without_a_top_joint_is_refused():
    joint = Joint("Loop", 0, np.zeros(3), ("Xrotation",))
    with pytest.raises(PcaBlendError, match="no top joint"):
        top_joint(Skeleton((joint,)))


# --- the motion root


def test_the_samples_travel_on_their_top_joint():
    assert motion_root([sample("walk_a"), sample("walk_b")]) == "Hips"


@pytest.mark.mocap
@pytest.mark.parametrize("name", REAL)
def test_real_clips_travel_on_their_top_joint(mocap, name):
    # CMU 137/142 give every joint position channels; only the root's move.
    clip = read_bvh(mocap / name)
    expected = "Hips" if name.startswith("131") else "root"
    assert motion_root([clip]) == expected
    if not name.startswith("131"):
        assert all(joint.has_position for joint in clip.skeleton.joints)


def test_a_still_top_joint_hands_the_travel_to_its_moving_child():
    clip = with_still_top(sample("walk_b"))
    assert motion_root([clip]) == "Hips"
    assert motion_root([z_up_clip(clip)]) == "Hips"


def test_the_motion_root_matches_joints_by_name_across_orders():
    a = with_still_top(sample("walk_a"))
    b = children_reversed(with_still_top(sample("walk_b")))
    assert a.skeleton.joint_names != b.skeleton.joint_names
    assert motion_root([a, b]) == motion_root([b, a]) == "Hips"


def test_a_joint_moving_in_either_clip_counts():
    still = with_still_top(sample("walk_b"))
    frozen = still.with_motion(np.repeat(still.motion[:1], still.frame_count, axis=0))
    assert motion_root([frozen]) == "joint_Root"  # nothing moves: the top joint
    assert motion_root([frozen, still]) == motion_root([still, frozen]) == "Hips"


def test_a_jitter_below_the_threshold_is_no_travel():
    clip = with_still_top(sample("walk_b"))
    size = skeleton_size(clip.skeleton)
    for share, expected in ((0.9 * MOVE_FRACTION, "Hips"), (1.1 * MOVE_FRACTION, "joint_Root")):
        motion = clip.motion.copy()
        motion[::2, 0] += share * size  # joint_Root's Xposition flips between two values
        assert motion_root([clip.with_motion(motion)]) == expected


def test_the_motion_root_needs_a_clip():
    with pytest.raises(PcaBlendError, match="at least one clip"):
        motion_root([])


def test_the_skeleton_size_is_its_largest_rest_extent():
    # sample_bvh: the head's End Site 80 cm above the root (10 + 42 + 10 + 18), the toe
    # balls 103 cm below (4 + 46 + 45 + 8); the arms hang, so the height is the extent.
    skeleton = sample("walk_a").skeleton
    assert skeleton_size(skeleton) == 80.0 + 103.0
