"""Any rig's actions read as clips and clips baked back, on armatures made in the test.

Rigs vary in rotation mode (quaternion, axis-angle, Euler orders, mixed), bone rolls, rest
pose and name prefix; motions are keyed through Blender's own API (`rig_fixtures`), so the
checks do not lean on pca_blend's own maths: the keyed rotations come back in the file
convention, the clip's forward kinematics put every joint where Blender poses the bone head,
a bake read back is the clip.
"""

import numpy as np
import pytest

from helpers import max_rotation_difference_deg
from rig_fixtures import (BONE_NAMES, FRAMES, MIXED, POSITION_TOLERANCE, ROOT, ROTATION_TOLERANCE_DEG, RigSpec,
                          key_motion, make_motion, make_rig, posed_heads)
from pca_blend.core.errors import PcaBlendError
from pca_blend.core.motion.kinematics import joint_transforms
from pca_blend.core.motion.skeletons import check_same_layout, conformed
from pca_blend.core.rotations.euler import euler_to_matrix
from pca_blend.core.rotations.so3 import geodesic_angle

pytestmark = pytest.mark.blender

SPECS = {
    "quaternion": RigSpec(modes="QUATERNION"),
    "axis-angle": RigSpec(modes="AXIS_ANGLE", roll_seed=4),
    "euler XYZ, rolled": RigSpec(modes="XYZ", roll_seed=1),
    "euler ZXY, A-pose": RigSpec(modes="ZXY", a_pose=True),
    "mixed, rolled, A-pose, mixamorig": RigSpec(modes=MIXED, roll_seed=2, a_pose=True, prefix="mixamorig:"),
    "mixed, DEF-": RigSpec(modes=MIXED, prefix="DEF-"),
}


def _spec_params():
    return [pytest.param(spec, id=label) for label, spec in SPECS.items()]


def clip_rotations(clip, joint_name):
    """(F, 3, 3) a joint's local rotations from its Euler channels (file order)."""
    skeleton = clip.skeleton
    index = skeleton.joint_index(joint_name)
    return euler_to_matrix(clip.motion[:, skeleton.joint_rotation_columns(index)],
                           skeleton.joints[index].rotation_order)


def root_positions(clip, joint_name):
    skeleton = clip.skeleton
    index = skeleton.joint_index(joint_name)
    joint = skeleton.joints[index]
    columns = [c for c, ch in zip(skeleton.channel_columns(index), joint.channels) if ch.endswith("position")]
    return clip.motion[:, columns]


def worst_rotation_error_deg(clip, motion, prefix=""):
    return max(float(np.degrees(geodesic_angle(clip_rotations(clip, prefix + name), rotations)).max())
               for name, rotations in motion.rotations.items())


def assert_reads_the_motion(clip, motion, prefix=""):
    assert worst_rotation_error_deg(clip, motion, prefix) < ROTATION_TOLERANCE_DEG
    np.testing.assert_allclose(root_positions(clip, prefix + ROOT), motion.root_positions, atol=POSITION_TOLERANCE)


def axes():
    from pca_blend.blender.rigs import file_axes

    return file_axes()


def assert_moves_as_blender_poses(bpy, obj, clip, clip_frames, frames):
    """The clip's forward kinematics put each joint where Blender's evaluated pose has the
    head, at `frames` (some of `clip_frames`, the action frames of the clip's frames)."""
    rows = [int(np.argmin(np.abs(np.asarray(clip_frames) - frame))) for frame in frames]
    np.testing.assert_allclose(np.asarray(clip_frames)[rows], frames, atol=1e-9)
    positions = joint_transforms(clip)[0][rows]  # (F, J, 3) file axes
    blender = posed_heads(bpy, obj, frames)
    order = [clip.skeleton.joint_index(pose_bone.name) for pose_bone in obj.pose.bones]
    np.testing.assert_allclose(positions[:, order] @ axes().T, blender, atol=POSITION_TOLERANCE)


@pytest.fixture
def blender(empty_blender):
    empty_blender.context.scene.render.fps = 24
    empty_blender.context.scene.render.fps_base = 1.0
    return empty_blender


# --- the skeleton of any armature ---------------------------------------------------------

