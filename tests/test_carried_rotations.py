"""Rotations a clip carries (`Clip.joint_rotations`): made where a clip comes from matrices (a
blend's decode, the heading, the foot lock), taken by forward kinematics and the bake instead
of turning the Euler channels back into matrices, and always the channels' rotations."""

import numpy as np
import pytest

from conftest import mocap_dir, sample_files
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.method.blend import BlendSettings, blend_clips
from pca_blend.core.motion.clip import Clip, Joint, JointRotations, Skeleton
from pca_blend.core.motion.kinematics import joint_frames, local_rotations
from pca_blend.core.rotations.euler import euler_to_matrix
from pca_blend.core.rotations.so3 import geodesic_angle
from variants import gimbal_frame, gimbal_walk, turned, with_orders

ROTATIONS = ("Zrotation", "Xrotation", "Yrotation")
ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition") + ROTATIONS


def _chain(frames: int = 40, seed: int = 0) -> Clip:
    """Hips -> Thigh -> Shin, random rotations (ZXY)."""
    joints = (Joint("Hips", -1, np.zeros(3), ROOT_CHANNELS),
              Joint("Thigh", 0, np.array([1.0, -1.0, 0.0]), ROTATIONS),
              Joint("Shin", 1, np.array([0.0, -4.0, 0.0]), ROTATIONS, end_site=np.array([0.0, -4.0, 0.5])))
    motion = np.random.default_rng(seed).uniform(-np.pi, np.pi, (frames, 12))
    return Clip("chain", Skeleton(joints), 1 / 30, motion)


def _channel_rotations(clip: Clip, index: int) -> np.ndarray:
    columns = clip.skeleton.joint_rotation_columns(index)
    return euler_to_matrix(clip.motion[:, columns], clip.skeleton.joints[index].rotation_order)


def test_carried_rotations_go_with_the_same_motion_array_only():
    clip = _chain()
    carried = JointRotations({1: _channel_rotations(clip, 1)})
    carrying = clip.with_motion(clip.motion, joint_rotations=carried)
    assert carrying.known_rotations(1) is carried[1] and carrying.known_rotations(2) is None
    assert not carried[1].flags.writeable
    renamed = carrying.with_motion(carrying.motion, name="renamed")
    assert renamed.joint_rotations is carried  # the same channels: the same rotations
    assert carrying.with_motion(carrying.motion.copy()).joint_rotations is None  # other values: gone
    assert carrying.with_rotations(carrying.rotations).joint_rotations is None


def test_forward_kinematics_takes_the_carried_rotations_and_the_memo_keeps_the_two_apart():
    clip = _chain()
    # A carried rotation that is not the channels' (the identity for the thigh) shows which
    # one the kinematics took; a clip of the same motion array without it is computed apart.
    identity = np.broadcast_to(np.eye(3), (clip.frame_count, 3, 3))
    carrying = clip.with_motion(clip.motion, joint_rotations=JointRotations({1: identity}))
    from_channels = joint_frames(clip, [2])
    from_carried = joint_frames(carrying, [2])
    hips = from_channels[0][1]
    np.testing.assert_array_equal(from_carried[1][1], hips)  # hips' orientation times the identity
    assert np.abs(from_channels[1][1] - hips).max() > 0.1
    np.testing.assert_array_equal(joint_frames(clip, [2])[1][1], from_channels[1][1])
    assert local_rotations(carrying, 1) is carrying.known_rotations(1)
    np.testing.assert_array_equal(local_rotations(carrying, 1, carrying.motion), _channel_rotations(clip, 1))


def test_forward_kinematics_from_the_channels_own_rotations_agree_to_rounding():
    clip = _chain(seed=3)
    carried = JointRotations({i: _channel_rotations(clip, i) for i in range(3)})
    carrying = clip.with_motion(clip.motion, joint_rotations=carried)
    for (p, o), (q, r) in zip(joint_frames(clip).values(), joint_frames(carrying).values()):
        np.testing.assert_array_equal(p, q)  # the same matrices: the same products
        np.testing.assert_array_equal(o, r)


