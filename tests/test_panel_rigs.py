"""The panel on any rig: action pickers, two actions of one armature, generated glTF, FBX,
Rigify and Mixamo-style rigs in any rotation mode, and the result onto the base rig itself.

Rigs and their actions are made in the test's own Blender (`rig_fixtures`, keyed through
Blender's API). What a bake must give is computed by the core from the clips read off the
rigs (`sources.read_sources`), and the bake is read back off the armature that plays it.
"""


import numpy as np
import pytest

from helpers import action_keys, draw_panel, fcurve_keys, nla_state, same_keys
from rig_fixtures import (BONE_NAMES, FRAMES, MIXED, POSITION_TOLERANCE, ROOT, ROTATION_TOLERANCE_DEG, RigSpec,
                          key_motion, make_motion, make_rig, posed_heads)
from pca_blend.core.motion.kinematics import joint_transforms
from pca_blend.core.rotations.euler import euler_to_matrix
from pca_blend.core.rotations.so3 import geodesic_angle

pytestmark = pytest.mark.blender

# What the usual importers and rigging tools make: glTF and FBX rigs have quaternion bones and
# Blender's own bone rolls; Mixamo's a namespace; Rigify's deform bones DEF- and Euler modes.
RIG_KINDS = {
    "glTF": RigSpec(name="gltf_rig", modes="QUATERNION", roll_seed=41),
    "FBX": RigSpec(name="fbx_rig", modes="QUATERNION", roll_seed=42, a_pose=True),
    "Mixamo": RigSpec(name="mixamo_rig", modes="QUATERNION", roll_seed=43, prefix="mixamorig:"),
    "Rigify": RigSpec(name="rigify_rig", modes="YXZ", roll_seed=44, prefix="DEF-"),
    "mixed modes": RigSpec(name="mixed_rig", modes=MIXED, roll_seed=45, a_pose=True),
    "axis-angle": RigSpec(name="axis_rig", modes="AXIS_ANGLE", roll_seed=46),
}


@pytest.fixture
def blender(scene, bpy_module):
    scene.render.fps, scene.render.fps_base = 24, 1.0
    return bpy_module


def _rig_with_walk_and_run(bpy, spec, walk_frames=FRAMES, run_frames=FRAMES - 4):
    """A rig with two actions, 'walk' (assigned) and 'run', keyed from frame 1."""
    from pca_blend.blender import compat

    obj = make_rig(bpy, spec)
    walk = key_motion(bpy, obj, spec, make_motion(walk_frames, seed=51), "walk", range(1, walk_frames + 1))
    run = key_motion(bpy, obj, spec, make_motion(run_frames, seed=52, amplitude=1.6), "run",
                     range(1, run_frames + 1))
    compat.assign(obj, walk)
    return obj, walk, run


def _pick(settings, obj_a, action_a, obj_b, action_b, **chosen):
    settings.source_a, settings.action_a = obj_a, action_a
    settings.source_b, settings.action_b = obj_b, action_b
    for name, value in chosen.items():
        setattr(settings, name, value)


def _same_keys(before: dict, after: dict) -> bool:
    """Every key of `before` is in `after`, byte for byte (`after` may have more curves)."""
    return all(key in after and np.array_equal(after[key], co) for key, co in before.items())


def _datablocks(bpy) -> dict:
    return {kind: sorted(i.as_pointer() for i in getattr(bpy.data, kind)) for kind in ("objects", "armatures",
                                                                                      "actions")}


def _rotations(clip, name):
    skeleton = clip.skeleton
    index = skeleton.joint_index(name)
    return euler_to_matrix(clip.motion[:, skeleton.joint_rotation_columns(index)],
                           skeleton.joints[index].rotation_order)


def _positions(clip, name):
    skeleton = clip.skeleton
    index = skeleton.joint_index(name)
    joint = skeleton.joints[index]
    return clip.motion[:, [c for c, ch in zip(skeleton.channel_columns(index), joint.channels)
                           if ch.endswith("position")]]