def test_an_armatures_skeleton_lists_bones_parents_first_with_head_offsets_and_tail_end_sites(blender):
    from pca_blend.blender import rigs

    spec = RigSpec(modes=MIXED, roll_seed=3, prefix="mixamorig:")
    obj = make_rig(blender, spec)
    action = key_motion(blender, obj, spec, make_motion(4, seed=1), "walk", range(1, 5))
    skeleton = rigs.armature_skeleton(obj, [action])
    names = skeleton.joint_names
    assert sorted(names) == sorted(spec.prefix + n for n in BONE_NAMES)
    inverse = axes().T
    for index, joint in enumerate(skeleton.joints):
        bone = obj.data.bones[joint.name]
        if bone.parent is None:
            assert joint.parent == -1
            np.testing.assert_allclose(joint.offset, inverse @ np.array(bone.head_local), atol=1e-7)
        else:
            assert names[joint.parent] == bone.parent.name and joint.parent < index
            np.testing.assert_allclose(joint.offset, inverse @ (np.array(bone.head_local)
                                                                 - np.array(bone.parent.head_local)), atol=1e-7)
        if bone.children:
            assert joint.end_site is None
        else:
            np.testing.assert_allclose(joint.end_site, inverse @ (np.array(bone.tail_local)
                                                                   - np.array(bone.head_local)), atol=1e-7)
        mode = obj.pose.bones[joint.name].rotation_mode
        assert joint.rotation_order == (mode[::-1] if len(mode) == 3 else "ZXY")
        assert joint.has_position == (joint.name == spec.prefix + ROOT)  # only the hips' location is keyed
    # Y up in the file's axes: the head is above the feet
    rest = {name: p for name, p in zip(names, _rest_positions(skeleton))}
    assert rest["mixamorig:Head"][1] > rest["mixamorig:LeftFoot"][1] + 1.0


def _rest_positions(skeleton):
    from pca_blend.core.motion.rest import rest_positions

    return rest_positions(skeleton)


def test_a_pca_blend_import_keeps_its_files_layout_and_frame_time(blender, samples):
    from pca_blend.blender import channels, compat, pipeline
    from pca_blend.core.io.bvh import read_bvh

    expected = read_bvh(samples[0])
    obj = pipeline.import_bvh(blender.context, str(samples[0]))
    action = compat.assigned_action(obj)
    compat.assign_new_action(obj, "something else")  # read the file's action without it being assigned
    read = channels.read_action(obj, action)
    assert read.clip.skeleton.channel_labels() == expected.skeleton.channel_labels()
    for joint, expected_joint in zip(read.clip.skeleton.joints, expected.skeleton.joints):
        np.testing.assert_array_equal(joint.offset, expected_joint.offset)
    assert read.clip.frame_time == pytest.approx(expected.frame_time)
    assert read.unanimated_joints == ()
    errors = [np.degrees(geodesic_angle(clip_rotations(read.clip, j.name), clip_rotations(expected, j.name))).max()
              for j in expected.skeleton.joints if len(j.rotation_order) == 3]
    assert max(errors) < ROTATION_TOLERANCE_DEG


# --- reading ------------------------------------------------------------------------------

@pytest.mark.parametrize("spec", _spec_params())
def test_reading_gives_back_the_keyed_rotations_in_file_convention(blender, spec):
    from pca_blend.blender import channels

    obj = make_rig(blender, spec)
    motion = make_motion(FRAMES, seed=7)
    action = key_motion(blender, obj, spec, motion, "walk", range(1, FRAMES + 1))
    read = channels.read_action(obj, action)
    assert_reads_the_motion(read.clip, motion, spec.prefix)
    np.testing.assert_array_equal(read.frames, np.arange(1, FRAMES + 1))
    assert read.clip.frame_time == pytest.approx(1 / 24)
    assert read.clip.name == "walk" and read.unanimated_joints == ()


@pytest.mark.parametrize("spec", [SPECS["mixed, rolled, A-pose, mixamorig"], SPECS["axis-angle"]],
                         ids=["mixed", "axis-angle"])
def test_the_clip_puts_every_joint_where_blender_poses_the_bone(blender, spec):
    from pca_blend.blender import channels

    obj = make_rig(blender, spec)
    action = key_motion(blender, obj, spec, make_motion(FRAMES, seed=8), "walk", range(1, FRAMES + 1))
    read = channels.read_action(obj, action)
    assert_moves_as_blender_poses(blender, obj, read.clip, read.frames, [1, 5, 12, 24])


