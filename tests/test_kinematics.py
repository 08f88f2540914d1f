"""Forward kinematics in the file's axes: offsets, position channels, rotation order."""

import numpy as np
import pytest

from pca_blend.core.rotations.euler import euler_to_matrix
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.motion.clip import Clip, Joint, Skeleton
from pca_blend.core.motion.kinematics import joint_transforms
from helpers import end_site_positions, joint_positions

ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
ROTATIONS = ("Zrotation", "Xrotation", "Yrotation")


def chain_clip(motion, *, root_offset=(0.0, 0.0, 0.0), child_channels=ROTATIONS) -> Clip:
    """Hips (6 channels) -> Arm (offset 10 along X) with an End Site 5 along Y."""
    root = Joint("Hips", -1, np.array(root_offset), ROOT_CHANNELS)
    arm = Joint("Arm", 0, np.array([10.0, 0.0, 0.0]), child_channels, end_site=np.array([0.0, 5.0, 0.0]))
    return Clip("chain", Skeleton((root, arm)), 1 / 30, np.atleast_2d(np.asarray(motion, dtype=float)))


def test_two_joint_chain_turned_90_degrees_about_z():
    # root at (1, 2, 3) turned +90 deg about Z: the arm's +X offset points along +Y
    clip = chain_clip([[1, 2, 3, np.pi / 2, 0, 0, 0, 0, 0]])
    positions = joint_positions(clip)
    assert np.allclose(positions[0], [[1, 2, 3], [1, 12, 3]], atol=1e-12)


def test_end_site_follows_the_child_rotation():
    # arm turned +90 deg about X: its End Site's +Y offset points along +Z (root turn keeps Z)
    clip = chain_clip([[1, 2, 3, np.pi / 2, 0, 0, 0, np.pi / 2, 0]])
    sites = end_site_positions(clip)
    assert list(sites) == [1]
    assert np.allclose(sites[1][0], [1, 12, 8], atol=1e-12)


def test_root_position_channels_replace_its_offset():
    clip = chain_clip([[1, 2, 3, 0, 0, 0, 0, 0, 0]], root_offset=(100.0, 50.0, 7.0))
    assert np.allclose(joint_positions(clip)[0, 0], [1, 2, 3], atol=0)


def test_child_position_channels_replace_its_offset_rather_than_add():
    clip = chain_clip([[0, 0, 0, 0, 0, 0, 0, 7, 0, 0, 0, 0]], child_channels=ROOT_CHANNELS)
    assert np.allclose(joint_positions(clip)[0, 1], [0, 7, 0], atol=0)


def test_child_position_channels_equal_to_offset_give_the_same_pose():
    # CMU 142_* files: every joint has 6 channels, positions equal to the OFFSET
    rng = np.random.default_rng(0)
    rotations = rng.uniform(-np.pi, np.pi, (20, 6))
    roots = rng.normal(size=(20, 3))
    plain = chain_clip(np.column_stack([roots, rotations]))
    with_positions = chain_clip(
        np.column_stack([roots, rotations[:, :3], np.tile([10.0, 0, 0], (20, 1)), rotations[:, 3:]]),
        child_channels=ROOT_CHANNELS,
    )
    assert np.abs(joint_positions(plain) - joint_positions(with_positions)).max() < 1e-12


def test_orientations_compose_channels_in_file_order():
    rng = np.random.default_rng(1)
    rotations = rng.uniform(-np.pi, np.pi, (15, 6))
    clip = chain_clip(np.column_stack([np.zeros((15, 3)), rotations]))
    _, orientations = joint_transforms(clip)
    expected = euler_to_matrix(rotations[:, :3], "ZXY") @ euler_to_matrix(rotations[:, 3:], "ZXY")
    assert np.abs(orientations[:, 1] - expected).max() < 1e-12


