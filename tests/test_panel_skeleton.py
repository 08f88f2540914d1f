"""The panel's rotation space, up axis and feet pickers, and what the operators report."""

import types

import numpy as np
import pytest

from pca_blend.core.io.bvh import read_bvh
from helpers import draw_panel

properties = pytest.importorskip("pca_blend.blender.properties")

pytestmark = pytest.mark.blender


def _run(operator_class, context):
    """An operator's execute with a stand-in self that records its reports."""
    reports = []
    stand_in = types.SimpleNamespace(report=lambda kinds, message: reports.append((set(kinds), message)))
    result = operator_class.execute(stand_in, context)
    return result, reports


def test_the_rotation_space_reaches_the_bake(imported, bpy_module):
    from pca_blend.blender import workflow

    for space in ("euler", "tangent"):
        imported.space = space
        baked = workflow.bake_scene(bpy_module.context)
        assert baked.result.pair.space.name == space


def test_the_up_axis_and_picked_feet_reach_the_analysis(imported, bpy_module):
    from pca_blend.blender import workflow

    imported.up = 'y'
    for name in ("LeftFoot", "RightFoot"):
        bpy_module.ops.pca_blend.add_foot()
        imported.feet[-1].name = name
    pair = workflow.analyze_scene(imported).pair
    gait = pair.base_gait
    names = [pair.base_clip.skeleton.joints[foot.ankle].name for foot in gait.feet]
    assert pair.up == "y" and names == ["LeftFoot", "RightFoot"]
    bpy_module.ops.pca_blend.remove_foot(index=0)
    assert [foot.name for foot in imported.feet] == ["RightFoot"]


def test_a_picked_bone_that_does_not_exist_is_reported_and_bakes_nothing(imported, bpy_module):
    bpy_module.ops.pca_blend.add_foot()
    imported.feet[0].name = "LeftHeel"
    before = sorted(o.name for o in bpy_module.data.objects)
    with pytest.raises(RuntimeError, match="LeftHeel"):
        bpy_module.ops.pca_blend.bake()
    assert sorted(o.name for o in bpy_module.data.objects) == before


def test_euler_warnings_and_skipped_stages_reach_the_operators_report(scene, samples, bpy_module, tmp_path):
    from pca_blend.blender.operators import PCABLEND_OT_bake
    from pca_blend.core.io.bvh import write_bvh
    from variants import gimbal_frame, gimbal_walk

    clips = [read_bvh(path) for path in samples]
    frame = gimbal_frame(clips[0])
    paths = []
    for clip, name in zip(clips, ("gimbal_a.bvh", "gimbal_b.bvh")):
        paths.append(tmp_path / name)
        write_bvh(gimbal_walk(clip, frame), paths[-1])
    bpy_module.ops.pca_blend.import_pair(filepath_a=str(paths[0]), filepath_b=str(paths[1]))
    settings = scene.pca_blend
    settings.space = "euler"
    settings.foot_lock = True
    result, reports = _run(PCABLEND_OT_bake, bpy_module.context)
    assert result == {'FINISHED'}
    warnings = [message for kinds, message in reports if 'WARNING' in kinds]
    assert any("'Spine'" in message and "--space tangent" in message for message in warnings), reports


def test_the_panel_offers_the_space_the_up_axis_and_feet_pickers(imported, bpy_module):
    from pca_blend.blender.panel import PCABLEND_PT_main

    bpy_module.ops.pca_blend.add_foot()
    log = []

    class Layout:
        def __getattr__(self, name):
            def record(*args, **kwargs):
                log.append((name, args, kwargs))
                return Layout()
            return record

    PCABLEND_PT_main.draw(types.SimpleNamespace(layout=Layout()), bpy_module.context)
    props = [args[1] for name, args, _ in log if name == "prop" and len(args) > 1]
    assert "space" in props and "up" in props
    searches = [args for name, args, _ in log if name == "prop_search"]
    assert searches and searches[0][1] == "name" and searches[0][3] == "bones"


def test_a_stage_that_cannot_run_is_said_in_the_operators_report(scene, bpy_module, tmp_path):
    from pca_blend.blender.operators import PCABLEND_OT_bake
    from pca_blend.core.io.bvh import write_bvh
    from test_blend import walk  # four joints, no legs: no feet, so no gait cycles and no foot lock

    paths = []
    for seed, name in ((1, "legless_a.bvh"), (2, "legless_b.bvh")):
        paths.append(tmp_path / name)
        write_bvh(walk(120, seed, name=name[:-4]), paths[-1])
    bpy_module.ops.pca_blend.import_pair(filepath_a=str(paths[0]), filepath_b=str(paths[1]))
    result, reports = _run(PCABLEND_OT_bake, bpy_module.context)
    assert result == {'FINISHED'}
    warnings = [message for kinds, message in reports if 'WARNING' in kinds]
    assert any("foot lock" in message and "skipped" in message for message in warnings), reports
    assert any("resampling" in message for message in warnings), reports


def test_the_warp_band_is_offered_for_a_time_warp_and_reaches_its_pairing(imported, bpy_module):
    from pca_blend.blender import properties, workflow
    from pca_blend.blender.operators import PCABLEND_OT_bake

    def offered():
        return any(name == "prop" and args[1] == "dtw_band" for name, args, _ in draw_panel(bpy_module))

    imported.align = "cycle"
    assert not offered()
    key = properties.current_analysis_key(imported)
    imported.dtw_band = 2.0
    assert properties.current_analysis_key(imported) == key  # no time warp: the band plays no part
    imported.align = "dtw"
    assert offered()
    imported.dtw_band = 0.5
    key = properties.current_analysis_key(imported)
    baked = workflow.bake_scene(bpy_module.context)
    assert baked.result.pair.pairing.mode == "dtw" and baked.result.pair.pairing.details["dtw_band_seconds"] == 0.5
    imported.dtw_band = 0.01  # the warp held to the diagonal of the stretched timelines
    assert properties.current_analysis_key(imported) != key  # the analysis shows as stale
    result, reports = _run(PCABLEND_OT_bake, bpy_module.context)
    assert result == {'FINISHED'}
    narrow = workflow.bake_scene(bpy_module.context).result.pair.pairing
    wide = baked.result.pair.pairing
    assert narrow.details["dtw_band_seconds"] == pytest.approx(0.01)
    assert np.abs(narrow.fit_a - wide.fit_a).max() > 1.0  # frames apart: the band changed the warp of A


def test_a_live_result_follows_the_warp_band(imported, bpy_module):
    from helpers import max_rotation_difference_deg
    from pca_blend.blender import live, pipeline, workflow
    from pca_blend.core.method.blend import BlendSettings, blend_clips

    imported.align, imported.pick_n_by_sigma, imported.n_components = "dtw", False, 4
    workflow.bake_scene(bpy_module.context)
    wide = pipeline.extract_clip(imported.result)
    imported.live = True
    imported.dtw_band = 0.01
    assert live.rebake_if_live(bpy_module.context)
    expected = blend_clips(pipeline.extract_clip(imported.source_a), pipeline.extract_clip(imported.source_b),
                           BlendSettings(n_components=4, align="dtw", dtw_band=imported.dtw_band)).clip
    narrow = pipeline.extract_clip(imported.result)
    assert max_rotation_difference_deg(expected, narrow) < 0.001
    assert max_rotation_difference_deg(wide, narrow) > 0.1