def test_bones_the_action_does_not_animate_hold_their_rest_and_are_listed(blender):
    from pca_blend.blender import channels

    spec = RigSpec(modes=MIXED, roll_seed=5)
    obj = make_rig(blender, spec)
    moving = ("Hips", "Spine", "LeftUpLeg", "LeftLeg", "Neck")
    motion = make_motion(FRAMES, seed=9, bones=moving)
    action = key_motion(blender, obj, spec, motion, "walk", range(1, FRAMES + 1))
    read = channels.read_action(obj, action)
    still = [name for name in read.clip.skeleton.joint_names if name not in moving]
    assert read.unanimated_joints == tuple(still) and len(still) == len(BONE_NAMES) - len(moving)
    for name in still:
        np.testing.assert_allclose(clip_rotations(read.clip, name), np.broadcast_to(np.eye(3), (FRAMES, 3, 3)),
                                   atol=1e-12)
    assert_reads_the_motion(read.clip, motion)
    assert_moves_as_blender_poses(blender, obj, read.clip, read.frames, [1, 13])


def test_two_actions_of_one_armature_are_read_without_assigning_either(blender):
    from pca_blend.blender import channels, compat

    spec = RigSpec(modes=MIXED, roll_seed=6)
    obj = make_rig(blender, spec)
    walk, run = make_motion(FRAMES, seed=10), make_motion(FRAMES - 6, seed=11)
    walk_action = key_motion(blender, obj, spec, walk, "walk", range(1, FRAMES + 1))
    run_action = key_motion(blender, obj, spec, run, "run", range(1, FRAMES - 5))
    compat.assign(obj, walk_action)
    slot_before = compat.assigned_slot(obj)
    read_run = channels.read_action(obj, run_action)
    read_walk = channels.read_action(obj, walk_action)
    assert compat.assigned_action(obj) == walk_action and compat.assigned_slot(obj) == slot_before
    assert_reads_the_motion(read_walk.clip, walk)
    assert_reads_the_motion(read_run.clip, run)
    assert (read_walk.clip.frame_count, read_run.clip.frame_count) == (FRAMES, FRAMES - 6)
    assert {a.name for a in compat.actions_of(obj)} == {"walk", "run"}


def test_two_characters_with_other_bone_rolls_and_modes_read_one_motion_as_the_same_clip(blender):
    from pca_blend.blender import channels

    plain = RigSpec(name="Plain", modes="QUATERNION")
    rolled = RigSpec(name="Rolled", modes=MIXED, roll_seed=12, prefix="mixamorig:")
    motion = make_motion(FRAMES, seed=13)
    clips, heads = [], []
    for spec in (plain, rolled):
        obj = make_rig(blender, spec)
        action = key_motion(blender, obj, spec, motion, f"walk {spec.name}", range(1, FRAMES + 1))
        clips.append(channels.read_action(obj, action).clip)
        heads.append(posed_heads(blender, obj, [3, 17]))
    np.testing.assert_allclose(heads[0], heads[1], atol=POSITION_TOLERANCE)  # Blender shows one motion
    for name in BONE_NAMES:
        error = geodesic_angle(clip_rotations(clips[0], name), clip_rotations(clips[1], rolled.prefix + name))
        assert np.degrees(error).max() < ROTATION_TOLERANCE_DEG, name
    np.testing.assert_allclose(root_positions(clips[0], ROOT), root_positions(clips[1], rolled.prefix + ROOT),
                               atol=POSITION_TOLERANCE)
    # matched across the prefix and put in the first rig's rotation orders, they are one clip
    same = conformed(clips[0], clips[1])
    check_same_layout(clips[0], same)
    assert max_rotation_difference_deg(clips[0], same) < ROTATION_TOLERANCE_DEG
    np.testing.assert_allclose(same.motion[:, same.skeleton.position_columns()],
                               clips[0].motion[:, clips[0].skeleton.position_columns()], atol=POSITION_TOLERANCE)


def test_bones_with_constraints_or_drivers_are_read_from_their_fcurves(blender):
    from pca_blend.blender import channels

    spec = RigSpec(modes=MIXED, roll_seed=14)
    obj = make_rig(blender, spec)
    moving = tuple(name for name in BONE_NAMES if name != "RightForeArm")
    motion = make_motion(FRAMES, seed=15, bones=moving)
    action = key_motion(blender, obj, spec, motion, "walk", range(1, FRAMES + 1))
    limit = obj.pose.bones["Spine"].constraints.new('LIMIT_ROTATION')
    limit.use_limit_x = limit.use_limit_y = limit.use_limit_z = True  # the evaluated spine stays at rest
    copy = obj.pose.bones["LeftLeg"].constraints.new('COPY_ROTATION')
    copy.target, copy.subtarget = obj, "RightLeg"
    driver = obj.pose.bones["RightForeArm"].driver_add("rotation_quaternion", 1).driver
    driver.expression = "0.7"
    read = channels.read_action(obj, action)
    assert_reads_the_motion(read.clip, motion)
    assert read.unanimated_joints == ("RightForeArm",)
    np.testing.assert_allclose(clip_rotations(read.clip, "RightForeArm")[0], np.eye(3), atol=1e-12)


