"""The core pipeline on plain clips: pairing, branches, the base clip and the frame count."""

import numpy as np
import pytest

from pca_blend.core.method.blend import BlendSettings, blend_clips, prepare_pair
from pca_blend.core.motion.clip import Clip, Joint, Skeleton
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.errors import PcaBlendError

ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
ROTATIONS = ("Zrotation", "Xrotation", "Yrotation")


def skeleton(names=("Hips", "Spine", "Head", "LeftLeg"), orders=None, offsets_scale=1.0):
    orders = orders or {}
    joints = []
    for index, name in enumerate(names):
        channels = ROOT_CHANNELS if index == 0 else tuple(f"{a}rotation" for a in orders.get(name, "ZXY"))
        joints.append(Joint(name, index - 1 if index else -1, np.array([0.0, 10.0 * offsets_scale, 0.0]), channels))
    return Skeleton(tuple(joints))


def walk(frame_count, seed, skel=None, frame_time=1 / 60, name="clip"):
    """A smooth, seeded motion: every channel a few harmonics, the root moving forward."""
    skel = skel or skeleton()
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 2.0 * np.pi * 3, frame_count)[:, None]
    motion = np.zeros((frame_count, skel.channel_count))
    k = skel.channel_count
    motion[:] = rng.normal(0, 0.4, k) * np.sin(t + rng.uniform(0, 6, k)) + rng.normal(0, 0.2, k) * np.sin(2 * t)
    motion[:, 2] = np.linspace(0, 300, frame_count)  # root Z position: forward
    motion[:, 1] = 90 + 2 * np.sin(2 * t[:, 0])
    return Clip(name, skel, frame_time, motion, source=f"{name}.bvh")


def test_the_result_keeps_the_base_clips_timeline_root_path_and_hierarchy():
    a, b = walk(120, 1, name="a"), walk(90, 2, frame_time=1 / 30, name="b", skel=skeleton(offsets_scale=1.3))
    result = blend_clips(a, b, BlendSettings(recipe="eq11", n_components=3))
    assert result.clip.frame_count == b.frame_count and result.clip.frame_time == b.frame_time
    assert result.clip.skeleton is b.skeleton
    position = b.skeleton.position_columns()
    np.testing.assert_array_equal(result.clip.motion[:, position], b.motion[:, position])
    assert result.name == "a+b eq11 n=3"


def test_eq9s_name_has_no_n_since_n_plays_no_part_in_it():
    a, b = walk(120, 1, name="a"), walk(90, 2, name="b")
    assert blend_clips(a, b, BlendSettings(recipe="eq9", n_components=3)).name == "a+b eq9"
    assert blend_clips(a, b, BlendSettings(recipe="eq10", n_components=3)).name == "a+b eq10 n=3"


def test_a_custom_recipe_is_named_by_its_formula_shortened():
    from pca_blend.core.method.blend import RECIPE_NAME_CHARACTERS

    a, b = walk(120, 1, name="a"), walk(90, 2, name="b")
    assert blend_clips(a, b, BlendSettings(recipe="0.5*(A + B)", n_components=3)).name == "a+b 0.5*A+0.5*B"
    assert blend_clips(a, b, BlendSettings(recipe="A.top + 0.25 * B.rest - mean",
                                           n_components=2)).name == "a+b A.top+0.25*B.rest-mean n=2"
    long = "0.125*A.top + 0.25*A.rest + 0.375*B.top + 0.5*B.rest - 0.75*mean"
    name = blend_clips(a, b, BlendSettings(recipe=long, n_components=2)).name
    label = name.removeprefix("a+b ").removesuffix(" n=2")
    assert len(label) == RECIPE_NAME_CHARACTERS and label.endswith("…") and label.startswith("0.125*A.top+0.25*A.rest+")


def test_base_a_keeps_clip_as_timeline_instead():
    a, b = walk(120, 1, name="a"), walk(90, 2, name="b")
    result = blend_clips(a, b, BlendSettings(base="a", n_components=2))
    assert result.clip.frame_count == 120
    np.testing.assert_array_equal(result.clip.motion[:, :3], a.motion[:, :3])


def test_frames_sets_only_the_resolution_of_the_analysis():
    a, b = walk(120, 1), walk(90, 2)
    result = blend_clips(a, b, BlendSettings(frame_count=45, n_components=2))
    assert result.pair.frame_count == 45
    assert result.clip.frame_count == 90


def test_eq13_with_zero_components_gives_clip_a_on_a_shared_timeline():
    a, b = walk(100, 1), walk(100, 2)
    result = blend_clips(a, b, BlendSettings(recipe="eq13", n_components=0, align_facing=False))
    np.testing.assert_allclose(result.clip.rotations, a.rotations, atol=1e-9)