def _clips():
    a, b = (read_bvh(path) for path in sample_files())
    frame = gimbal_frame(a)
    cases = [("samples", a, b), ("turned 90", turned(a, 90.0), turned(b, 90.0)),
             ("orders", with_orders(a, {"Hips": "YXZ", "LeftUpLeg": "XYZ"}), with_orders(b, {"Hips": "YXZ",
                                                                                              "LeftUpLeg": "XYZ"})),
             ("gimbal spine", gimbal_walk(a, frame), gimbal_walk(b, frame))]
    folder = mocap_dir()
    if folder is not None and (folder / "131_01.bvh").is_file():
        cases.append(("CMU 131", read_bvh(folder / "131_01.bvh"), read_bvh(folder / "131_02.bvh")))
    return cases


SETTINGS = {
    "tangent": BlendSettings(),
    "euler": BlendSettings(space="euler"),
    "smoothed, eq13": BlendSettings(recipe="eq13", smooth_hz=6.0),
    "no lock, no clamp": BlendSettings(foot_lock=False, clamp_deg=None),
}


@pytest.mark.parametrize("setting", list(SETTINGS))
def test_every_rotation_a_blend_carries_is_its_channels_rotation(setting):
    for label, a, b in _clips():
        result = blend_clips(a, b, SETTINGS[setting], carry_rotations=True)
        if result.raw_clip is not result.clip:  # only the result's are kept (memory)
            assert result.raw_clip.joint_rotations is None
        for clip in (result.clip,):
            carried = clip.joint_rotations
            triples = [i for i, joint in enumerate(clip.skeleton.joints) if len(joint.rotation_order) == 3]
            assert carried is not None and set(carried) == set(triples), (label, setting)
            worst = max(float(geodesic_angle(carried[i], _channel_rotations(clip, i)).max()) for i in triples)
            assert worst < 1e-9, (label, setting, worst)


@pytest.mark.blender
def test_a_bake_from_carried_rotations_keys_what_a_bake_from_the_channels_keys(empty_blender):
    from helpers import fcurve_keys
    from pca_blend.blender import pipeline

    a, b = (read_bvh(path) for path in sample_files())
    result = blend_clips(turned(a, 90.0), turned(b, 90.0), BlendSettings(recipe="eq13"), carry_rotations=True).clip
    assert result.joint_rotations is not None
    channels_only = result.with_motion(result.motion.copy())
    assert channels_only.joint_rotations is None
    obj = pipeline.import_bvh(empty_blender.context, str(sample_files()[1]))
    carried_keys = fcurve_keys(pipeline.bake_result(empty_blender.context, obj, result))
    channel_keys = fcurve_keys(pipeline.bake_result(empty_blender.context, obj, channels_only))
    assert carried_keys.keys() == channel_keys.keys()
    worst = max(float(np.abs(carried_keys[k] - channel_keys[k]).max()) for k in carried_keys)
    assert worst < 1e-5  # float32 keys: the same rotations to rounding (in radians and file units)


def test_a_blend_lets_go_of_the_rotations_unless_asked_to_keep_them():
    a, b = (read_bvh(path) for path in sample_files())
    result = blend_clips(a, b, BlendSettings())
    assert result.clip.joint_rotations is None and result.raw_clip.joint_rotations is None
    assert result.cleanup.foot_lock.clip.joint_rotations is None
    kept = blend_clips(a, b, BlendSettings(), carry_rotations=True)
    np.testing.assert_array_equal(kept.clip.motion, result.clip.motion)  # the same blend either way
    untouched = blend_clips(a, b, BlendSettings(foot_lock=False, clamp_deg=None))  # no step changes the blend
    assert untouched.clip is untouched.raw_clip and untouched.clip.joint_rotations is None