def test_a_bone_keyed_only_in_another_rotation_mode_than_its_own_is_refused_by_name(blender):
    from pca_blend.blender import channels

    spec = RigSpec(modes="QUATERNION")
    obj = make_rig(blender, spec)
    action = key_motion(blender, obj, spec, make_motion(4, seed=16), "walk", range(1, 5))
    obj.pose.bones["LeftLeg"].rotation_mode = 'XZY'
    with pytest.raises(PcaBlendError, match="bone 'LeftLeg' of 'Rig' rotates in XZY mode, but action 'walk' "
                                            "keys its rotation_quaternion"):
        channels.read_action(obj, action)


# --- time ---------------------------------------------------------------------------------

def test_keys_of_a_30_fps_clip_in_a_24_fps_scene_are_sampled_at_their_own_times(blender):
    from pca_blend.blender import channels

    spec = RigSpec(modes=MIXED, roll_seed=17)
    obj = make_rig(blender, spec)
    motion = make_motion(30, seed=18)
    times = 0.8 * np.arange(30)  # glTF places keys in seconds: 1/30 s is 0.8 frames at 24 fps
    action = key_motion(blender, obj, spec, motion, "walk", times)
    read = channels.read_action(obj, action)
    np.testing.assert_allclose(read.frames, times, atol=1e-5)
    assert read.clip.frame_time == pytest.approx(1 / 30, rel=1e-6)
    assert_reads_the_motion(read.clip, motion)
    assert_moves_as_blender_poses(blender, obj, read.clip, read.frames, read.frames[[0, 7, 29]])


def test_evenly_spaced_fractional_keys_give_the_scene_time_with_its_fps_base(blender):
    from pca_blend.blender import channels

    blender.context.scene.render.fps, blender.context.scene.render.fps_base = 30, 1.001  # 29.97 fps
    spec = RigSpec(modes="ZXY", roll_seed=19)
    obj = make_rig(blender, spec)
    motion = make_motion(20, seed=20)
    times = 3.25 + 2.0 * np.arange(20)
    read = channels.read_action(obj, key_motion(blender, obj, spec, motion, "walk", times))
    np.testing.assert_allclose(read.frames, times, atol=1e-5)
    assert read.clip.frame_time == pytest.approx(2.0 * 1.001 / 30, rel=1e-6)
    assert_reads_the_motion(read.clip, motion)


def test_uneven_keys_are_sampled_evenly_at_their_mean_spacing_as_blender_evaluates_them(blender):
    from pca_blend.blender import channels

    spec = RigSpec(modes=MIXED, roll_seed=21)
    obj = make_rig(blender, spec)
    times = np.concatenate([np.arange(17.0), 20.8 + np.arange(8.0)])  # as the Fox's Run: a gap of 4.8
    action = key_motion(blender, obj, spec, make_motion(times.size, seed=22), "run", times)
    read = channels.read_action(obj, action)
    np.testing.assert_allclose(read.frames, np.linspace(0.0, 27.8, 25), atol=1e-5)
    assert read.clip.frame_count == 25
    assert read.clip.frame_time == pytest.approx(27.8 / 24 / 24, rel=1e-6)
    # between keys too, the clip is the pose Blender plays at those (fractional) frames
    assert_moves_as_blender_poses(blender, obj, read.clip, read.frames, read.frames[[1, 14, 16, 17, 20]])


def test_a_frame_step_samples_the_range_at_that_spacing(blender):
    from pca_blend.blender import channels

    spec = RigSpec(modes="QUATERNION")
    obj = make_rig(blender, spec)
    action = key_motion(blender, obj, spec, make_motion(3, seed=23), "hand keyed", [1.0, 11.0, 21.0])
    read = channels.read_action(obj, action, frame_step=1.0)
    np.testing.assert_array_equal(read.frames, np.arange(1.0, 22.0))
    assert read.clip.frame_time == pytest.approx(1 / 24)
    assert_moves_as_blender_poses(blender, obj, read.clip, read.frames, [2.0, 7.0, 15.0])


