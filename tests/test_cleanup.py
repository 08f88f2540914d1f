"""Clean-up through the pipeline: joint limits, smoothing and the report's before/after figures."""

import numpy as np
import pytest

from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.method.blend import BlendSettings, blend_clips
from pca_blend.core.method.figures import blend_figures
from pca_blend.core.method.pair import analysed_poses, rows_columns


@pytest.fixture(scope="module")
def walks():
    return read_bvh("sample_bvh/walk_a.bvh"), read_bvh("sample_bvh/walk_b.bvh")


def count_outside(values, a, b, widen_deg):
    """eq9's values outside the inputs' widened range, counted one by one."""
    widen = np.radians(widen_deg)
    count = 0
    for channel in range(values.shape[1]):
        low = min(a[:, channel].min(), b[:, channel].min()) - widen
        high = max(a[:, channel].max(), b[:, channel].max()) + widen
        for value in values[:, channel]:
            if value < low or value > high:
                count += 1
    return count


def channels_on_a_branch(a, b):
    """Both files' rotation channels in radians, unwrapped by numpy, B's moved by whole turns
    onto A's branch: computed here from the clips alone, not from the pipeline's arrays."""
    turn = 2 * np.pi
    a_channels = np.unwrap(a.rotations, axis=0)
    b_channels = np.unwrap(b.rotations, axis=0)  # the samples list their joints in one order
    shift = turn * np.round((a_channels.mean(axis=0) - b_channels.mean(axis=0)) / turn)
    return a_channels, b_channels + shift, shift


@pytest.mark.parametrize("widen", [0.0, 2.0, 10.0])
def test_the_clamp_count_matches_an_independent_count_of_eq9s_values_outside_the_inputs_range(walks, widen):
    a, b = walks
    settings = dict(recipe="eq9", n_components=3, foot_lock=False, align_facing=False, space="euler")
    raw = blend_clips(a, b, BlendSettings(**settings, clamp_deg=None)).clip  # base B: its channels, on B's own branch
    a_channels, b_channels, shift = channels_on_a_branch(a, b)
    eq9 = raw.rotations + shift
    expected = count_outside(eq9, a_channels, b_channels, widen)
    assert expected > 0
    result = blend_clips(a, b, BlendSettings(**settings, clamp_deg=widen))
    assert result.cleanup.clamp_held == expected
    assert blend_figures(result)["cleanup"]["clamp_held"] == expected


def test_a_clamped_euler_result_stays_inside_the_inputs_widened_range(walks):
    a, b = walks
    result = blend_clips(a, b, BlendSettings(recipe="eq9", n_components=3, clamp_deg=5.0, foot_lock=False,
                                             align_facing=False, space="euler"))
    a_channels, b_channels, shift = channels_on_a_branch(a, b)
    low = np.minimum(a_channels.min(axis=0), b_channels.min(axis=0)) - np.radians(5.0)
    high = np.maximum(a_channels.max(axis=0), b_channels.max(axis=0)) + np.radians(5.0)
    rotations = result.clip.rotations + shift
    assert np.all(rotations >= low - 1e-9) and np.all(rotations <= high + 1e-9)


def test_a_clamped_tangent_result_stays_inside_each_joints_principal_box(walks):
    a, b = walks
    result = blend_clips(a, b, BlendSettings(recipe="eq9", n_components=3, clamp_deg=5.0, foot_lock=False))
    pair = result.pair
    basis = pair.space.limit_basis(pair.a_all, pair.b_all)
    inputs = basis.coordinates(np.concatenate([pair.a_all, pair.b_all]))
    low, high = inputs.min(axis=0) - np.radians(5.0), inputs.max(axis=0) + np.radians(5.0)
    cleaned = pair.space.encode(analysed_poses(pair, result.clip))
    projected = basis.coordinates(cleaned)
    assert result.cleanup.clamp_held > 0
    assert np.all(projected >= low - 1e-9) and np.all(projected <= high + 1e-9)


def test_smoothing_lowers_the_jerk_and_the_report_gives_both(walks):
    a, b = walks
    result = blend_clips(a, b, BlendSettings(recipe="eq9", n_components=3, smooth_hz=3.0, foot_lock=False))
    cleanup = blend_figures(result)["cleanup"]
    assert cleanup["smooth_hz"] == 3.0
    assert 0 < cleanup["jerk_after"] < 0.5 * cleanup["jerk_before"]


def test_without_clean_up_the_result_is_the_raw_blend(walks):
    a, b = walks
    result = blend_clips(a, b, BlendSettings(n_components=3, foot_lock=False, clamp_deg=None))
    np.testing.assert_array_equal(result.clip.motion, result.raw_clip.motion)
    figures = blend_figures(result)
    assert figures["raw"]["geodesic_to_a_deg"] == figures["geodesic_to_a_deg"]