def test_eq11_with_all_components_gives_clip_a_and_eq12_gives_clip_b():
    a, b = walk(100, 1), walk(100, 2)
    k = a.rotations.shape[1]
    np.testing.assert_allclose(blend_clips(a, b, BlendSettings(recipe="eq11", n_components=k,
                                                                        align_facing=False)).clip.rotations,
                               a.rotations, atol=1e-9)
    np.testing.assert_allclose(blend_clips(a, b, BlendSettings(recipe="eq12", n_components=k,
                                                                        align_facing=False)).clip.rotations,
                               b.rotations, atol=1e-9)


def test_a_joint_at_plus_179_in_a_and_minus_179_in_b_is_two_degrees_apart():
    a, b = walk(100, 1), walk(100, 2)
    column = a.skeleton.rotation_columns()[4]
    a.motion[:, column] = np.radians(179.0)
    b.motion[:, column] = np.radians(-179.0)
    pair = prepare_pair(a, b, align_facing=False, space="euler")
    k = list(a.skeleton.rotation_columns()).index(column)
    assert np.degrees(pair.fit_a[:, k] - pair.fit_b[:, k]) == pytest.approx(np.full(100, -2.0))
    result = blend_clips(a, b, BlendSettings(recipe="A.top + B.rest - mean", n_components=2, align_facing=False,
                                             space="euler"))
    wrapped = (np.degrees(result.clip.motion[:, column]) + 180) % 360 - 180
    assert np.all(np.abs(np.abs(wrapped) - 180) < 1.01)  # stays between the two, near ±180°


def test_clips_wrapped_along_time_are_unwrapped_before_the_analysis():
    a, b = walk(100, 1), walk(100, 2)
    column = a.skeleton.rotation_columns()[2]
    smooth = np.linspace(np.radians(150), np.radians(210), 100)
    a.motion[:, column] = (smooth + np.pi) % (2 * np.pi) - np.pi  # jumps from +180 to -180
    b.motion[:, column] = smooth
    pair = prepare_pair(a, b, align_facing=False, space="euler")
    k = list(a.skeleton.rotation_columns()).index(column)
    np.testing.assert_allclose(pair.fit_a[:, k], pair.fit_b[:, k], atol=1e-12)


def test_joints_are_matched_by_name_when_the_files_list_them_in_another_order():
    names = ("Hips", "Spine", "Head", "LeftLeg")
    a = walk(80, 1, skeleton(names))
    reordered = skeleton(("Hips", "LeftLeg", "Spine", "Head"))
    # The same motion as A, with B's columns listing the joints in another order.
    by_label = {label: a.motion[:, i] for i, label in enumerate(a.skeleton.channel_labels())}
    b = Clip("b", reordered, a.frame_time, np.stack([by_label[l] for l in reordered.channel_labels()], axis=1))
    result = blend_clips(a, b, BlendSettings(recipe="eq9", n_components=0, align_facing=False, space="euler",
                                                        clamp_deg=None))
    expected = {label: 2 * by_label[label] for label in a.skeleton.channel_labels()}
    for i, label in enumerate(reordered.channel_labels()):
        if label.endswith("rotation"):
            np.testing.assert_allclose(result.clip.motion[:, i], expected[label], atol=1e-12)


def test_a_joint_missing_from_b_is_named():
    a = walk(50, 1)
    b = walk(50, 2, skeleton(("Hips", "Spine", "Head", "RightLeg")))
    with pytest.raises(PcaBlendError, match="joint 'LeftLeg' is in A but not in B"):
        blend_clips(a, b)


def test_a_rotation_order_mismatch_is_named():
    a = walk(50, 1)
    b = walk(50, 2, skeleton(orders={"Spine": "ZYX"}))
    with pytest.raises(PcaBlendError, match="joint 'Spine' rotates ZXY in A but ZYX in B"):
        blend_clips(a, b)


def test_a_clip_without_frames_is_rejected_by_name():
    a = walk(50, 1)
    empty = Clip("empty", a.skeleton, a.frame_time, np.zeros((0, a.skeleton.channel_count)), source="empty.bvh")
    with pytest.raises(PcaBlendError, match=r"empty.bvh\) has 0 frames"):
        blend_clips(a, empty)


def test_a_clip_of_one_frame_is_rejected_by_name():
    a = walk(50, 1)
    still = Clip("still", a.skeleton, a.frame_time, a.motion[:1], source="still.bvh")
    with pytest.raises(PcaBlendError, match=r"still.bvh\) has 1 frame; a blend needs at least 2"):
        blend_clips(still, a)


def test_n_and_sigma_cannot_both_be_given():
    with pytest.raises(PcaBlendError, match="either n or"):
        blend_clips(walk(50, 1), walk(50, 2), BlendSettings(n_components=2, sigma=0.5))