def test_sample_frames_rules(bpy_module):
    from pca_blend.blender.keytimes import sample_frames

    frames, step = sample_frames(np.float32(0.8) * np.arange(100, dtype=np.float32) + np.float32(1000.0))
    assert step == pytest.approx(0.8, rel=1e-5) and frames.size == 100
    frames, step = sample_frames(np.array([0.0, 1.0, 2.0, 6.0]))
    np.testing.assert_allclose(frames, [0.0, 2.0, 4.0, 6.0])
    assert step == 2.0
    frames, step = sample_frames(np.array([5.0]))
    assert list(frames) == [5.0] and step == 1.0
    with pytest.raises(PcaBlendError, match="no keys"):
        sample_frames(np.zeros(0))


# --- baking -------------------------------------------------------------------------------

def _quaternion_keys(obj, action, slot, bone):
    from pca_blend.blender import compat

    curves = {c.array_index: c for c in compat.action_fcurves(action, slot)
              if c.data_path == f'pose.bones["{bone}"].rotation_quaternion'}
    values = []
    for axis in range(4):
        co = np.empty(2 * len(curves[axis].keyframe_points), dtype=np.float32)
        curves[axis].keyframe_points.foreach_get("co", co)
        values.append(co[1::2])
    return np.stack(values, axis=1)


@pytest.mark.parametrize("spec", _spec_params())
def test_baking_a_clip_into_a_new_action_and_reading_it_back_gives_the_clip(blender, spec):
    from pca_blend.blender import channels, compat

    obj = make_rig(blender, spec)
    own = key_motion(blender, obj, spec, make_motion(FRAMES, seed=24), "own", range(1, FRAMES + 1))
    source = key_motion(blender, obj, spec, make_motion(FRAMES, seed=26, amplitude=2.5), "source",
                        range(1, FRAMES + 1))
    compat.assign(obj, own)
    clip = channels.read_action(obj, source).clip
    modes = {pb.name: pb.rotation_mode for pb in obj.pose.bones}
    result = blender.data.actions.new("result")
    slot = channels.write_action(obj, clip, result)
    assert compat.assigned_action(obj) == own  # the rig's own action is untouched and still plays
    assert {pb.name: pb.rotation_mode for pb in obj.pose.bones} == modes
    back = channels.read_action(obj, result, slot)
    np.testing.assert_array_equal(back.frames, np.arange(1, FRAMES + 1))
    for joint in clip.skeleton.joints:
        error = geodesic_angle(clip_rotations(back.clip, joint.name), clip_rotations(clip, joint.name))
        assert np.degrees(error).max() < ROTATION_TOLERANCE_DEG, joint.name
    np.testing.assert_allclose(root_positions(back.clip, spec.prefix + ROOT), root_positions(clip, spec.prefix + ROOT),
                               atol=POSITION_TOLERANCE)
    for name, mode in modes.items():
        props = {c.data_path.rsplit(".", 1)[1] for c in compat.action_fcurves(result, slot)
                 if c.data_path.startswith(f'pose.bones["{name}"]')}
        assert props - {"location"} == {{"QUATERNION": "rotation_quaternion",
                                         "AXIS_ANGLE": "rotation_axis_angle"}.get(mode, "rotation_euler")}
        if mode == "QUATERNION":
            keys = _quaternion_keys(obj, result, slot, name)
            assert (np.sum(keys[1:] * keys[:-1], axis=1) > 0.0).all()  # sign-continuous


def test_a_bake_replaces_the_curves_it_keys_again_and_pushes_onto_an_nla_track(blender):
    from pca_blend.blender import channels, compat

    spec = RigSpec(modes=MIXED, roll_seed=27)
    obj = make_rig(blender, spec)
    own = key_motion(blender, obj, spec, make_motion(FRAMES, seed=28), "own", range(1, FRAMES + 1))
    clip = channels.read_action(obj, own).clip
    result = blender.data.actions.new("blend")
    slot = channels.write_action(obj, clip, result)
    curve_count = len(compat.action_fcurves(result, slot))
    twice = channels.write_action(obj, clip.with_motion(clip.motion[::-1].copy()), result)
    assert (twice is None and slot is None) or twice.handle == slot.handle
    assert len(compat.action_fcurves(result, slot)) == curve_count
    strip = compat.push_to_nla(obj, result, slot, "blend", 1.0)
    assert strip.action == result and obj.animation_data.nla_tracks[-1].name == "blend"
    if compat.is_slotted():
        assert strip.action_slot.handle == slot.handle
    assert compat.assigned_action(obj) == own
    assert compat.actions_of(obj) == [result, own]
    # with no action assigned the track plays: Blender poses the rig as the reversed clip
    obj.animation_data.action = None
    reversed_clip = clip.with_motion(clip.motion[::-1].copy())
    assert_moves_as_blender_poses(blender, obj, reversed_clip, np.arange(1, FRAMES + 1), [1, 9])