def test_a_cut_off_above_the_nyquist_frequency_is_refused_naming_the_rate(walks):
    a, b = walks
    from pca_blend.core.errors import PcaBlendError

    with pytest.raises(PcaBlendError, match="Nyquist|half|frame rate|fps"):
        blend_clips(a, b, BlendSettings(smooth_hz=40.0, foot_lock=False))  # B runs at 60 fps


def one_axis_knees(path):
    """The sample with knees that bend about X only: a legal layout the two-bone IK cannot write."""
    from dataclasses import replace

    from pca_blend.core.motion.clip import Skeleton

    clip = read_bvh(path)
    joints, keep = [], []
    for index, joint in enumerate(clip.skeleton.joints):
        columns = clip.skeleton.channel_columns(index)
        if joint.name in ("LeftLeg", "RightLeg"):
            keep += [c for c, channel in zip(columns, joint.channels) if channel == "Xrotation"]
            joints.append(replace(joint, channels=("Xrotation",)))
        else:
            keep += columns
            joints.append(joint)
    return clip.with_motion(clip.motion[:, keep], skeleton=Skeleton(tuple(joints)))


def test_legs_the_ik_cannot_turn_are_left_unlocked_with_a_note_not_an_error():
    a, b = one_axis_knees("sample_bvh/walk_a.bvh"), one_axis_knees("sample_bvh/walk_b.bvh")
    result = blend_clips(a, b, BlendSettings(n_components=3))
    notes = result.cleanup.notes
    assert result.cleanup.foot_lock is None and len(notes) == 1 and "LeftLeg" in notes[0]
    assert np.isfinite(result.clip.motion).all()


def test_a_value_held_on_a_bound_and_taken_round_is_on_it_not_outside():
    from pca_blend.core.cleanup.limits import ROUND_OFF, clamp_to_inputs

    inputs = np.array([[0.0, -1.0], [1.0, 1.0]])
    values = np.array([[1.0 + 1e-12, 0.5], [-1e-12, 1.0 + 1e-6]])
    assert clamp_to_inputs(values, inputs, inputs, 0.0).held == 3
    again = clamp_to_inputs(values, inputs, inputs, 0.0, tolerance=ROUND_OFF)
    assert again.held == 1 and again.values[0, 0] == values[0, 0] and again.values[1, 1] == 1.0


def test_after_the_foot_lock_the_limits_hold_only_what_the_lock_wrote(walks, monkeypatch):
    """Joints the lock leaves alone come back from the clip as they were held: none is held again."""
    import pca_blend.core.cleanup.limits as limits

    held = []
    real = limits.clamp_to_inputs
    monkeypatch.setattr(limits, "clamp_to_inputs", lambda *a, **k: held.append(real(*a, **k)) or held[-1])
    a, b = walks
    result = blend_clips(a, b, BlendSettings(recipe="eq9", n_components=3))
    assert result.cleanup.foot_lock is not None and len(held) == 2 and held[0].held > 0
    legs = {j for foot in result.cleanup.feet for j in (foot.hip, foot.knee, foot.ankle)}
    labels = result.pair.channel_labels
    columns = rows_columns(result.pair, sorted(legs))  # the second pass holds these channels alone
    assert held[1].values.shape[1] == len(columns)
    joints = {labels[columns[c]].rsplit(".", 1)[0] for c in np.flatnonzero(held[1].per_channel)}
    names = {result.clip.skeleton.joints[j].name for j in legs}
    assert joints <= names, joints - names
    assert result.cleanup.clamp_held_after_lock == held[1].held


@pytest.mark.parametrize("space", ["euler", "tangent"])
def test_joints_the_lock_leaves_alone_keep_what_the_first_hold_made_of_them(mocap, space):
    """Their rows are not read back off the clip: in the Euler space CMU 131's right thumb spins
    through gimbal lock, and its channels in the clip lie on another branch than its rows."""
    from pca_blend.core.cleanup.footlock import turned_joints
    from pca_blend.core.cleanup.limits import clamp_to_inputs
    from pca_blend.core.cleanup.steps import DEFAULT_CLAMP_DEG
    from pca_blend.core.method.pair import result_clip

    result = blend_clips(read_bvh(mocap / "131_01.bvh"), read_bvh(mocap / "131_02.bvh"), BlendSettings(space=space))
    pair = result.pair
    held = clamp_to_inputs(result.rows, pair.a_all, pair.b_all, DEFAULT_CLAMP_DEG,
                           pair.space.limit_basis(pair.a_all, pair.b_all)).values
    first = result_clip(pair, held, result.name)
    skeleton = result.clip.skeleton
    turned = {column for joint in turned_joints(result.cleanup.feet)
              for column in skeleton.joint_rotation_columns(joint)}
    alone = [column for column in skeleton.rotation_columns() if column not in turned]
    assert result.cleanup.clamp_held_after_lock > 0
    np.testing.assert_array_equal(result.clip.motion[:, alone], first.motion[:, alone])