def test_the_default_picks_n_from_sigma_ninety_percent():
    result = blend_clips(walk(80, 1), walk(70, 2))
    sigma = result.analysis.sigma
    assert sigma[result.n_components] >= 0.9 - 1e-12 > sigma[result.n_components - 1]
    assert result.sigma == sigma[result.n_components]


def _flipped(clip, joint, frame, degrees=180.0):
    """The clip with one joint turned by ``degrees`` about its X axis on one frame only."""
    from pca_blend.core.rotations.euler import axis_rotation, euler_to_matrix, matrix_to_euler

    index = clip.skeleton.joint_index(joint)
    columns = clip.skeleton.joint_rotation_columns(index)
    order = clip.skeleton.joints[index].rotation_order
    motion = clip.motion.copy()
    rotation = euler_to_matrix(motion[frame, columns], order) @ axis_rotation(np.radians(degrees), "X")
    motion[frame, columns] = matrix_to_euler(rotation, order)
    return clip.with_motion(motion)


def test_a_toe_that_flips_for_one_frame_is_repaired_for_the_analysis_and_reported():
    from conftest import SAMPLE_DIR
    from helpers import max_rotation_difference_deg

    a, b = read_bvh(SAMPLE_DIR / "walk_a.bvh"), read_bvh(SAMPLE_DIR / "walk_b.bvh")
    glitched = _flipped(b, "RightToeBase", 100)
    settings = BlendSettings(recipe="eq11", foot_lock=False)
    clean = blend_clips(a, b, settings)
    result = blend_clips(a, glitched, settings)
    assert result.pair.input_spikes == ({"clip": "B", "joint": "RightToeBase", "frames": [100]},)
    assert any("RightToeBase" in note and "100" in note for note in result.notes)
    # The PCA never sees the flip, so it spreads into no other joint.
    assert max_rotation_difference_deg(result.clip, clean.clip) < 1.0
    unrepaired = max_rotation_difference_deg(glitched, b)
    assert unrepaired > 170.0


def test_clips_without_glitches_report_no_spikes():
    from conftest import SAMPLE_DIR

    a, b = read_bvh(SAMPLE_DIR / "walk_a.bvh"), read_bvh(SAMPLE_DIR / "walk_b.bvh")
    assert blend_clips(a, b, BlendSettings(foot_lock=False)).pair.input_spikes == ()


def _rotations_of(clip, name):
    from pca_blend.core.rotations.euler import euler_to_matrix

    index = clip.skeleton.joint_index(name)
    return euler_to_matrix(clip.motion[:, clip.skeleton.joint_rotation_columns(index)],
                           clip.skeleton.joints[index].rotation_order)


@pytest.mark.parametrize("space", ["tangent", "euler"])
def test_a_joint_only_one_source_animates_keeps_that_ones_motion(space):
    """B's source leaves Head unanimated (at rest, all zeros): with `still`, an even mix of A
    and B carries A's Head exactly, where without it the Head would move half as far."""
    from pca_blend.core.rotations.so3 import geodesic_angle

    a = walk(120, 1, name="a")
    b = walk(100, 2, name="b")
    head = b.skeleton.joint_index("Head")
    motion = b.motion.copy()
    motion[:, b.skeleton.joint_rotation_columns(head)] = 0.0
    b = b.with_motion(motion)
    settings = BlendSettings(recipe="0.5*A + 0.5*B", n_components=3, base="a", space=space, foot_lock=False,
                             clamp_deg=None)
    kept = blend_clips(a, b, settings, still=((), ("Head",)))
    pair = kept.pair
    columns = [k for k, label in enumerate(pair.layout.labels) if label.startswith("Head.")]
    np.testing.assert_allclose(pair.b_on_base[:, columns], pair.a_on_base[:, columns], atol=1e-12)
    np.testing.assert_allclose(pair.fit_b[:, columns], pair.fit_a[:, columns], atol=1e-12)
    error = geodesic_angle(_rotations_of(kept.clip, "Head"), _rotations_of(a, "Head"))
    assert np.degrees(error).max() < 1e-6
    halved = blend_clips(a, b, settings)
    assert np.degrees(geodesic_angle(_rotations_of(halved.clip, "Head"), _rotations_of(a, "Head"))).max() > 5
    # Other joints are untouched by it, and a joint both leave still stays at rest.
    np.testing.assert_allclose(halved.clip.motion[:, 3:6], kept.clip.motion[:, 3:6], atol=1e-9)
    both = blend_clips(a, b.with_motion(motion), settings, still=(("Head",), ("Head",)))
    np.testing.assert_allclose(both.pair.a_on_base[:, columns], halved.pair.a_on_base[:, columns], atol=1e-12)
