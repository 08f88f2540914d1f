"""pca_blend's import keys what Blender's BVH importer keys, and places each clip at its own times.

`pipeline.import_bvh` lets the importer make the armature and action from a one-frame copy of
the file and keys every frame in bulk (`channels.fill_imported_action`). These tests import
each file both ways and compare the armatures and actions a user sees; then a 120 fps and a
30 fps clip imported together: their keys sit at their own times on the base's rate, and
reading them back (and exporting them) gives each file's own frames.
"""

import math
from dataclasses import replace

import numpy as np
import pytest

from conftest import mocap_files, sample_files
from pca_blend.core.io.bvh import read_bvh, write_bvh
from pca_blend.core.rotations.so3 import geodesic_angle
from helpers import max_rotation_difference_deg

pytestmark = pytest.mark.blender

KEY_TOLERANCE = 1e-5  # radians, and file units relative to the clip's largest position
# pca_blend computes each key in float64 from the file: within this of the file's rotation.
OWN_ERROR = 1e-6
# Blender's importer decomposes each key in single precision (mathutils): near gimbal lock
# that alone moves its keys by up to 1.2e-3 rad (a CMU 131_02 thumb keyed at 89.99°). Where
# the two differ by more than KEY_TOLERANCE, pca_blend's key must be the nearer to the file's
# rotation, and such keys must stay rare (this share of them at most: 131_02 has 0.8% on 5.3,
# 1.2% on 4.2, whose importer loses more there).
RARE = 0.02


def _files():
    return [pytest.param(p, id=p.name) for p in sample_files() + mocap_files()]


def _keys(obj):
    """(data path, index) -> (group, co (N, 2), interpolation, handle types, handles) in curve order."""
    import bpy  # noqa: F401

    from pca_blend.blender import compat

    keys = {}
    for curve in compat.fcurves_of(obj):
        points = curve.keyframe_points
        count = len(points)

        def get(prop, width, dtype=np.float32):
            values = np.empty(count * width, dtype=dtype)
            points.foreach_get(prop, values)
            return values.reshape(count, width) if width > 1 else values

        keys[(curve.data_path, curve.array_index)] = {
            "group": curve.group.name if curve.group else None,
            "co": get("co", 2),
            "interpolation": get("interpolation", 1, np.int32),
            "handle_types": np.stack([get("handle_left_type", 1, np.int32), get("handle_right_type", 1, np.int32)]),
            "handles": np.concatenate([get("handle_left", 2), get("handle_right", 2)], axis=1),
        }
    return keys


def _import_both_ways(bpy, path):
    """The armature Blender's importer makes of the whole file, and pca_blend's."""
    from pca_blend.blender import pipeline

    with pipeline.blender_output_silenced():
        assert bpy.ops.import_anim.bvh(filepath=str(path), rotate_mode='NATIVE') == {'FINISHED'}
    importer = bpy.context.view_layer.objects.active
    ours = pipeline.import_bvh(bpy.context, str(path))
    assert ours != importer
    return importer, ours


def _euler_triples(keys, bone):
    return np.stack([keys[(f'pose.bones["{bone}"].rotation_euler', axis)]["co"][:, 1] for axis in range(3)],
                    -1).astype(float)


@pytest.mark.parametrize("path", _files())
def test_the_armature_and_action_are_the_importers(empty_blender, path):
    bpy = empty_blender
    importer, ours = _import_both_ways(bpy, path)
    assert ours.name.split(".")[0] == importer.name.split(".")[0] == path.stem
    assert ours.animation_data.action.name.split(".")[0] == importer.animation_data.action.name.split(".")[0]
    assert [b.name for b in ours.data.bones] == [b.name for b in importer.data.bones]
    for mine, theirs in zip(ours.data.bones, importer.data.bones):
        assert (mine.parent.name if mine.parent else None) == (theirs.parent.name if theirs.parent else None)
        assert mine.use_connect == theirs.use_connect
        np.testing.assert_array_equal(np.array(mine.matrix_local), np.array(theirs.matrix_local))
    assert [p.rotation_mode for p in ours.pose.bones] == [p.rotation_mode for p in importer.pose.bones]
    np.testing.assert_array_equal(np.array(ours.matrix_world), np.array(importer.matrix_world))
    if hasattr(importer.animation_data, "action_slot"):
        # 4.5's importer names the slot after the object, which is "walk_a.001" for the second import
        slot_names = (ours.animation_data.action_slot.name_display, importer.animation_data.action_slot.name_display)
        assert slot_names[0].split(".")[0] == slot_names[1].split(".")[0]


