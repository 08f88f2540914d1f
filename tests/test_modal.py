"""Long operators in steps: what a modal run does on each event, and that Esc at any stage
leaves nothing behind (no objects, armatures or actions added, the sources untouched)."""

import types

import pytest

from helpers import fcurve_keys, same_keys

properties = pytest.importorskip("pca_blend.blender.properties")

pytestmark = pytest.mark.blender


def _datablocks(bpy):
    return {kind: sorted(i.as_pointer() for i in getattr(bpy.data, kind))
            for kind in ("objects", "armatures", "actions")}


def _state(bpy, settings):
    return (_datablocks(bpy), settings.result, settings.result_action, settings.n_components,
            [item.value for item in settings.eigenvalues], settings.analysis_key,
            {o.name: fcurve_keys(o) for o in (settings.source_a, settings.source_b)})


def _same_state(before, after) -> bool:
    *plain_before, keys_before = before
    *plain_after, keys_after = after
    return plain_before == plain_after and all(same_keys(keys_before[k], keys_after[k]) for k in keys_before)


def _stage_count(steps) -> int:
    from pca_blend.blender import modal

    runner = modal.StepRunner(steps)
    count = 0
    while runner.handle("TIMER") == modal.RUNNING:
        count += 1
    return count


def _steps(kind, bpy_module, settings, samples):
    from pca_blend.blender import live_cache, workflow

    live_cache.clear()  # every stage has work to do
    context = bpy_module.context
    if kind == "import":
        return workflow.import_steps(context, str(samples[0]), str(samples[1]))
    if kind == "analyze":
        return workflow.analyze_steps(settings, context.scene)
    return workflow.bake_steps(context)


@pytest.mark.parametrize("kind", ["import", "analyze", "bake"])
def test_esc_at_any_stage_leaves_nothing_behind(imported, bpy_module, samples, kind):
    from pca_blend.blender import modal

    stages = _stage_count(_steps(kind, bpy_module, imported, samples))
    assert stages >= 3  # a bake: extract, pair, analyze, blend and clean up, bake
    for stop_after in range(1, stages + 1):
        if kind == "import":  # what the finished run made: undone by hand, to compare
            for obj in [o for o in bpy_module.data.objects if o not in (imported.source_a, imported.source_b)]:
                bpy_module.data.objects.remove(obj)
        before = _state(bpy_module, imported)
        runner = modal.StepRunner(_steps(kind, bpy_module, imported, samples))
        for _ in range(stop_after):
            assert runner.handle("TIMER") == modal.RUNNING
        assert runner.handle("MOUSEMOVE") == modal.RUNNING  # other events wait
        assert runner.handle("ESC") == modal.CANCELLED
        assert _same_state(before, _state(bpy_module, imported)), (kind, stop_after, runner.stage)
        assert runner.handle("TIMER") == modal.CANCELLED  # and it stays stopped


def test_a_modal_bake_run_to_the_end_bakes_as_execute_does(imported, bpy_module):
    from pca_blend.blender import modal, workflow

    runner = modal.StepRunner(workflow.bake_steps(bpy_module.context))
    stages = []
    while runner.handle("TIMER") == modal.RUNNING:
        stages.append(runner.stage)
    assert runner.state == modal.FINISHED
    assert stages[-1] == "bake" and "blend and clean up" in stages
    assert runner.value.obj == imported.result and runner.value.action.name.startswith("walk_a+walk_b eq11")


def _modal_stand_in(operator_class, steps, reports):
    """An operator instance's attributes as invoke leaves them, for calling modal() directly."""
    from pca_blend.blender import modal

    stand_in = types.SimpleNamespace(bl_label=operator_class.bl_label, _runner=modal.StepRunner(steps),
                                     report=lambda kinds, message: reports.append((set(kinds), message)),
                                     _end=lambda context: reports.append(({'END'}, "")))
    stand_in.finished = lambda context, value: operator_class.finished(stand_in, context, value)
    return stand_in


def _event(kind):
    return types.SimpleNamespace(type=kind, value='PRESS')