def assert_same_motion(clip, expected, names=None):
    """The clips rotate every joint alike (each in its own Euler order) and move the root alike;
    `names` maps the expected clip's joint names to the clip's."""
    names = names or {name: name for name in expected.skeleton.joint_names}
    assert clip.frame_count == expected.frame_count
    for joint in expected.skeleton.joints:
        if len(joint.rotation_order) == 3:
            error = np.degrees(geodesic_angle(_rotations(clip, names[joint.name]), _rotations(expected, joint.name)))
            assert error.max() < ROTATION_TOLERANCE_DEG, joint.name
        if joint.has_position:
            np.testing.assert_allclose(_positions(clip, names[joint.name]), _positions(expected, joint.name),
                                       atol=POSITION_TOLERANCE)


def expected_blend(settings, source_a, source_b):
    """The blend the core computes from the clips read off the rigs, with the panel's settings."""
    from pca_blend.blender import workflow
    from pca_blend.blender.sources import read_sources
    from pca_blend.core.method.blend import blend_clips

    read = read_sources(source_a, source_b, base=settings.base.lower())
    return blend_clips(read.clip_a, read.clip_b, workflow.blend_settings(settings), still=(read.still_a, read.still_b))


def assert_poses_as(bpy, obj, clip, action_frames, rows):
    """Blender's evaluated pose of `obj` puts every bone head where the clip's forward
    kinematics put its joint, on the clip's frames `rows` (at `action_frames[rows]`)."""
    from pca_blend.blender.rigs import file_axes

    positions = joint_transforms(clip)[0][rows] @ file_axes().T
    order = [clip.skeleton.joint_index(pose_bone.name) for pose_bone in obj.pose.bones]
    np.testing.assert_allclose(posed_heads(bpy, obj, np.asarray(action_frames)[rows]), positions[:, order],
                               atol=POSITION_TOLERANCE)


def _labels(log):
    return [kwargs.get("text", "") for name, _, kwargs in log if name == "label"]


# --- sources: any armature, any of its actions --------------------------------------------

def test_the_panel_shows_an_action_picker_under_a_and_b_with_the_armatures_actions(blender):
    obj, walk, run = _rig_with_walk_and_run(blender, RIG_KINDS["glTF"])
    settings = blender.context.scene.pca_blend
    _pick(settings, obj, None, obj, run)
    log = draw_panel(blender)
    props = [args[1] for name, args, _ in log if name == "prop"]
    assert props.index("source_a") < props.index("action_a") < props.index("source_b") < props.index("action_b")
    assert "target" in props
    labels = _labels(log)
    assert "Reads 'walk', the one it plays" in labels and "Its actions: run, walk" in labels
    settings.action_b = blender.data.actions.new("empty")
    assert "'empty' does not animate 'gltf_rig'" in _labels(draw_panel(blender))


def test_any_armature_can_be_analysed_and_baked_not_only_a_pca_blend_import(blender):
    obj, walk, run = _rig_with_walk_and_run(blender, RIG_KINDS["Rigify"])
    _pick(blender.context.scene.pca_blend, obj, walk, obj, run)
    assert blender.ops.pca_blend.analyze.poll() and blender.ops.pca_blend.bake.poll()
    assert blender.ops.pca_blend.analyze() == {'FINISHED'}
    assert len(blender.context.scene.pca_blend.eigenvalues) > 0


@pytest.mark.parametrize("kind", list(RIG_KINDS))
def test_two_actions_of_one_armature_blend_onto_a_new_armature(blender, kind):
    from pca_blend.blender import compat, targets
    from pca_blend.blender.sources import Source

    spec = RIG_KINDS[kind]
    obj, walk, run = _rig_with_walk_and_run(blender, spec)
    settings = blender.context.scene.pca_blend
    _pick(settings, obj, walk, obj, run, base='A')
    keys, modes = action_keys(blender.data.actions), {pb.name: pb.rotation_mode for pb in obj.pose.bones}
    assert blender.ops.pca_blend.bake() == {'FINISHED'}
    result = settings.result
    assert result not in (obj, None) and settings.result_action is None
    assert [b.name for b in result.data.bones] == [b.name for b in obj.data.bones]
    for bone in obj.data.bones:  # the base's rest pose
        np.testing.assert_allclose(np.array(result.data.bones[bone.name].matrix_local), np.array(bone.matrix_local),
                                   atol=1e-6)
    assert {pb.name: pb.rotation_mode for pb in result.pose.bones} == modes
    assert compat.assigned_action(obj) == walk and _same_keys(keys, action_keys(blender.data.actions))  # sources untouched
    action = compat.assigned_action(result)
    expected = expected_blend(settings, Source(obj, walk), Source(obj, run))
    assert action.name == expected.clip.name
    read = targets.result_clip(result, action)
    assert_same_motion(read, expected.clip)
    # keyed on the base action's timeline (walk: frames 1..24), in the scene's own frame rate
    back = targets.channels.read_action(result, action)
    np.testing.assert_allclose(back.frames, np.arange(1, FRAMES + 1), atol=1e-6)
    assert blender.context.scene.render.fps == 24


