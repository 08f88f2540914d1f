"""Live: the message bus' notification and the timer's one re-bake, what it keeps between
re-bakes and what makes it read and pair again, and keys overwritten in place."""

import numpy as np
import pytest

from helpers import fcurve_keys, max_rotation_difference_deg, same_keys
from pca_blend.core.method.blend import BlendSettings, blend_clips

properties = pytest.importorskip("pca_blend.blender.properties")

pytestmark = pytest.mark.blender


@pytest.fixture
def live_result(scene, samples, bpy_module):
    """The samples imported, baked onto a new armature with n = 3, Live on."""
    from pca_blend.blender import live

    path_a, path_b = samples
    assert bpy_module.ops.pca_blend.import_pair(filepath_a=str(path_a), filepath_b=str(path_b)) == {'FINISHED'}
    settings = scene.pca_blend
    settings.pick_n_by_sigma, settings.n_components = False, 3
    assert bpy_module.ops.pca_blend.bake() == {'FINISHED'}
    settings.live = True
    yield settings
    live.unregister()  # the timer a notification registered: background mode never runs it
    live.register()


@pytest.fixture
def counted(monkeypatch):
    """How often the sources are read and paired (the stages Live keeps)."""
    from pca_blend.blender import live_cache, workflow

    calls = {"read": 0, "pair": 0}
    real_read, real_pair = workflow.read_sources, live_cache.prepare_pair

    def read(*args, **kwargs):
        calls["read"] += 1
        return real_read(*args, **kwargs)

    def pair(*args, **kwargs):
        calls["pair"] += 1
        return real_pair(*args, **kwargs)

    monkeypatch.setattr(workflow, "read_sources", read)
    monkeypatch.setattr(live_cache, "prepare_pair", pair)
    return calls


def _expected(settings, **chosen):
    from pca_blend.blender import pipeline

    return blend_clips(pipeline.extract_clip(settings.source_a), pipeline.extract_clip(settings.source_b),
                       BlendSettings(**chosen)).clip


def _notify_and_run(bpy_module):
    """What Blender does for a change in the UI: the message bus' call, then the timer."""
    from pca_blend.blender import live

    live.notify()
    assert bpy_module.app.timers.is_registered(live.run_pending)
    live.run_pending()


def test_a_dragged_slider_makes_one_rebake_with_the_last_value(live_result, bpy_module, monkeypatch):
    from pca_blend.blender import live, workflow

    rebakes = []
    real = workflow.bake_scene
    monkeypatch.setattr(workflow, "bake_scene", lambda *a, **k: rebakes.append(1) or real(*a, **k))
    for n in (4, 5, 6, 7):  # a drag: the message bus tells of each value
        live_result.n_components = n
        live.notify()
    assert rebakes == [] and live.is_pending()
    live.run_pending()  # the timer, once
    assert rebakes == [1] and not live.is_pending()
    live.run_pending()  # nothing changed since: nothing to do
    assert rebakes == [1]
    assert live_result.result.animation_data.action.name == "walk_a+walk_b eq11 n=7"
    assert max_rotation_difference_deg(_expected(live_result, n_components=7),
                                       _extract(live_result.result)) < 0.001


def _extract(obj):
    from pca_blend.blender import pipeline

    return pipeline.extract_clip(obj)


@pytest.mark.parametrize("change, chosen", [
    ({"n_components": 6}, {"n_components": 6}),
    ({"pick_n_by_sigma": True, "sigma_target": 0.95}, {"sigma": 0.95}),
    ({"recipe": "eq13"}, {"recipe": "eq13", "n_components": 3}),
    ({"use_smooth": True, "smooth_hz": 5.0}, {"smooth_hz": 5.0, "n_components": 3}),
    ({"foot_lock": False, "use_clamp": False}, {"foot_lock": False, "clamp_deg": None, "n_components": 3}),
])
def test_a_change_of_n_sigma_recipe_or_cleanup_reads_and_pairs_nothing_again(live_result, bpy_module, counted,
                                                                              change, chosen):
    for name, value in change.items():
        setattr(live_result, name, value)
    _notify_and_run(bpy_module)
    assert live_result.live_status.startswith("Live: '"), live_result.live_status
    assert counted == {"read": 0, "pair": 0}
    assert max_rotation_difference_deg(_expected(live_result, **chosen), _extract(live_result.result)) < 0.001