def test_bone_lengths_stay_equal_to_offsets_on_every_frame():
    rng = np.random.default_rng(2)
    clip = chain_clip(np.column_stack([rng.normal(size=(50, 3)), rng.uniform(-4, 4, (50, 6))]))
    positions = joint_positions(clip)
    lengths = np.linalg.norm(positions[:, 1] - positions[:, 0], axis=1)
    site_lengths = np.linalg.norm(end_site_positions(clip)[1] - positions[:, 1], axis=1)
    assert np.allclose(lengths, 10.0, atol=1e-12)
    assert np.allclose(site_lengths, 5.0, atol=1e-12)


def test_positions_have_one_row_per_frame_and_joint():
    clip = chain_clip(np.zeros((7, 9)))
    assert joint_positions(clip).shape == (7, 2, 3)
    assert end_site_positions(clip)[1].shape == (7, 3)


@pytest.mark.mocap
def test_real_clip_bones_keep_their_offset_lengths(mocap):
    clip = read_bvh(mocap / "142_05_EDIT_LOOP.bvh")
    positions = joint_positions(clip)
    for index, joint in enumerate(clip.skeleton.joints):
        if joint.parent >= 0:
            lengths = np.linalg.norm(positions[:, index] - positions[:, joint.parent], axis=1)
            assert np.allclose(lengths, np.linalg.norm(joint.offset), atol=1e-9), joint.name


@pytest.mark.blender
def test_positions_match_blenders_bvh_importer(empty_blender, samples):
    # Blender's importer turns file Y-up into Z-up: (x, y, z) -> (x, -z, y); frame f -> f + 1.
    bpy = empty_blender
    clip = read_bvh(samples[1])
    positions = joint_positions(clip)
    bpy.ops.import_anim.bvh(filepath=str(samples[1]))
    armature = bpy.context.active_object
    for frame in (0, 17, 45):
        bpy.context.scene.frame_set(frame + 1)
        for index, joint in enumerate(clip.skeleton.joints):
            head = np.array(armature.matrix_world @ armature.pose.bones[joint.name].head)
            x, y, z = positions[frame, index]
            assert np.allclose(head, [x, -z, y], atol=1e-3), (frame, joint.name)  # float32 in Blender


def test_joint_arrays_index_like_joint_transforms_without_making_them(samples):
    from pca_blend.core.motion.kinematics import joint_arrays

    clip = read_bvh(samples[0])
    leg = [j for j, joint in enumerate(clip.skeleton.joints) if "Foot" in joint.name]
    positions, orientations = joint_transforms(clip, leg)
    views = joint_arrays(clip, leg)
    frames = np.array([0, 3, 5, clip.frame_count - 1])
    asked = {j for j in range(len(clip.skeleton.joints)) if not np.isnan(positions[0, j, 0])}
    assert set(leg) < asked
    for joint in asked:
        for rows in (slice(None), frames):
            assert np.array_equal(views[0][rows, joint], positions[rows, joint])
            assert np.array_equal(views[1][rows, joint], orientations[rows, joint])
    with pytest.raises(KeyError):  # a joint not asked for is no NaN array
        views[0][:, next(j for j in range(len(clip.skeleton.joints)) if j not in asked)]
    with pytest.raises(ValueError):  # the memo's arrays are read-only
        views[0][:, leg[0]][0] = 0.0


def test_the_memo_keeps_at_most_its_limit_and_counts_what_it_holds():
    from pca_blend.core.motion import kinematics

    memo = kinematics._Memo(limit=12_000)  # one clip's two joints (7,680 bytes), not two clips'
    saved = kinematics._memo
    kinematics._memo = memo
    try:
        clips = [chain_clip(np.random.default_rng(seed).normal(size=(40, 9))) for seed in range(4)]
        for clip in clips:
            joint_transforms(clip)
            held = sum(entry[4] for entry in memo.entries.values())
            assert memo.held == held <= memo.limit
        assert len(memo.entries) == 1  # the older clips went first
        clips[-1].motion[0, 3] += 1.0  # changed in place: computed again, counted once
        joint_transforms(clips[-1])
        assert memo.held == sum(entry[4] for entry in memo.entries.values()) <= memo.limit
        assert len(memo.entries) == 1
    finally:
        kinematics._memo = saved