def test_the_same_action_as_a_and_b_is_refused_and_adds_nothing(blender):
    obj, walk, run = _rig_with_walk_and_run(blender, RIG_KINDS["glTF"])
    settings = blender.context.scene.pca_blend
    before = _datablocks(blender)
    for action_a, action_b in ((walk, walk), (None, walk), (None, None)):  # None: the one it plays, walk
        _pick(settings, obj, action_a, obj, action_b)
        with pytest.raises(RuntimeError, match="A and B are the same action 'walk' of 'gltf_rig': pick another"):
            blender.ops.pca_blend.bake()
        with pytest.raises(RuntimeError, match="same action"):
            blender.ops.pca_blend.analyze()
    assert _datablocks(blender) == before


def test_an_action_that_does_not_animate_the_armature_is_reported_by_name_with_its_actions(blender):
    obj, walk, run = _rig_with_walk_and_run(blender, RIG_KINDS["glTF"])
    other = make_rig(blender, RigSpec(name="other", prefix="x_"))
    theirs = key_motion(blender, other, RigSpec(name="other", prefix="x_"), make_motion(4, seed=53), "theirs",
                        range(1, 5))
    _pick(blender.context.scene.pca_blend, obj, walk, obj, theirs)
    with pytest.raises(RuntimeError, match="B: action 'theirs' does not animate armature 'gltf_rig'; "
                                           "its actions: 'run', 'walk'"):
        blender.ops.pca_blend.bake()


def test_an_armature_that_plays_no_action_asks_for_one_of_its_actions(blender):
    obj, walk, run = _rig_with_walk_and_run(blender, RIG_KINDS["glTF"])
    obj.animation_data.action = None
    _pick(blender.context.scene.pca_blend, obj, None, obj, run)
    with pytest.raises(RuntimeError, match="A: armature 'gltf_rig' plays no action: pick one "
                                           r"\(its actions: 'run', 'walk'\)"):
        blender.ops.pca_blend.analyze()


def test_bones_one_action_leaves_unanimated_take_the_others_motion_and_are_reported(blender):
    from pca_blend.blender import targets, workflow
    from pca_blend.blender.sources import Source

    spec = RIG_KINDS["Mixamo"]
    obj = make_rig(blender, spec)
    still = ("Neck", "Head")
    walk = key_motion(blender, obj, spec, make_motion(FRAMES, seed=54, bones=[n for n in BONE_NAMES
                                                                               if n not in still]),
                      "walk", range(1, FRAMES + 1))
    run = key_motion(blender, obj, spec, make_motion(FRAMES, seed=55, bones=[n for n in BONE_NAMES
                                                                              if n != "Head"]),
                     "run", range(1, FRAMES + 1))
    settings = blender.context.scene.pca_blend
    _pick(settings, obj, walk, obj, run, base='A', recipe='CUSTOM', custom_recipe="0.5*A + 0.5*B",
          target='BASE')
    analysed = workflow.analyze_scene(settings)
    assert "A's action does not animate 'mixamorig:Head': held at rest" in analysed.notes
    assert "A's action does not animate 'mixamorig:Neck': B's motion is kept there" in analysed.notes
    # The Neck, which only run moves, moves as in run: an even mix of the two carries it whole.
    assert blender.ops.pca_blend.bake() == {'FINISHED'}
    result = targets.result_clip(obj, settings.result_action)
    expected = expected_blend(settings, Source(obj, walk), Source(obj, run)).clip
    assert_same_motion(result, expected)
    run_neck = _rotations(analysed.pair.clip_b, "mixamorig:Neck")
    paired = analysed.pair.pairing.other_positions  # run's frames on walk's timeline
    nearest = np.clip(np.rint(paired).astype(int), 0, FRAMES - 1)
    exact = np.abs(paired - nearest) < 1e-9
    assert exact.sum() >= 2
    error = geodesic_angle(_rotations(result, "mixamorig:Neck")[exact], run_neck[nearest[exact]])
    assert np.degrees(error).max() < ROTATION_TOLERANCE_DEG