def test_live_rebaking_in_place_rekeys_the_same_action(blender):
    from pca_blend.blender import channels, compat

    spec = RigSpec(modes=MIXED, roll_seed=29)
    obj = make_rig(blender, spec)
    clip = channels.read_action(obj, key_motion(blender, obj, spec, make_motion(FRAMES, seed=30), "own",
                                                range(1, FRAMES + 1))).clip
    action = channels.write_clip(obj, clip, "first")
    again = channels.write_clip(obj, clip.with_motion(clip.motion[::-1].copy()), "second", in_place=True)
    assert again == action and action.name == "second" and compat.assigned_action(obj) == action
    back = channels.read_clip(obj)
    assert worst_rotation_error_deg(back, _as_motion(clip.with_motion(clip.motion[::-1].copy()))) \
        < ROTATION_TOLERANCE_DEG


def _as_motion(clip):
    from rig_fixtures import Motion

    return Motion({name: clip_rotations(clip, name) for name in BONE_NAMES}, root_positions(clip, ROOT))


# --- listing ------------------------------------------------------------------------------

def test_the_actions_of_a_rig_are_those_that_key_its_bones_or_have_its_slot(blender):
    from pca_blend.blender import compat

    spec = RigSpec(modes="QUATERNION")
    obj = make_rig(blender, spec)
    other_spec = RigSpec(name="Other", prefix="mixamorig:")
    other = make_rig(blender, other_spec)
    key_motion(blender, obj, spec, make_motion(3, seed=31), "walk", range(1, 4))
    key_motion(blender, obj, spec, make_motion(3, seed=32), "run", range(1, 4))
    key_motion(blender, other, other_spec, make_motion(3, seed=33), "theirs", range(1, 4))
    obj.animation_data.action = None  # neither assigned nor in the NLA: found by its curves or slot
    assert [a.name for a in compat.actions_of(obj)] == ["run", "walk"]
    assert [a.name for a in compat.actions_of(other)] == ["theirs"]
    empty = blender.data.actions.new("empty")
    assert empty not in compat.actions_of(obj)


def test_an_armature_never_evaluated_can_switch_actions(blender):
    """bpy 4.5 and 5.0 crash switching the action of an armature that has no pose yet (compat)."""
    from pca_blend.blender import compat

    obj = blender.data.objects.new("Fresh", blender.data.armatures.new("Fresh"))
    blender.context.collection.objects.link(obj)
    assert obj.pose is None
    first = compat.assign_new_action(obj, "first")
    second = blender.data.actions.new("second")
    compat.assign(obj, second)
    compat.assign(obj, first)
    assert compat.assigned_action(obj) == first
    if compat.is_slotted():
        assert compat.assigned_slot(obj) == compat.slot_for(obj, first)


def test_rest_rotations_are_each_bones_rest_in_file_axes_and_follow_an_edit_of_the_rest(blender):
    from pca_blend.blender.rigs import armature_skeleton, rest_rotations
    from pca_blend.core.rotations.so3 import nearest_rotation

    obj = make_rig(blender, RigSpec(modes=MIXED, roll_seed=3, a_pose=True))
    skeleton = armature_skeleton(obj)

    def one_bone_at_a_time():
        inverse = axes().T
        return nearest_rotation(np.array([inverse @ np.array(obj.data.bones[joint.name].matrix_local.to_3x3())
                                          for joint in skeleton.joints]))

    rests = rest_rotations(obj, skeleton)
    np.testing.assert_array_equal(rests, one_bone_at_a_time())
    assert rest_rotations(obj, skeleton) is rests  # kept: the same rests, not worked out again
    blender.context.view_layer.objects.active = obj
    blender.ops.object.mode_set(mode="EDIT")
    obj.data.edit_bones["LeftLeg"].roll += 0.5
    blender.ops.object.mode_set(mode="OBJECT")
    rolled = rest_rotations(obj, skeleton)
    np.testing.assert_array_equal(rolled, one_bone_at_a_time())
    assert np.abs(rolled - rests).max() > 0.1
