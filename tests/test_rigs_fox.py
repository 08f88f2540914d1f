"""A real glTF character: the Fox's Walk and Run read off its own armature (see ../shared/rigs)."""

import numpy as np
import pytest

from helpers import fox_action, import_fox
from rig_fixtures import posed_heads
from pca_blend.core.motion.kinematics import joint_transforms

pytestmark = pytest.mark.blender

POSITION_TOLERANCE = 1e-4  # the Fox is about 100 units long: 1e-6 of its size


@pytest.fixture
def fox(rigs, empty_blender):
    """The Fox imported with Blender's glTF importer into a fresh 24 fps scene."""
    return import_fox(empty_blender, rigs)


def test_the_fox_lists_its_three_actions(fox, bpy_module):
    from pca_blend.blender import compat

    names = sorted(a.name.removesuffix("_root") for a in compat.actions_of(fox))
    assert names == ["Run", "Survey", "Walk"]


@pytest.mark.parametrize("name, frame_count, frames, frame_time", [
    ("Walk", 18, np.arange(18.0), 1 / 24),
    ("Run", 25, np.linspace(0.0, 27.8, 25), 27.8 / 24 / 24),  # its mean key spacing: about 20.7 fps
])
def test_the_fox_walk_and_run_read_at_their_own_times_as_blender_poses_them(fox, bpy_module, name, frame_count,
                                                                          frames, frame_time):
    from pca_blend.blender import channels, compat
    from pca_blend.blender.rigs import file_axes

    action = fox_action(bpy_module, name)
    assigned = compat.assigned_action(fox)
    read = channels.read_action(fox, action)
    assert compat.assigned_action(fox) == assigned  # read without assigning
    clip = read.clip
    assert clip.frame_count == frame_count
    np.testing.assert_allclose(read.frames, frames, atol=1e-4)
    assert clip.frame_time == pytest.approx(frame_time, rel=1e-5)
    assert len(clip.skeleton.joints) == 24
    assert {fox.pose.bones[j.name].rotation_mode for j in clip.skeleton.joints} == {"QUATERNION"}
    assert all(j.rotation_order == "ZXY" for j in clip.skeleton.joints)
    assert [j.name for j in clip.skeleton.joints if j.has_position] == ["b_Hip_01"]
    assert len(read.unanimated_joints) == 4  # 20 of its 24 bones are keyed
    # Blender plays the action (alone, without the NLA) as the clip moves the skeleton
    compat.assign(fox, action)
    fox.animation_data.use_nla = False
    # Run: frames 18.53 and 19.69 lie in its gap of keys (16 to 20.8)
    rows = [0, 5, 16, 17, frame_count - 1] if name == "Run" else [0, 6, 17]
    positions = joint_transforms(clip)[0][rows] @ file_axes().T
    order = [clip.skeleton.joint_index(pose_bone.name) for pose_bone in fox.pose.bones]
    blender = posed_heads(bpy_module, fox, read.frames[rows])
    np.testing.assert_allclose(positions[:, order], blender, atol=POSITION_TOLERANCE)
    assert np.ptp(blender, axis=0).max() > 10.0  # it does move