def test_two_characters_with_other_prefixes_rolls_and_modes_blend_onto_either_base(blender):
    """A pair is read in the base's layout (B's names, rolls, modes), baked onto B's own bones."""
    from pca_blend.blender import compat, targets
    from pca_blend.blender.sources import Source

    spec_a, spec_b = RIG_KINDS["Mixamo"], RIG_KINDS["mixed modes"]
    obj_a = make_rig(blender, spec_a)
    walk = key_motion(blender, obj_a, spec_a, make_motion(FRAMES, seed=56), "walk", range(1, FRAMES + 1))
    obj_b = make_rig(blender, spec_b)
    run = key_motion(blender, obj_b, spec_b, make_motion(FRAMES - 4, seed=57), "run", range(1, FRAMES - 3))
    settings = blender.context.scene.pca_blend
    for target in ('NEW', 'BASE'):
        _pick(settings, obj_a, walk, obj_b, run, base='B', target=target)
        assert blender.ops.pca_blend.bake() == {'FINISHED'}
        action = settings.result_action or compat.assigned_action(settings.result)
        assert (settings.result == obj_b) == (target == 'BASE')
        expected = expected_blend(settings, Source(obj_a, walk), Source(obj_b, run))
        assert expected.clip.skeleton.joint_names[0] == ROOT  # B's name, not 'mixamorig:' + ROOT
        assert_same_motion(targets.result_clip(settings.result, action), expected.clip)


# --- onto the base rig ----------------------------------------------------------------------

def _rig_with_history(bpy, spec):
    """A rig playing 'walk', with 'run' on an NLA track of its own (muted, as glTF imports
    are) and 'idle' on another (playing)."""
    from pca_blend.blender import compat

    obj, walk, run = _rig_with_walk_and_run(bpy, spec)
    idle = key_motion(bpy, obj, spec, make_motion(8, seed=58, amplitude=0.3), "idle", range(1, 9))
    compat.assign(obj, walk)
    for action, mute in ((run, True), (idle, False)):
        compat.push_to_nla(obj, action, compat.slot_for(obj, action), action.name, 1.0)
        obj.animation_data.nla_tracks[-1].mute = mute
    return obj, walk, run


@pytest.mark.parametrize("kind", ["glTF", "Rigify", "mixed modes"])
def test_onto_the_base_rig_adds_an_action_on_a_new_soloed_nla_track_and_keeps_what_it_had(blender, kind):
    from pca_blend.blender import compat, targets
    from pca_blend.blender.sources import Source

    obj, walk, run = _rig_with_history(blender, RIG_KINDS[kind])
    settings = blender.context.scene.pca_blend
    _pick(settings, obj, walk, obj, run, base='B', target='BASE')
    slot_before = compat.assigned_slot(obj)
    keys, tracks, objects = action_keys(blender.data.actions), nla_state(obj), set(blender.data.objects)
    assert blender.ops.pca_blend.bake() == {'FINISHED'}
    action = settings.result_action
    assert settings.result == obj and set(blender.data.objects) == objects  # no new armature
    assert action not in (walk, run) and action.name == expected_blend(settings, Source(obj, walk),
                                                                       Source(obj, run)).clip.name
    # what the rig had stays: its action and slot, its tracks, every key
    assert compat.assigned_action(obj) == walk and compat.assigned_slot(obj) == slot_before
    assert nla_state(obj)[:-1] == tracks and _same_keys(keys, action_keys(blender.data.actions))
    # the blend: a new track on top, named after it, soloed, one strip of the new action
    track = obj.animation_data.nla_tracks[-1]
    assert (track.name, track.is_solo, len(track.strips)) == (action.name, True, 1)
    strip = track.strips[0]
    assert strip.action == action and strip.name == action.name
    if compat.is_slotted():  # its own slot
        assert len(action.slots) == 1 and strip.action_slot.handle == action.slots[0].handle
        assert action.slots[0] != slot_before
    # Blender plays it at once, though the rig has an active action: the soloed track alone
    read = targets.channels.read_action(obj, action)
    np.testing.assert_allclose(read.frames, np.arange(1, FRAMES - 3), atol=1e-6)  # run's frames: the base
    assert_poses_as(blender, obj, read.clip, read.frames, [0, 7, FRAMES - 5])
    assert_same_motion(read.clip, expected_blend(settings, Source(obj, walk), Source(obj, run)).clip)


