"""The sidebar's operators end to end through bpy.ops, on the bundled samples."""

import math

import numpy as np
import pytest

from pca_blend.core.method.blend import BlendSettings, blend_clips
from helpers import draw_panel, fcurve_keys, max_rotation_difference_deg
from pca_blend.core.io.bvh import read_bvh

properties = pytest.importorskip("pca_blend.blender.properties")

pytestmark = pytest.mark.blender


def _datablocks(bpy):
    return {kind: sorted(i.name for i in getattr(bpy.data, kind))
            for kind in ("objects", "armatures", "actions", "meshes", "collections")}


def test_import_pair_makes_two_armatures_and_sets_the_scene_to_the_clips(imported, scene, samples):
    clip_a, clip_b = (read_bvh(p) for p in samples)
    assert imported.source_a.type == 'ARMATURE' and imported.source_b.type == 'ARMATURE'
    assert imported.source_a != imported.source_b
    assert scene.render.fps / scene.render.fps_base == pytest.approx(1.0 / clip_b.frame_time)
    # A (50 fps) is keyed at its own times on B's 60 fps: its last key, 239 * 1.2 frames on, ends the range.
    last_a = 1 + (clip_a.frame_count - 1) * clip_a.frame_time / clip_b.frame_time
    assert (scene.frame_start, scene.frame_end) == (1, math.ceil(last_a - 1e-6))


def test_analyze_keeps_the_eigenvalues_and_picks_n_from_the_sigma_target(imported, bpy_module):
    imported.sigma_target = 0.9
    assert bpy_module.ops.pca_blend.analyze() == {'FINISHED'}
    eigenvalues = properties.eigenvalue_list(imported)
    assert len(eigenvalues) == 60  # the paper's K: 20 joints x 3 rotation channels
    assert eigenvalues == sorted(eigenvalues, reverse=True)
    sigma = np.concatenate([[0.0], np.cumsum(eigenvalues)]) / sum(eigenvalues)
    n = properties.effective_n(imported)
    assert sigma[n] >= 0.9 - 1e-6 and (n == 0 or sigma[n - 1] < 0.9)


def test_changing_n_changes_the_sigma_shown_at_once(imported, bpy_module):
    bpy_module.ops.pca_blend.analyze()
    imported.pick_n_by_sigma = False
    eigenvalues = np.array(properties.eigenvalue_list(imported))
    for n in (0, 1, 3, 10):
        imported.n_components = n
        assert properties.sigma_reached(imported) == pytest.approx(eigenvalues[:n].sum() / eigenvalues.sum(), abs=1e-6)


def test_setting_a_sigma_target_picks_n(imported, bpy_module):
    bpy_module.ops.pca_blend.analyze()
    imported.pick_n_by_sigma = True
    eigenvalues = np.array(properties.eigenvalue_list(imported))
    picked = []
    for target in (0.5, 0.8, 0.99):
        imported.sigma_target = target
        n = properties.effective_n(imported)
        assert properties.sigma_reached(imported) >= target - 1e-6
        assert eigenvalues[:n - 1].sum() / eigenvalues.sum() < target  # the smallest such n
        picked.append(n)
    assert picked == sorted(picked) and picked[0] < picked[-1]


def test_a_bake_by_sigma_target_uses_the_n_it_picks(imported, bpy_module):
    from pca_blend.blender import compat

    imported.pick_n_by_sigma = True
    imported.sigma_target = 0.8
    bpy_module.ops.pca_blend.analyze()
    n = properties.effective_n(imported)
    bpy_module.ops.pca_blend.bake()
    assert compat.assigned_action(imported.result).name == f"walk_a+walk_b eq11 n={n}"