def test_the_bake_operators_modal_cancels_on_esc_and_reports_it(imported, bpy_module):
    from pca_blend.blender import workflow
    from pca_blend.blender.operators import PCABLEND_OT_bake

    before = _state(bpy_module, imported)
    reports = []
    operator = _modal_stand_in(PCABLEND_OT_bake, workflow.bake_steps(bpy_module.context), reports)
    context = bpy_module.context
    assert PCABLEND_OT_bake.modal(operator, context, _event('TIMER')) == {'RUNNING_MODAL'}
    assert PCABLEND_OT_bake.modal(operator, context, _event('WHEELUPMOUSE')) == {'PASS_THROUGH'}  # the view moves
    assert PCABLEND_OT_bake.modal(operator, context, _event('TIMER')) == {'RUNNING_MODAL'}
    assert PCABLEND_OT_bake.modal(operator, context, _event('ESC')) == {'CANCELLED'}
    assert ({'END'}, "") in reports and any("cancelled" in message for kinds, message in reports if 'WARNING' in kinds)
    assert _same_state(before, _state(bpy_module, imported))


def test_the_bake_operators_modal_finishes_with_the_execute_report(imported, bpy_module):
    from pca_blend.blender import workflow
    from pca_blend.blender.operators import PCABLEND_OT_bake

    reports = []
    operator = _modal_stand_in(PCABLEND_OT_bake, workflow.bake_steps(bpy_module.context), reports)
    result = {'RUNNING_MODAL'}
    while result == {'RUNNING_MODAL'}:
        result = PCABLEND_OT_bake.modal(operator, bpy_module.context, _event('TIMER'))
    assert result == {'FINISHED'} and imported.result is not None
    assert any(message.startswith("Baked '") for kinds, message in reports if 'INFO' in kinds)


def test_a_modal_run_that_fails_reports_the_error_and_leaves_nothing(imported, bpy_module):
    from pca_blend.blender import workflow
    from pca_blend.blender.operators import PCABLEND_OT_bake

    imported.use_smooth, imported.smooth_hz = True, 1000.0  # beyond half the samples' frame rate
    before = _state(bpy_module, imported)
    reports = []
    operator = _modal_stand_in(PCABLEND_OT_bake, workflow.bake_steps(bpy_module.context), reports)
    result = {'RUNNING_MODAL'}
    while result == {'RUNNING_MODAL'}:
        result = PCABLEND_OT_bake.modal(operator, bpy_module.context, _event('TIMER'))
    assert result == {'CANCELLED'}
    assert any("below half the base clip's frame rate" in message for kinds, message in reports if 'ERROR' in kinds)
    assert _same_state(before, _state(bpy_module, imported))


def test_checks_that_can_fail_run_before_the_pairing(imported, bpy_module, monkeypatch):
    from pca_blend.blender import live_cache

    live_cache.clear()
    monkeypatch.setattr(live_cache, "prepare_pair", lambda *a, **k: pytest.fail("paired before the checks"))
    imported.use_smooth, imported.smooth_hz = True, 30.0  # the samples' base runs at 60 fps: Nyquist 30 Hz
    with pytest.raises(RuntimeError, match="below half the base clip's frame rate"):
        bpy_module.ops.pca_blend.bake()


def test_an_export_into_a_folder_that_takes_no_file_fails_before_reading(imported, bpy_module, tmp_path,
                                                                        monkeypatch):
    from pca_blend.blender import targets

    bpy_module.ops.pca_blend.bake()
    monkeypatch.setattr(targets, "result_clip", lambda *a, **k: pytest.fail("read before the check"))
    with pytest.raises(RuntimeError, match="does not exist"):
        bpy_module.ops.pca_blend.export_bvh(filepath=str(tmp_path / "missing" / "blend.bvh"))


@pytest.mark.parametrize("operator", ["analyze", "bake"])
def test_invoked_in_background_mode_an_operator_runs_to_the_end_at_once(imported, bpy_module, operator):
    assert getattr(bpy_module.ops.pca_blend, operator)('INVOKE_DEFAULT') == {'FINISHED'}
    assert imported.eigenvalues and (operator == "analyze" or imported.result is not None)