def test_unstarring_the_blends_track_plays_what_the_rig_played_before(blender):
    from pca_blend.blender import channels

    obj, walk, run = _rig_with_history(blender, RIG_KINDS["FBX"])
    settings = blender.context.scene.pca_blend
    before = posed_heads(blender, obj, [1, 9, 20])
    _pick(settings, obj, walk, obj, run, target='BASE')
    assert blender.ops.pca_blend.bake() == {'FINISHED'}
    assert not np.allclose(posed_heads(blender, obj, [1, 9, 20]), before, atol=1e-3)  # the blend plays
    obj.animation_data.nla_tracks[-1].is_solo = False
    np.testing.assert_allclose(posed_heads(blender, obj, [1, 9, 20]), before, atol=POSITION_TOLERANCE)
    assert channels.read_action(obj, walk).clip.frame_count == FRAMES


def test_a_rig_keyed_at_30_fps_in_a_24_fps_scene_gets_its_blend_on_the_same_fractional_frames(blender):
    from pca_blend.blender import targets

    spec = RIG_KINDS["glTF"]
    obj = make_rig(blender, spec)
    times = 0.8 * np.arange(30)  # glTF: 1/30 s is 0.8 frames at 24 fps
    walk = key_motion(blender, obj, spec, make_motion(30, seed=59), "walk", times)
    run = key_motion(blender, obj, spec, make_motion(30, seed=60), "run", times)
    settings = blender.context.scene.pca_blend
    _pick(settings, obj, walk, obj, run, target='BASE')
    assert blender.ops.pca_blend.bake() == {'FINISHED'}
    read = targets.channels.read_action(obj, settings.result_action)
    np.testing.assert_allclose(read.frames, times, atol=1e-5)
    assert read.clip.frame_time == pytest.approx(1 / 30, rel=1e-6)
    assert (blender.context.scene.render.fps, blender.context.scene.render.fps_base) == (24, 1.0)
    assert_poses_as(blender, obj, read.clip, read.frames, [0, 11, 29])


@pytest.mark.parametrize("kind", ["glTF", "axis-angle", "mixed modes"])
def test_n_equal_to_k_gives_the_base_clip_back_on_the_users_rig(blender, kind):
    """eq11 with n = K is A itself (all of A's components, none of B's): without clean-up, the
    rig plays its own action again, as Blender poses it."""
    from pca_blend.blender import channels, compat

    obj, walk, run = _rig_with_history(blender, RIG_KINDS[kind])
    settings = blender.context.scene.pca_blend
    _pick(settings, obj, walk, obj, run, base='A', target='BASE', recipe="eq11", align='resample',
          pick_n_by_sigma=False, foot_lock=False, use_clamp=False, use_smooth=False)
    assert blender.ops.pca_blend.analyze() == {'FINISHED'}
    settings.n_components = len(settings.eigenvalues)
    assert blender.ops.pca_blend.bake() == {'FINISHED'}
    own = channels.read_action(obj, walk)
    back = channels.read_action(obj, settings.result_action)
    np.testing.assert_allclose(back.frames, own.frames, atol=1e-6)
    assert_same_motion(back.clip, own.clip)
    blend_poses = posed_heads(blender, obj, [1, 12, FRAMES])
    obj.animation_data.nla_tracks[-1].is_solo = False
    for track in obj.animation_data.nla_tracks:
        track.mute = True
    assert compat.assigned_action(obj) == walk
    np.testing.assert_allclose(blend_poses, posed_heads(blender, obj, [1, 12, FRAMES]), atol=POSITION_TOLERANCE)