def test_bake_makes_a_new_armature_with_a_named_action_and_leaves_the_sources_alone(imported, bpy_module):
    from pca_blend.blender import compat

    sources = imported.source_a, imported.source_b
    actions = [compat.assigned_action(o) for o in sources]
    keys_before = [fcurve_keys(o) for o in sources]
    imported.recipe = "eq11"
    bpy_module.ops.pca_blend.analyze()
    imported.pick_n_by_sigma = False
    imported.n_components = 5
    assert bpy_module.ops.pca_blend.bake() == {'FINISHED'}

    result = imported.result
    assert result not in sources and result.type == 'ARMATURE'
    assert compat.assigned_action(result).name == "walk_a+walk_b eq11 n=5"
    assert result.data not in (sources[0].data, sources[1].data)
    for obj, action, before in zip(sources, actions, keys_before):
        assert compat.assigned_action(obj) == action
        after = fcurve_keys(obj)
        assert after.keys() == before.keys()
        assert all(np.array_equal(after[k], before[k]) for k in before)


def test_bake_carries_the_core_blend_of_the_extracted_clips(imported, bpy_module):
    from pca_blend.blender import pipeline

    imported.recipe = "eq13"
    bpy_module.ops.pca_blend.analyze()
    imported.pick_n_by_sigma = False
    imported.n_components = 4
    bpy_module.ops.pca_blend.bake()
    expected = blend_clips(pipeline.extract_clip(imported.source_a), pipeline.extract_clip(imported.source_b),
                           BlendSettings(recipe="eq13", n_components=4)).clip
    baked = pipeline.extract_clip(imported.result)
    assert max_rotation_difference_deg(expected, baked) < 0.001
    columns = expected.skeleton.position_columns()
    np.testing.assert_allclose(baked.motion[:, columns], expected.motion[:, columns], atol=1e-3)


def test_a_custom_recipe_bakes_like_its_preset(imported, bpy_module):
    from pca_blend.blender import pipeline

    bpy_module.ops.pca_blend.analyze()
    imported.pick_n_by_sigma = False
    imported.n_components = 3
    imported.recipe = "eq11"
    bpy_module.ops.pca_blend.bake()
    preset = pipeline.extract_clip(imported.result)
    imported.recipe = "CUSTOM"
    imported.custom_recipe = "B.rest + A.top - mean"
    bpy_module.ops.pca_blend.bake()
    custom = pipeline.extract_clip(imported.result)
    assert max_rotation_difference_deg(preset, custom) < 1e-6


def test_a_bad_custom_recipe_is_reported_and_bakes_nothing(imported, bpy_module):
    imported.recipe = "CUSTOM"
    imported.custom_recipe = "A.top + B.rst"
    before = _datablocks(bpy_module)
    with pytest.raises(RuntimeError, match="unknown name 'B.rst'"):
        bpy_module.ops.pca_blend.bake()
    assert _datablocks(bpy_module) == before


def test_n_beyond_k_is_refused_before_the_analysis(imported, bpy_module, monkeypatch):
    from pca_blend.blender import live_cache

    imported.pick_n_by_sigma = False
    imported.n_components = 61
    before = _datablocks(bpy_module)
    live_cache.clear()
    monkeypatch.setattr(live_cache, "prepare_pair", lambda *a, **k: pytest.fail("paired before the check"))
    with pytest.raises(RuntimeError, match="between 0 and K=60"):
        bpy_module.ops.pca_blend.bake()
    assert _datablocks(bpy_module) == before


def test_once_analysed_n_is_limited_to_k(imported, bpy_module):
    from pca_blend.blender import compat, live

    imported.pick_n_by_sigma = False
    imported.n_components = 61
    bpy_module.ops.pca_blend.analyze()
    assert imported.n_components == 60 and properties.effective_n(imported) == 60
    imported.n_components = 75  # dragged past K in the panel: the message bus keeps it at K
    assert properties.n_is_limited(imported)
    texts = [kw.get("text", "") for name, _, kw in draw_panel(bpy_module) if name == "label"]
    assert "n is limited to K = 60" in texts and any("K = 60   n = 60" in t for t in texts)
    live.notify()
    assert imported.n_components == 60 and not properties.n_is_limited(imported)
    assert bpy_module.ops.pca_blend.bake() == {'FINISHED'}
    assert compat.assigned_action(imported.result).name == "walk_a+walk_b eq11 n=60"


