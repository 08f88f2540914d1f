"""The Fox (a real glTF character, see ../shared/rigs): its Walk and Run blended onto its own rig.

The Fox comes in through Blender's glTF importer: one armature 'root', 24 quaternion bones,
Walk, Run and Survey each on a muted NLA track of their own, Survey the active action. The
blend (base Walk) goes onto the Fox's own armature, is read back off it, played by Blender,
and written through Blender's glTF exporter and read in again.
"""

import numpy as np
import pytest

from helpers import action_keys, fox_action, import_fox, nla_state, same_keys
from rig_fixtures import posed_heads
from pca_blend.core.motion.kinematics import joint_transforms
from pca_blend.core.rotations.euler import euler_to_matrix
from pca_blend.core.rotations.so3 import geodesic_angle

pytestmark = pytest.mark.blender

ROTATION_TOLERANCE_DEG = 0.05
POSITION_TOLERANCE = 1e-4  # the Fox is about 100 units long: 1e-6 of its size
EXPORT_TOLERANCE_RAD = 1e-4
FEET = {"b_LeftFoot01_017", "b_RightFoot01_021", "b_LeftHand_011", "b_RightHand_08"}  # hind feet, front paws


@pytest.fixture
def fox(rigs, scene, bpy_module):
    """The Fox imported with Blender's glTF importer into a fresh 24 fps scene."""
    return import_fox(bpy_module, rigs)


def _pick(bpy, fox, **chosen):
    settings = bpy.context.scene.pca_blend
    settings.source_a = settings.source_b = fox
    settings.action_a, settings.action_b = fox_action(bpy, "Walk"), fox_action(bpy, "Run")
    settings.base, settings.target = 'A', 'BASE'
    for name, value in chosen.items():
        setattr(settings, name, value)
    return settings


def _max_rotation_difference_deg(clip, expected) -> float:
    worst = 0.0
    for index, joint in enumerate(expected.skeleton.joints):
        other = clip.skeleton.joint_index(joint.name)
        rotations = [euler_to_matrix(c.motion[:, c.skeleton.joint_rotation_columns(i)],
                                     c.skeleton.joints[i].rotation_order)
                     for c, i in ((clip, other), (expected, index))]
        worst = max(worst, float(np.degrees(geodesic_angle(*rotations)).max()))
    return worst


def _blender_poses_the_clip(bpy, fox, clip, frames, rows):
    from pca_blend.blender.rigs import file_axes

    positions = joint_transforms(clip)[0][rows] @ file_axes().T
    order = [clip.skeleton.joint_index(pose_bone.name) for pose_bone in fox.pose.bones]
    heads = posed_heads(bpy, fox, np.asarray(frames)[rows])
    np.testing.assert_allclose(heads, positions[:, order], atol=POSITION_TOLERANCE)
    return heads


def test_walk_and_run_blend_onto_the_foxs_own_armature_as_a_new_action_and_nla_strip(fox, bpy_module):
    from pca_blend.blender import channels, compat, workflow
    from pca_blend.blender.sources import Source, read_sources
    from pca_blend.core.method.blend import blend_clips
    from pca_blend.core.method.figures import blend_figures

    sources = [fox_action(bpy_module, name) for name in ("Walk", "Run", "Survey")]
    keys, tracks = action_keys(sources), nla_state(fox)
    active, slot = compat.assigned_action(fox), compat.assigned_slot(fox)
    objects = set(bpy_module.data.objects)
    settings = _pick(bpy_module, fox)
    baked = workflow.bake_scene(bpy_module.context)  # what Bake Blend runs
    action = baked.action
    # on the Fox's own armature: a new action, on a new soloed track on top, one strip
    assert baked.obj == fox and settings.result == fox and settings.result_action == action
    assert set(bpy_module.data.objects) == objects and action not in sources
    track = fox.animation_data.nla_tracks[-1]
    assert (track.name, track.is_solo, [s.action for s in track.strips]) == (action.name, True, [action])
    if compat.is_slotted():
        assert [s.identifier for s in action.slots] == ["OBroot"]
    # the sources untouched: their keys byte for byte, their tracks, the active action and slot
    assert same_keys(keys, action_keys(sources)) and nla_state(fox)[:-1] == tracks
    assert compat.assigned_action(fox) == active and compat.assigned_slot(fox) == slot
    # keyed on Walk's own frames, 0..17 in the 24 fps scene, and the scene's rate left alone
    read = channels.read_action(fox, action)
    np.testing.assert_allclose(read.frames, np.arange(18.0), atol=1e-6)
    assert bpy_module.context.scene.render.fps == 24
    # the same blend as the core computes from the clips read off the Fox
    clips = read_sources(Source(fox, sources[0]), Source(fox, sources[1]))
    expected = blend_clips(clips.clip_a, clips.clip_b, workflow.blend_settings(settings)).clip
    assert _max_rotation_difference_deg(read.clip, expected) < ROTATION_TOLERANCE_DEG
    # Blender plays it on the Fox at once (Survey stays the active action)
    heads = _blender_poses_the_clip(bpy_module, fox, read.clip, read.frames, [0, 6, 11, 17])
    assert np.ptp(heads, axis=0).max() > 10.0
    # its four feet (hind feet and front paws) are found and locked where Walk stands
    result = baked.result
    figures = blend_figures(result)
    assert {result.clip.skeleton.joints[foot.ankle].name for foot in result.cleanup.feet} == FEET
    assert result.cleanup.foot_lock is not None and figures["contact_frames"] > 0
    assert figures["cleanup"]["locked_frames"] > 0