def test_a_failed_bake_onto_the_base_rig_adds_no_action_and_no_track(blender, monkeypatch):
    from pca_blend.blender import compat
    from pca_blend.core.errors import PcaBlendError

    obj, walk, run = _rig_with_history(blender, RIG_KINDS["glTF"])
    settings = blender.context.scene.pca_blend
    _pick(settings, obj, walk, obj, run, target='BASE')
    original = compat.push_to_nla

    def push_then_fail(*args, **kwargs):
        original(*args, **kwargs)
        raise PcaBlendError("simulated failure after the push")

    monkeypatch.setattr(compat, "push_to_nla", push_then_fail)
    before, tracks, keys = _datablocks(blender), nla_state(obj), action_keys(blender.data.actions)
    with pytest.raises(RuntimeError, match="simulated failure"):
        blender.ops.pca_blend.bake()
    assert _datablocks(blender) == before and nla_state(obj) == tracks and same_keys(keys, action_keys(blender.data.actions))
    assert settings.result is None and settings.result_action is None


def test_compare_needs_three_armatures(blender):
    obj, walk, run = _rig_with_walk_and_run(blender, RIG_KINDS["glTF"])
    other = make_rig(blender, RigSpec(name="other"))
    theirs = key_motion(blender, other, RigSpec(name="other"), make_motion(FRAMES, seed=61), "theirs",
                        range(1, FRAMES + 1))
    settings = blender.context.scene.pca_blend
    _pick(settings, obj, walk, obj, run, target='BASE')
    blender.ops.pca_blend.bake()
    assert not blender.ops.pca_blend.compare.poll()  # the blend plays on the base rig itself
    assert blender.ops.pca_blend.export_bvh.poll()
    _pick(settings, obj, walk, obj, run, target='NEW')
    blender.ops.pca_blend.bake()
    assert not blender.ops.pca_blend.compare.poll()  # A and B are one armature
    _pick(settings, obj, walk, other, theirs, target='NEW')
    blender.ops.pca_blend.bake()
    assert blender.ops.pca_blend.compare.poll()


def test_an_onto_base_result_exports_as_bvh_in_the_rigs_own_hierarchy(blender, tmp_path):
    from pca_blend.blender import targets
    from pca_blend.core.io.bvh import read_bvh

    obj, walk, run = _rig_with_walk_and_run(blender, RIG_KINDS["mixed modes"])
    settings = blender.context.scene.pca_blend
    _pick(settings, obj, walk, obj, run, target='BASE')
    blender.ops.pca_blend.bake()
    path = tmp_path / "blend.bvh"
    assert blender.ops.pca_blend.export_bvh(filepath=str(path)) == {'FINISHED'}
    written = read_bvh(path)
    assert written.skeleton.joint_names[0] == ROOT and len(written.skeleton.joints) == len(BONE_NAMES)
    assert_same_motion(written, targets.result_clip(obj, settings.result_action))


# --- Live -----------------------------------------------------------------------------------

def test_live_rekeys_the_onto_base_action_in_place(blender):
    from pca_blend.blender import live, targets
    from pca_blend.blender.sources import Source

    obj, walk, run = _rig_with_history(blender, RIG_KINDS["mixed modes"])
    settings = blender.context.scene.pca_blend
    _pick(settings, obj, walk, obj, run, target='BASE', pick_n_by_sigma=False, n_components=3)
    assert blender.ops.pca_blend.bake() == {'FINISHED'}
    action = settings.result_action
    keys = {key: co for key, co in action_keys(blender.data.actions).items() if key[0] in ("walk", "run", "idle")}
    before, tracks = _datablocks(blender), nla_state(obj)
    settings.live = True
    settings.n_components = 7
    assert live.rebake_if_live(blender.context), settings.live_status
    assert settings.result_action == action and _datablocks(blender) == before  # nothing piles up
    expected = expected_blend(settings, Source(obj, walk), Source(obj, run)).clip
    assert action.name == expected.name and expected.name.endswith("n=7")
    track = obj.animation_data.nla_tracks[-1]
    assert (track.name, track.strips[0].name, track.strips[0].action) == (action.name, action.name, action)
    assert nla_state(obj)[:-1] == tracks[:-1] and _same_keys(keys, action_keys(blender.data.actions))
    assert_same_motion(targets.result_clip(obj, action), expected)
    assert settings.live_status.startswith(f"Live: '{action.name}'")