def test_after_analyze_the_stored_n_is_the_one_sigma_picked(imported, bpy_module):
    from pca_blend.blender import live

    imported.pick_n_by_sigma, imported.n_components, imported.sigma_target = True, 40, 0.8
    bpy_module.ops.pca_blend.analyze()
    picked = properties.effective_n(imported)
    assert picked != 40 and imported.n_components == picked  # one truth: what the panel shows is kept
    imported.sigma_target = 0.99
    live.notify()  # what the message bus calls
    assert imported.n_components == properties.effective_n(imported) > picked
    imported.pick_n_by_sigma = False  # switching to n by hand starts from σ's pick
    assert properties.effective_n(imported) == imported.n_components


def test_export_writes_the_inputs_layout_and_keeps_edits_made_after_the_bake(imported, bpy_module, tmp_path,
                                                                            samples):
    from pca_blend.blender import compat, pipeline

    bpy_module.ops.pca_blend.bake()
    result = imported.result
    as_baked = pipeline.extract_clip(result)
    curve = next(c for c in compat.fcurves_of(result) if c.data_path.endswith('["Hips"].location'))
    curve.keyframe_points[0].co[1] += 5.0  # an animator's edit after the bake
    curve.update()
    path = tmp_path / "out.bvh"
    assert bpy_module.ops.pca_blend.export_bvh(filepath=str(path)) == {'FINISHED'}

    written, base = read_bvh(path), read_bvh(samples[1])
    assert [(j.name, j.parent, j.channels) for j in written.skeleton.joints] == \
           [(j.name, j.parent, j.channels) for j in base.skeleton.joints]
    assert written.frame_count == base.frame_count and written.frame_time == pytest.approx(base.frame_time)
    assert max_rotation_difference_deg(as_baked, written) < 0.001
    moved = np.linalg.norm(written.motion[0, :3] - as_baked.motion[0, :3])
    assert moved == pytest.approx(5.0, abs=1e-3)  # the edit, in the file's axes
    np.testing.assert_allclose(written.motion[1:, :3], as_baked.motion[1:, :3], atol=1e-3)


def test_export_refuses_an_existing_file_without_overwrite(imported, bpy_module, tmp_path):
    bpy_module.ops.pca_blend.bake()
    path = tmp_path / "out.bvh"
    path.write_text("mine")
    with pytest.raises(RuntimeError, match="exists"):
        bpy_module.ops.pca_blend.export_bvh(filepath=str(path))
    assert path.read_text() == "mine"
    assert bpy_module.ops.pca_blend.export_bvh(filepath=str(path), overwrite=True) == {'FINISHED'}
    assert read_bvh(path).frame_count > 0


def test_importing_a_truncated_file_is_reported_and_adds_nothing(scene, bpy_module, samples, tmp_path):
    broken = tmp_path / "broken.bvh"
    broken.write_text(samples[0].read_text()[:-2000])
    before = _datablocks(bpy_module)
    with pytest.raises(RuntimeError, match="broken.bvh"):
        bpy_module.ops.pca_blend.import_pair(filepath_a=str(samples[0]), filepath_b=str(broken))
    assert _datablocks(bpy_module) == before


def test_importing_clips_of_different_skeletons_is_reported_and_adds_nothing(scene, bpy_module, samples,
                                                                              tmp_path):
    renamed = tmp_path / "renamed.bvh"
    renamed.write_text(samples[1].read_text().replace("LeftHand", "LeftPaw"))
    before = _datablocks(bpy_module)
    with pytest.raises(RuntimeError, match="joint 'LeftHand' is in A but not in B"):
        bpy_module.ops.pca_blend.import_pair(filepath_a=str(samples[0]), filepath_b=str(renamed))
    assert _datablocks(bpy_module) == before


def test_analyze_and_bake_explain_why_they_cannot_run_without_sources(scene, bpy_module):
    assert not bpy_module.ops.pca_blend.analyze.poll()
    assert not bpy_module.ops.pca_blend.bake.poll()
    assert not bpy_module.ops.pca_blend.export_bvh.poll()


def test_operators_declare_undo(addon):
    from pca_blend.blender import operators

    for cls in operators.classes:
        assert {'REGISTER', 'UNDO'} <= cls.bl_options, cls.__name__