@pytest.mark.parametrize("path", _files())
def test_the_curves_their_groups_frames_interpolation_and_handles_are_the_importers(empty_blender, path):
    importer, ours = _import_both_ways(empty_blender, path)
    theirs, mine = _keys(importer), _keys(ours)
    assert list(mine) == list(theirs)  # the same curves in the same order
    frame_count = read_bvh(path).frame_count
    for key, expected in theirs.items():
        got = mine[key]
        assert got["group"] == expected["group"], key
        assert got["co"].shape == (frame_count, 2)
        np.testing.assert_array_equal(got["co"][:, 0], expected["co"][:, 0])  # frames 1, 2, ...
        np.testing.assert_array_equal(got["interpolation"], expected["interpolation"])
        np.testing.assert_array_equal(got["handle_types"], expected["handle_types"])
        np.testing.assert_array_equal(got["handles"], expected["handles"])


@pytest.mark.parametrize("path", _files())
def test_the_keyed_values_are_the_importers_to_1e5_or_nearer_the_file(empty_blender, path):
    from pca_blend.blender import rigs
    from pca_blend.blender.channels import bone_rotations
    from pca_blend.core.rotations.euler import euler_to_matrix

    importer, ours = _import_both_ways(empty_blender, path)
    clip = read_bvh(path)
    theirs, mine = _keys(importer), _keys(ours)
    rests = rigs.rest_rotations(ours, clip.skeleton)
    keys = differing = 0
    for index, joint in enumerate(clip.skeleton.joints):
        if joint.rotation_order:
            mode = ours.pose.bones[joint.name].rotation_mode
            triples_theirs, triples_mine = _euler_triples(theirs, joint.name), _euler_triples(mine, joint.name)
            rotations_theirs = bone_rotations(mode, triples_theirs)
            rotations_mine = bone_rotations(mode, triples_mine)
            columns = clip.skeleton.joint_rotation_columns(index)
            exact = rests[index].T @ euler_to_matrix(clip.motion[:, columns], joint.rotation_order) @ rests[index]
            error_mine, error_theirs = geodesic_angle(exact, rotations_mine), geodesic_angle(exact, rotations_theirs)
            assert error_mine.max() < OWN_ERROR, joint.name
            # The same triples (the importer's Euler branch, not only its rotations) ...
            apart = (np.abs(triples_mine - triples_theirs).max(axis=-1) >= KEY_TOLERANCE) \
                | (geodesic_angle(rotations_theirs, rotations_mine) >= KEY_TOLERANCE)
            # ... except where the importer's single precision is the difference.
            assert np.all(error_mine[apart] < error_theirs[apart]), joint.name
            keys += clip.frame_count
            differing += int(apart.sum())
        if joint.has_position:
            scale = max(1.0, float(np.abs(clip.motion[:, clip.skeleton.position_columns()]).max()))
            for axis in range(3):
                key = (f'pose.bones["{joint.name}"].location', axis)
                np.testing.assert_allclose(mine[key]["co"][:, 1], theirs[key]["co"][:, 1], rtol=0,
                                           atol=KEY_TOLERANCE * scale)
    assert differing <= RARE * keys


def _at_rate(clip, frame_time, name):
    return replace(clip, frame_time=frame_time, name=name)


@pytest.fixture
def two_rates(tmp_path, samples):
    """A 120 fps clip (A) and a 30 fps clip (B): the sample walks with those frame times."""
    fast, slow = tmp_path / "fast_120.bvh", tmp_path / "slow_30.bvh"
    write_bvh(_at_rate(read_bvh(samples[0]), 1 / 120, "fast_120"), fast)
    write_bvh(_at_rate(read_bvh(samples[1]), 1 / 30, "slow_30"), slow)
    return fast, slow