def test_live_follows_a_new_base_action_and_the_strip_takes_its_length(blender):
    from pca_blend.blender import live

    obj, walk, run = _rig_with_walk_and_run(blender, RIG_KINDS["glTF"], walk_frames=FRAMES, run_frames=12)
    settings = blender.context.scene.pca_blend
    _pick(settings, obj, walk, obj, run, base='A', target='BASE')
    blender.ops.pca_blend.bake()
    strip = obj.animation_data.nla_tracks[-1].strips[0]
    assert (strip.frame_start, strip.frame_end) == (1.0, float(FRAMES))
    other = blender.data.actions["run"].copy()
    other.name = "run2"
    settings.action_a = other  # the base's action: 12 frames now
    settings.live = True
    assert live.rebake_if_live(blender.context), settings.live_status
    assert (strip.frame_start, strip.frame_end) == (1.0, 12.0)


def test_live_never_rekeys_an_action_a_source_reads(blender):
    from pca_blend.blender import live

    obj, walk, run = _rig_with_walk_and_run(blender, RIG_KINDS["glTF"])
    settings = blender.context.scene.pca_blend
    _pick(settings, obj, walk, obj, run, target='BASE')
    blender.ops.pca_blend.bake()
    settings.action_b = settings.result_action  # the blend blended again: now a source
    keys = action_keys(blender.data.actions)
    settings.live = True
    assert not live.rebake_if_live(blender.context)
    assert "bake a result" in settings.live_status and same_keys(keys, action_keys(blender.data.actions))


def test_live_after_the_target_changed_asks_for_a_bake(blender):
    from pca_blend.blender import live

    obj, walk, run = _rig_with_walk_and_run(blender, RIG_KINDS["glTF"])
    settings = blender.context.scene.pca_blend
    _pick(settings, obj, walk, obj, run, target='NEW')
    blender.ops.pca_blend.bake()
    keys = action_keys(blender.data.actions)
    settings.target = 'BASE'
    settings.live = True
    assert not live.rebake_if_live(blender.context)
    assert "bake a result" in settings.live_status and same_keys(keys, action_keys(blender.data.actions))


def test_live_rekeys_a_new_armatures_action_in_place_on_the_rigs_timeline(blender):
    from pca_blend.blender import compat, live, targets
    from pca_blend.blender.sources import Source

    obj, walk, run = _rig_with_walk_and_run(blender, RIG_KINDS["Mixamo"])
    settings = blender.context.scene.pca_blend
    _pick(settings, obj, walk, obj, run, base='B', pick_n_by_sigma=False, n_components=2)
    blender.ops.pca_blend.bake()
    result, action = settings.result, compat.assigned_action(settings.result)
    before = _datablocks(blender)
    settings.live = True
    settings.recipe = "eq13"
    assert live.rebake_if_live(blender.context), settings.live_status
    assert _datablocks(blender) == before and compat.assigned_action(result) == action
    expected = expected_blend(settings, Source(obj, walk), Source(obj, run)).clip
    assert result.name == action.name == expected.name
    assert_same_motion(targets.result_clip(result, action), expected)


def test_a_rig_in_nla_tweak_mode_is_refused_by_name_and_keeps_everything(blender):
    obj, walk, run = _rig_with_history(blender, RIG_KINDS["glTF"])
    settings = blender.context.scene.pca_blend
    _pick(settings, obj, walk, obj, run, target='BASE')
    obj.animation_data.use_tweak_mode = True  # editing the top strip ('idle') in place
    before, keys = _datablocks(blender), action_keys(blender.data.actions)
    with pytest.raises(RuntimeError, match="armature 'gltf_rig' is in NLA tweak mode: leave it"):
        blender.ops.pca_blend.bake()
    assert _datablocks(blender) == before and same_keys(keys, action_keys(blender.data.actions))
    obj.animation_data.use_tweak_mode = False


def test_a_rig_whose_nla_is_switched_off_gets_the_blend_and_a_warning_saying_so(blender):
    from pca_blend.blender import workflow

    obj, walk, run = _rig_with_history(blender, RIG_KINDS["glTF"])
    settings = blender.context.scene.pca_blend
    _pick(settings, obj, walk, obj, run, target='BASE')
    obj.animation_data.use_nla = False
    baked = workflow.bake_scene(blender.context)
    assert not obj.animation_data.use_nla  # the user's switch stays as it was
    assert "the NLA is switched off for 'gltf_rig': switch it on in the NLA editor to play the blend's track" \
        in baked.notes