def test_panel_shows_k_sigma_and_the_recipe_formula(imported, bpy_module):
    bpy_module.ops.pca_blend.analyze()
    imported.recipe = "eq13"
    texts = [kw.get("text", "") for name, _, kw in draw_panel(bpy_module) if name == "label"]
    assert any("K = 60" in t and f"n = {properties.effective_n(imported)}" in t and f"{properties.sigma_reached(imported):.4f}" in t
               for t in texts)
    assert "A.rest - mean + B.top" in texts or "A.rest + B.top - mean" in texts
    operators = [args[0] for name, args, _ in draw_panel(bpy_module) if name == "operator"]
    assert operators == ["pca_blend.import_pair", "pca_blend.add_foot", "pca_blend.analyze", "pca_blend.bake",
                         "pca_blend.compare", "pca_blend.export_bvh"]


def test_panel_draws_the_sigma_curve_as_bars_with_n_marked(imported, bpy_module):
    bpy_module.ops.pca_blend.analyze()
    imported.pick_n_by_sigma = False
    imported.n_components = 3
    eigenvalues = np.array(properties.eigenvalue_list(imported))
    sigma = np.concatenate([[0.0], np.cumsum(eigenvalues)]) / eigenvalues.sum()
    passing = np.flatnonzero(sigma > 0.999)
    expected_count = min(20, int(passing[0]) if passing.size else len(eigenvalues))
    bars = [kw for name, _, kw in draw_panel(bpy_module) if name == "progress"]
    assert len(bars) == expected_count
    np.testing.assert_allclose([bar["factor"] for bar in bars], sigma[1:expected_count + 1], atol=1e-6)
    marked = [i + 1 for i, bar in enumerate(bars) if "◀ n" in bar["text"]]
    assert marked == [3]


def test_analyze_refuses_a_source_that_is_not_an_armature(imported, bpy_module):
    empty = bpy_module.data.objects.new("not an armature", None)
    bpy_module.context.scene.collection.objects.link(empty)
    imported.source_a = empty
    assert not bpy_module.ops.pca_blend.analyze.poll()
    assert not bpy_module.ops.pca_blend.bake.poll()


@pytest.mark.parametrize("mode, facing", [("resample", False), ("dtw", True)])
def test_bake_follows_the_alignment_and_facing_settings(imported, bpy_module, mode, facing):
    from pca_blend.blender import pipeline

    imported.align, imported.align_facing = mode, facing
    imported.pick_n_by_sigma = False
    imported.n_components = 4
    assert bpy_module.ops.pca_blend.bake() == {'FINISHED'}
    expected = blend_clips(pipeline.extract_clip(imported.source_a), pipeline.extract_clip(imported.source_b),
                           BlendSettings(recipe="eq11", n_components=4, align=mode, align_facing=facing)).clip
    assert max_rotation_difference_deg(expected, pipeline.extract_clip(imported.result)) < 0.001



def _bake_for_comparison(imported, bpy_module):
    imported.pick_n_by_sigma = False
    imported.n_components = 3
    assert bpy_module.ops.pca_blend.bake() == {'FINISHED'}
    return imported.source_a, imported.source_b, imported.result


def test_compare_overlays_the_three_armatures_in_their_own_bone_colours(imported, bpy_module):

    a, b, result = _bake_for_comparison(imported, bpy_module)
    keys = [fcurve_keys(o) for o in (a, b)]
    assert bpy_module.ops.pca_blend.compare(mode='OVERLAY') == {'FINISHED'}
    colours = {obj.name: {pb.color.palette for pb in obj.pose.bones} for obj in (a, b, result)}
    assert colours == {a.name: {'THEME04'}, b.name: {'THEME02'}, result.name: {'THEME03'}}
    assert all(tuple(o.delta_location) == (0.0, 0.0, 0.0) for o in (a, b, result))
    assert all(o.show_in_front for o in (a, b, result))
    for obj, before in zip((a, b), keys):  # the sources' animation is left alone
        after = fcurve_keys(obj)
        assert all(np.array_equal(after[k], before[k]) for k in before)
    assert all(bone.color.palette == 'DEFAULT' for bone in a.data.bones)  # and their armature data