def _frames(obj):
    from pca_blend.blender import compat

    curve = compat.fcurves_of(obj)[0]
    co = np.empty(2 * len(curve.keyframe_points), dtype=np.float32)
    curve.keyframe_points.foreach_get("co", co)
    return co[0::2].astype(float)


def _assert_reads_back_as(clip, expected):
    assert clip.frame_count == expected.frame_count
    assert clip.frame_time == pytest.approx(expected.frame_time, rel=1e-6)
    assert max_rotation_difference_deg(clip, expected) < math.degrees(KEY_TOLERANCE)
    columns = expected.skeleton.position_columns()
    scale = max(1.0, float(np.abs(expected.motion[:, columns]).max()))
    np.testing.assert_allclose(clip.motion[:, columns], expected.motion[:, columns], rtol=0,
                               atol=KEY_TOLERANCE * scale)


@pytest.mark.parametrize("base", ["a", "b"])
def test_clips_of_two_rates_are_keyed_at_their_own_times_on_the_bases_rate(empty_blender, two_rates, base):
    from pca_blend.blender import pipeline

    fast, slow = two_rates
    clip_fast, clip_slow = read_bvh(fast), read_bvh(slow)
    obj_fast, obj_slow = pipeline.import_bvh_pair(empty_blender.context, str(fast), str(slow), base)
    scene = empty_blender.context.scene
    base_clip = clip_fast if base == "a" else clip_slow
    assert scene.render.fps / scene.render.fps_base == pytest.approx(1 / base_clip.frame_time)
    # frame = 1 + t / scene frame time: 120 fps on a 30 fps scene keys every quarter frame, 30 on 120 every 4.
    fast_step, slow_step = (1.0, 4.0) if base == "a" else (0.25, 1.0)
    np.testing.assert_allclose(_frames(obj_fast), 1 + fast_step * np.arange(clip_fast.frame_count), atol=1e-4)
    np.testing.assert_allclose(_frames(obj_slow), 1 + slow_step * np.arange(clip_slow.frame_count), atol=1e-4)
    # Both play to the end: the range reaches the later last key (A's 240 frames last 2 s, B's 8 s).
    last = max(1 + fast_step * (clip_fast.frame_count - 1), 1 + slow_step * (clip_slow.frame_count - 1))
    assert (scene.frame_start, scene.frame_end) == (1, math.ceil(last - 1e-6))
    for obj, clip in ((obj_fast, clip_fast), (obj_slow, clip_slow)):
        _assert_reads_back_as(pipeline.extract_clip(obj), clip)


def test_export_of_a_clip_keyed_on_another_rate_writes_its_own_frame_time(empty_blender, two_rates, tmp_path):
    from pca_blend.blender import pipeline

    fast, slow = two_rates
    obj_fast, _ = pipeline.import_bvh_pair(empty_blender.context, str(fast), str(slow), "b")  # a 30 fps scene
    exported = tmp_path / "exported.bvh"
    pipeline.export_bvh(obj_fast, str(exported))
    again = read_bvh(exported)
    assert again.frame_time == pytest.approx(1 / 120, rel=1e-6)
    _assert_reads_back_as(again, read_bvh(fast))


def test_the_panels_import_places_the_clips_as_import_bvh_pair_does(scene, bpy_module, two_rates):
    fast, slow = two_rates
    assert bpy_module.ops.pca_blend.import_pair(filepath_a=str(fast), filepath_b=str(slow)) == {'FINISHED'}
    settings = bpy_module.context.scene.pca_blend
    assert bpy_module.context.scene.render.fps == 30  # B is the base by default
    np.testing.assert_allclose(_frames(settings.source_a), 1 + 0.25 * np.arange(read_bvh(fast).frame_count),
                               atol=1e-4)
    np.testing.assert_allclose(_frames(settings.source_b), 1 + np.arange(read_bvh(slow).frame_count), atol=1e-4)