def test_a_new_armature_copied_from_a_rig_in_tweak_mode_plays_only_the_blend(blender):
    from pca_blend.blender import channels, compat

    obj, walk, run = _rig_with_history(blender, RIG_KINDS["glTF"])
    settings = blender.context.scene.pca_blend
    _pick(settings, obj, walk, obj, run, target='NEW')
    obj.animation_data.use_tweak_mode = True
    assert blender.ops.pca_blend.bake() == {'FINISHED'}
    result = settings.result
    assert obj.animation_data.use_tweak_mode  # the base as it was
    assert not result.animation_data.use_tweak_mode and len(result.animation_data.nla_tracks) == 0
    read = channels.read_action(result, compat.assigned_action(result))
    assert_poses_as(blender, result, read.clip, read.frames, [0, 9])
    obj.animation_data.use_tweak_mode = False


def test_after_its_blend_action_is_deleted_the_base_rigs_own_action_is_no_result(blender):
    obj, walk, run = _rig_with_walk_and_run(blender, RIG_KINDS["glTF"])
    settings = blender.context.scene.pca_blend
    _pick(settings, obj, walk, obj, run, target='BASE')
    blender.ops.pca_blend.bake()
    blender.data.actions.remove(settings.result_action)
    assert settings.result == obj and settings.result_action is None
    assert not blender.ops.pca_blend.export_bvh.poll()  # walk, which the rig plays, is not the blend


def test_a_bone_only_one_action_moves_blends_from_its_rest_offset_in_the_other(blender):
    """glTF actions often key the translation of some bones in one animation and not in another."""
    from pca_blend.blender import compat, targets
    from pca_blend.blender.sources import Source, read_sources

    spec = RIG_KINDS["glTF"]
    obj, walk, run = _rig_with_walk_and_run(blender, spec)
    compat.assign(obj, run)
    arm = obj.pose.bones["LeftArm"]
    for frame in range(1, FRAMES - 3):
        arm.location = (0.002 * frame, 0.0, -0.001 * frame)
        arm.keyframe_insert("location", frame=float(frame), group="LeftArm")
    compat.assign(obj, walk)
    read = read_sources(Source(obj, walk), Source(obj, run))
    assert [j.name for j in read.clip_a.skeleton.joints if j.has_position] == [ROOT, "LeftArm"]
    offset = read.clip_a.skeleton.joints[read.clip_a.skeleton.joint_index("LeftArm")].offset
    np.testing.assert_allclose(_positions(read.clip_a, "LeftArm"), np.broadcast_to(offset, (FRAMES, 3)), atol=1e-6)
    settings = blender.context.scene.pca_blend
    _pick(settings, obj, walk, obj, run, base='B', target='BASE')
    assert blender.ops.pca_blend.bake() == {'FINISHED'}
    expected = expected_blend(settings, Source(obj, walk), Source(obj, run)).clip
    assert_same_motion(targets.result_clip(obj, settings.result_action), expected)


def test_a_bvh_pair_bakes_onto_its_base_armature_as_it_bakes_onto_a_new_one(scene, bpy_module, samples):
    from pca_blend.blender import channels, compat, targets

    settings = scene.pca_blend
    assert bpy_module.ops.pca_blend.import_pair(filepath_a=str(samples[0]), filepath_b=str(samples[1])) == {'FINISHED'}
    base = settings.source_b
    own, keys = compat.assigned_action(base), fcurve_keys(settings.source_b)
    assert bpy_module.ops.pca_blend.bake() == {'FINISHED'}
    new_armature = channels.read_clip(settings.result)
    settings.target = 'BASE'
    assert bpy_module.ops.pca_blend.bake() == {'FINISHED'}
    assert settings.result == base and compat.assigned_action(base) == own
    after = fcurve_keys(base)  # the armature's own action, byte for byte
    assert after.keys() == keys.keys() and all(np.array_equal(after[k], keys[k]) for k in keys)
    read = channels.read_action(base, settings.result_action)
    np.testing.assert_allclose(read.frames, np.arange(1, new_armature.frame_count + 1))
    assert_same_motion(targets.result_clip(base, settings.result_action), new_armature)