def test_compare_side_by_side_steps_them_apart_and_overlay_puts_them_back(imported, bpy_module):
    a, b, result = _bake_for_comparison(imported, bpy_module)
    a.delta_location = (0.0, 2.0, 0.0)  # the user's own offset survives the comparison
    bpy_module.ops.pca_blend.compare(mode='SIDE_BY_SIDE')
    xs = [o.delta_location[0] for o in (a, result, b)]
    assert xs[0] < xs[1] == 0.0 < xs[2] and xs[2] - xs[1] == pytest.approx(xs[1] - xs[0])
    assert a.delta_location[1] == 2.0
    bpy_module.ops.pca_blend.compare(mode='OVERLAY')
    assert tuple(a.delta_location) == (0.0, 2.0, 0.0) and result.delta_location[0] == 0.0


def _looks(objects):
    return [(o.show_in_front, tuple(o.delta_location), set(o.keys()),
             {pb.name: (pb.color.palette, tuple(pb.color.custom.normal)) for pb in o.pose.bones}) for o in objects]


@pytest.mark.parametrize("mode", ['OVERLAY', 'SIDE_BY_SIDE'])
def test_compare_leaves_nothing_on_the_armatures_and_reset_gives_their_own_look_back(imported, bpy_module, mode):
    a, b, result = _bake_for_comparison(imported, bpy_module)
    a.delta_location = (0.0, 2.0, 0.0)  # the user's own offset,
    b.show_in_front = True  # drawing
    b.pose.bones[0].color.palette = 'CUSTOM'  # and bone colours
    b.pose.bones[0].color.custom.normal = (0.1, 0.2, 0.3)
    before = _looks((a, b, result))
    assert not bpy_module.ops.pca_blend.compare_reset.poll()
    bpy_module.ops.pca_blend.compare(mode=mode)
    bpy_module.ops.pca_blend.compare(mode='SIDE_BY_SIDE' if mode == 'OVERLAY' else 'OVERLAY')  # switched over
    assert all(set(o.keys()) == keys for o, (_, _, keys, _) in zip((a, b, result), before))  # no custom property
    assert bpy_module.ops.pca_blend.compare_reset() == {'FINISHED'}
    assert _looks((a, b, result)) == before
    assert not bpy_module.ops.pca_blend.compare_reset.poll()  # Compare is off


def test_a_result_rebaked_while_compared_is_reset_too(imported, bpy_module):
    from pca_blend.blender import live

    a, b, result = _bake_for_comparison(imported, bpy_module)
    before = _looks((a, b, result))
    bpy_module.ops.pca_blend.compare(mode='SIDE_BY_SIDE')
    imported.live = True
    imported.n_components = 4
    assert live.rebake_if_live(bpy_module.context)  # renames the result: Reset still finds it
    bpy_module.ops.pca_blend.compare_reset()
    assert _looks((a, b, result)) == before


def test_the_panel_offers_reset_while_comparing(imported, bpy_module):
    _bake_for_comparison(imported, bpy_module)
    bpy_module.ops.pca_blend.compare(mode='OVERLAY')
    operators = [args[0] for name, args, _ in draw_panel(bpy_module) if name == "operator"]
    assert "pca_blend.compare_reset" in operators
    bpy_module.ops.pca_blend.compare_reset()
    assert "pca_blend.compare_reset" not in [args[0] for name, args, _ in draw_panel(bpy_module) if name == "operator"]


def _all_datablocks(bpy):
    return {name: sorted(i.as_pointer() for i in getattr(bpy.data, name))
            for name in ("objects", "armatures", "actions")}


def test_live_rebakes_the_result_in_place_when_a_setting_changes(imported, bpy_module):
    from pca_blend.blender import compat, live, pipeline

    a, b, result = _bake_for_comparison(imported, bpy_module)
    action = compat.assigned_action(result)
    before = _all_datablocks(bpy_module)
    imported.live = True
    imported.recipe = "eq13"
    imported.n_components = 6
    assert live.rebake_if_live(bpy_module.context)  # what the message bus calls in the UI
    assert imported.result == result and compat.assigned_action(result) == action
    assert action.name == "walk_a+walk_b eq13 n=6"
    assert _all_datablocks(bpy_module) == before  # nothing piles up
    expected = blend_clips(pipeline.extract_clip(a), pipeline.extract_clip(b),
                           BlendSettings(recipe="eq13", n_components=6)).clip
    assert max_rotation_difference_deg(expected, pipeline.extract_clip(result)) < 0.001