def test_a_change_of_alignment_pairs_again_without_reading_again(live_result, bpy_module, counted):
    live_result.align = "resample"
    _notify_and_run(bpy_module)
    assert counted == {"read": 0, "pair": 1}
    expected = _expected(live_result, n_components=3, align="resample")
    assert max_rotation_difference_deg(expected, _extract(live_result.result)) < 0.001


def test_an_edit_of_a_source_action_reads_and_pairs_again(live_result, bpy_module, counted):
    from pca_blend.blender import compat

    curve = next(c for c in compat.fcurves_of(live_result.source_a) if c.data_path.endswith('["Spine"].rotation_euler'))
    curve.keyframe_points[10].co[1] += 0.3  # an animator's edit of A, in the middle of the clip
    curve.update()
    _notify_and_run(bpy_module)
    assert counted == {"read": 1, "pair": 1}
    assert max_rotation_difference_deg(_expected(live_result, n_components=3), _extract(live_result.result)) < 0.001


@pytest.mark.parametrize("edit", ["rest pose", "rotation mode", "frame rate", "another action"])
def test_what_reading_a_source_sees_is_in_its_fingerprint(live_result, bpy_module, edit):
    from pca_blend.blender import live_cache, workflow

    scene = bpy_module.context.scene
    sources = workflow.scene_sources(live_result)
    before = live_cache.sources_key(sources, "b", scene)
    obj = live_result.source_b
    if edit == "rest pose":
        bpy_module.context.view_layer.objects.active = obj
        bpy_module.ops.object.mode_set(mode='EDIT')
        obj.data.edit_bones["Spine"].roll += 0.2
        bpy_module.ops.object.mode_set(mode='OBJECT')
    elif edit == "rotation mode":
        obj.pose.bones["Spine"].rotation_mode = 'XYZ'
    elif edit == "frame rate":
        scene.render.fps += 1
    else:
        live_result.action_b = obj.animation_data.action.copy()
    assert live_cache.sources_key(workflow.scene_sources(live_result), "b", scene) != before


def test_live_overwrites_the_keys_in_place(live_result, bpy_module):
    from pca_blend.blender import compat

    result = live_result.result
    curves = {(c.data_path, c.array_index): c.as_pointer() for c in compat.fcurves_of(result)}
    keys = fcurve_keys(result)
    live_result.n_components = 8
    _notify_and_run(bpy_module)
    assert {(c.data_path, c.array_index): c.as_pointer() for c in compat.fcurves_of(result)} == curves
    after = fcurve_keys(result)
    assert after.keys() == keys.keys() and not same_keys(keys, after)
    assert all(np.array_equal(after[k][0::2], keys[k][0::2]) for k in keys)  # the same frames


def test_live_off_marks_nothing_and_starts_no_timer(live_result, bpy_module):
    from pca_blend.blender import live

    live_result.live = False
    live.unregister()
    live.register()
    live_result.n_components = 5
    live.notify()
    assert not live.is_pending() and not bpy_module.app.timers.is_registered(live.run_pending)


def test_live_never_rekeys_a_source_even_after_the_cache_was_filled(live_result, bpy_module):
    source = live_result.source_b
    keys = fcurve_keys(source)
    live_result.result = source  # a source picked as the result
    live_result.n_components = 5
    _notify_and_run(bpy_module)
    assert "bake a result" in live_result.live_status and same_keys(keys, fcurve_keys(source))
