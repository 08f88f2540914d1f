"""The whole blend on skeletons from elsewhere: a still top joint above the walking hips, Z-up
files, four legs, feet named by the user."""

import numpy as np
import pytest

from conftest import SAMPLE_DIR
from helpers import max_rotation_difference_deg
from pca_blend.core.errors import PcaBlendError
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.method.blend import BlendSettings, blend_clips
from pca_blend.core.method.figures import blend_figures
from helpers import joint_positions
from pca_blend.core.rotations.euler import axis_rotation, euler_to_matrix, matrix_to_euler
from skeleton_shapes import TO_Z_UP, quadruped_walk, with_still_top, z_up_clip
from variants import turned

RECIPES = ("eq9", "eq10", "eq11", "eq12", "eq13")


@pytest.fixture(scope="module")
def samples():
    return read_bvh(SAMPLE_DIR / "walk_a.bvh"), read_bvh(SAMPLE_DIR / "walk_b.bvh")


@pytest.fixture(scope="module")
def still_top(samples):
    return tuple(with_still_top(clip) for clip in samples)


def _with_turned_top(clip, degrees):
    """The still top joint itself turned by a constant about the vertical (its child walks on)."""
    motion = clip.motion.copy()
    columns = clip.skeleton.joint_rotation_columns(0)
    order = clip.skeleton.joints[0].rotation_order
    motion[:, columns] = matrix_to_euler(axis_rotation(np.full(clip.frame_count, np.radians(degrees)), "Y")
                                         @ euler_to_matrix(motion[:, columns], order), order)
    return clip.with_motion(motion)


def test_the_motion_root_is_the_walking_child_of_a_still_top_joint(still_top):
    result = blend_clips(*still_top, BlendSettings(foot_lock=False))
    assert result.pair.motion_root == "Hips" and result.pair.facing.root == "Hips"


@pytest.mark.parametrize("recipe", RECIPES)
@pytest.mark.parametrize("top_turn", [0.0, 30.0])
def test_turning_the_other_clips_motion_root_changes_the_result_by_at_most_a_hundredth_degree(still_top, recipe,
                                                                                              top_turn):
    a, b = (_with_turned_top(clip, top_turn) for clip in still_top)
    settings = BlendSettings(recipe=recipe)
    straight = blend_clips(a, b, settings).clip
    across = blend_clips(turned(a, 90.0, joint="Hips"), b, settings).clip
    assert max_rotation_difference_deg(straight, across) <= 0.01


def test_a_still_top_joint_blends_as_the_plain_skeleton_does(samples, still_top):
    plain = blend_clips(*samples, BlendSettings(recipe="eq11"))
    topped = blend_clips(*still_top, BlendSettings(recipe="eq11"))
    np.testing.assert_allclose(joint_positions(topped.clip)[:, 1:], joint_positions(plain.clip), atol=1e-6)


@pytest.mark.parametrize("recipe", ["eq11", "eq13"])
def test_a_z_up_pair_blends_as_its_y_up_original_turned(samples, recipe):
    settings = BlendSettings(recipe=recipe)
    y_up = blend_clips(*samples, settings)
    z_up = blend_clips(*(z_up_clip(clip) for clip in samples), settings)
    assert z_up.pair.up == "z" and y_up.pair.up == "y"
    assert z_up.n_components == y_up.n_components
    expected = joint_positions(y_up.clip) @ TO_Z_UP.T
    scale = np.abs(expected).max()
    np.testing.assert_allclose(joint_positions(z_up.clip), expected, atol=1e-6 * scale)


def test_up_given_overrides_the_skeleton(samples):
    result = blend_clips(*samples, BlendSettings(up="y", foot_lock=False))
    assert result.pair.up == "y"
    with pytest.raises(PcaBlendError, match="up axis"):
        blend_clips(*samples, BlendSettings(up="x"))


def test_feet_named_by_the_user_are_the_ones_locked(samples):
    result = blend_clips(*samples, BlendSettings(feet=("LeftFoot", "RightFoot")))
    names = [result.pair.base_clip.skeleton.joints[foot.ankle].name for foot in result.cleanup.feet]
    assert names == ["LeftFoot", "RightFoot"]
    with pytest.raises(PcaBlendError, match="LeftHeel"):
        blend_clips(*samples, BlendSettings(feet=("LeftHeel", "RightFoot")))


def test_a_quadruped_locks_all_four_feet():
    walk = quadruped_walk(frame_rate=60.0).clip
    other = quadruped_walk(frame_rate=50.0, cycles=3).clip
    result = blend_clips(other, walk, BlendSettings(recipe="eq11"))
    assert len(result.cleanup.feet) == 4 and result.cleanup.contacts.shape == (walk.frame_count, 4)
    figures = blend_figures(result)
    skate = figures["foot_skate"]
    assert skate["result_leg_lengths_per_s"] <= 1.2 * skate["base_leg_lengths_per_s"] + 0.02
    assert figures["pops"]["count"] == 0


def test_a_skeleton_without_feet_blends_with_a_note_that_the_gait_stages_were_skipped():
    from test_blend import walk  # a four-joint skeleton: no legs to stand on

    result = blend_clips(walk(120, 1, name="a"), walk(90, 2, name="b"), BlendSettings())
    assert result.pair.base_gait is None and result.cleanup.foot_lock is None
    assert any("foot lock" in note and "skipped" in note for note in result.notes)
    assert result.pair.pairing.mode == "resample" and result.pair.pairing.warnings