def test_the_foxs_blend_exported_as_gltf_reads_back_with_the_same_keys(fox, bpy_module, tmp_path):
    from pca_blend.blender import compat, workflow

    _pick(bpy_module, fox)
    action = workflow.bake_scene(bpy_module.context).action
    name, slot = action.name, compat.slot_for(fox, action)
    ours = {}
    for curve in compat.action_fcurves(action, slot):
        co = np.empty(2 * len(curve.keyframe_points), dtype=np.float32)
        curve.keyframe_points.foreach_get("co", co)
        ours[(curve.data_path, curve.array_index)] = co.reshape(-1, 2).astype(float)
    tracks = nla_state(fox)
    path = tmp_path / "fox_blend.glb"
    bpy_module.ops.export_scene.gltf(filepath=str(path), export_format='GLB', export_animation_mode='ACTIONS')
    assert nla_state(fox) == tracks  # the exporter gives the solo back
    bpy_module.ops.wm.read_factory_settings(use_empty=True)
    bpy_module.ops.import_scene.gltf(filepath=str(path))
    again_fox = bpy_module.data.objects["root"]
    again = next(a for a in bpy_module.data.actions if a.name in (name, f"{name}_root"))
    theirs = {(c.data_path, c.array_index): c for c in compat.action_fcurves(again, compat.slot_for(again_fox, again))}
    frames = next(iter(ours.values()))[:, 0]

    def values(data_path, size):
        """(F, size) the read-back curves at our key frames (the exporter drops keys of constant curves)."""
        return np.array([[theirs[(data_path, i)].evaluate(float(f)) for i in range(size)] for f in frames])

    rotations = [path for path, index in ours if path.endswith("rotation_quaternion") and index == 0]
    assert len(rotations) == 24
    worst_angle = worst_location = 0.0
    for data_path in rotations:
        q_ours = np.stack([ours[(data_path, i)][:, 1] for i in range(4)], axis=1)
        q_ours /= np.linalg.norm(q_ours, axis=1, keepdims=True)
        q_theirs = values(data_path, 4)
        q_theirs /= np.linalg.norm(q_theirs, axis=1, keepdims=True)
        q_theirs *= np.sign(np.sum(q_ours * q_theirs, axis=1))[:, None]
        # the angle between unit quaternions, free of arccos' loss of precision near 1
        angle = 2.0 * np.arctan2(np.linalg.norm(q_ours - q_theirs, axis=1), np.linalg.norm(q_ours + q_theirs, axis=1))
        worst_angle = max(worst_angle, float(angle.max()))
    for data_path in {path for path, _ in ours if path.endswith("location")}:
        location = np.stack([ours[(data_path, i)][:, 1] for i in range(3)], axis=1)
        worst_location = max(worst_location, float(np.abs(values(data_path, 3) - location).max()))
    assert worst_angle < EXPORT_TOLERANCE_RAD
    assert worst_location < POSITION_TOLERANCE


def test_n_equal_to_k_gives_the_foxs_walk_back_on_its_own_rig(fox, bpy_module):
    """eq11 with n = K is A (Walk) itself: without clean-up the Fox plays Walk again."""
    from pca_blend.blender import channels, workflow

    settings = _pick(bpy_module, fox, recipe="eq11", align='resample', pick_n_by_sigma=False, foot_lock=False,
                     use_clamp=False, use_smooth=False)
    workflow.analyze_scene(settings)
    settings.n_components = len(settings.eigenvalues)
    action = workflow.bake_scene(bpy_module.context).action
    walk = channels.read_action(fox, fox_action(bpy_module, "Walk"))
    back = channels.read_action(fox, action)
    np.testing.assert_allclose(back.frames, walk.frames, atol=1e-6)
    assert _max_rotation_difference_deg(back.clip, walk.clip) < ROTATION_TOLERANCE_DEG
    _blender_poses_the_clip(bpy_module, fox, walk.clip, walk.frames, [0, 5, 9, 17])  # the blend plays as Walk