def test_live_off_leaves_the_result_alone(imported, bpy_module):
    from pca_blend.blender import live

    _, _, result = _bake_for_comparison(imported, bpy_module)
    keys = fcurve_keys(result)
    imported.live = False
    imported.n_components = 7
    assert not live.rebake_if_live(bpy_module.context)
    after = fcurve_keys(result)
    assert all(np.array_equal(after[k], keys[k]) for k in keys)


def test_a_live_error_is_shown_in_the_panel_not_raised(imported, bpy_module):
    from pca_blend.blender import live

    _bake_for_comparison(imported, bpy_module)
    imported.live = True
    imported.recipe = "CUSTOM"
    imported.custom_recipe = "A.top +"
    assert not live.rebake_if_live(bpy_module.context)
    assert imported.live_status.startswith("Live: recipe 'A.top +'")


def test_an_exported_result_reimports_into_blender_as_the_result(imported, bpy_module, tmp_path):
    from pca_blend.blender import pipeline

    bpy_module.ops.pca_blend.bake()
    result = pipeline.extract_clip(imported.result)
    path = tmp_path / "blend.bvh"
    bpy_module.ops.pca_blend.export_bvh(filepath=str(path))
    again = pipeline.extract_clip(pipeline.import_bvh(bpy_module.context, str(path)))
    assert again.frame_count == result.frame_count
    assert max_rotation_difference_deg(result, again) < 0.05
    np.testing.assert_allclose(again.motion[:, :3], result.motion[:, :3], atol=1e-3)


def test_live_never_rekeys_a_source_picked_as_the_result(imported, bpy_module):
    from pca_blend.blender import live

    _bake_for_comparison(imported, bpy_module)
    source = imported.source_b
    keys = fcurve_keys(source)
    imported.result = source
    imported.live = True
    assert not live.rebake_if_live(bpy_module.context)
    assert "bake a result" in imported.live_status
    after = fcurve_keys(source)
    assert all(np.array_equal(after[k], keys[k]) for k in keys)


def test_live_asks_for_a_bake_after_the_base_changed(imported, bpy_module):
    from pca_blend.blender import live

    _, _, result = _bake_for_comparison(imported, bpy_module)
    keys = fcurve_keys(result)
    imported.live = True
    imported.base = 'A'  # the result's bones are B's: it cannot carry A's timeline in place
    assert not live.rebake_if_live(bpy_module.context)
    after = fcurve_keys(result)
    assert all(np.array_equal(after[k], keys[k]) for k in keys)


def test_a_deleted_result_is_no_result(imported, bpy_module):
    from pca_blend.blender import live

    _, _, result = _bake_for_comparison(imported, bpy_module)
    bpy_module.context.scene.collection.objects.unlink(result)
    for collection in result.users_collection:
        collection.objects.unlink(result)
    assert not bpy_module.ops.pca_blend.export_bvh.poll()
    assert not bpy_module.ops.pca_blend.compare.poll()
    imported.live = True
    assert not live.rebake_if_live(bpy_module.context)


def test_a_bake_after_a_comparison_starts_clean(imported, bpy_module):
    _bake_for_comparison(imported, bpy_module)
    bpy_module.ops.pca_blend.compare(mode='SIDE_BY_SIDE')
    assert bpy_module.ops.pca_blend.bake() == {'FINISHED'}
    fresh = imported.result
    assert {pb.color.palette for pb in fresh.pose.bones} == {'DEFAULT'}
    assert not fresh.show_in_front and tuple(fresh.delta_location) == (0.0, 0.0, 0.0)


def test_a_bake_plays_at_the_base_clips_frame_rate(imported, bpy_module, samples):
    scene = bpy_module.context.scene
    imported.base = 'A'  # the samples: A at 50 fps, B at 60 fps
    bpy_module.ops.pca_blend.bake()
    assert scene.render.fps / scene.render.fps_base == pytest.approx(1.0 / read_bvh(samples[0]).frame_time)
