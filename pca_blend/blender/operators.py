"""Operators of the sidebar: import a pair, analyse, bake, export. Thin: validate, call, report.

Work modules are imported inside ``execute`` so registering the add-on stays cheap.
"""

import os
import traceback

import bpy
from bpy.props import BoolProperty, EnumProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ExportHelper

from ..core.errors import PcaBlendError
from ..core.io.messages import cut_message, quote
from . import properties

def _settings(context):
    return context.scene.pca_blend


def _sources_ready(cls, context) -> bool:
    """Any armature will do; which action each reads is checked when the operator runs
    (`workflow.scene_sources`), with a report naming it."""
    settings = _settings(context)
    for label, obj in (("A", settings.source_a), ("B", settings.source_b)):
        if obj is None:
            cls.poll_message_set(f"Pick an armature for {label} (or import a BVH pair)")
            return False
        if obj.type != 'ARMATURE':
            cls.poll_message_set(f"{label}: '{obj.name}' is not an armature")
            return False
    return True


def _result_ready(cls, context) -> bool:
    """Is there a result in the scene: an armature and the action it plays the blend with?"""
    from .workflow import result_action

    settings = _settings(context)
    obj = settings.result
    if obj is None or obj.name not in context.scene.objects:
        cls.poll_message_set("Bake a blend first")
        return False
    if obj.type != 'ARMATURE':
        cls.poll_message_set(f"Result: '{obj.name}' is not an armature")
        return False
    if result_action(settings) is None:
        cls.poll_message_set(f"Result: '{obj.name}' plays no blend")
        return False
    return True


class _Progress:
    """Blender's progress API as a core progress callback, with the stage in the status bar."""

    def __init__(self, context, label: str = "PCA Blend", cancel_hint: bool = False):
        self.window_manager = context.window_manager
        self.workspace = getattr(context, "workspace", None)
        self.label = label
        self.hint = "  (Esc to cancel)" if cancel_hint else ""

    def __enter__(self):
        self.window_manager.progress_begin(0, 100)
        return self

    def __call__(self, fraction: float, text: str) -> None:
        self.window_manager.progress_update(int(100 * fraction))
        if self.workspace is not None:
            self.workspace.status_text_set(f"{self.label}: {text}, {int(100 * fraction)}%{self.hint}")

    def __exit__(self, *exc):
        self.window_manager.progress_end()
        if self.workspace is not None:
            self.workspace.status_text_set(None)
        return False


def _error_text(error: Exception) -> str:
    """What the user is told of a failure (at most 300 characters, as in the batch command)."""
    if isinstance(error, PcaBlendError):
        return cut_message(str(error))
    if isinstance(error, OSError):
        reason = error.strerror or str(error) or type(error).__name__
        return cut_message(f"{quote(error.filename)}: {reason}" if error.filename else reason)
    traceback.print_exc()  # a bug of ours: a report in the UI, the traceback on the console
    return cut_message(f"PCA Blend failed unexpectedly ({type(error).__name__}: {error}); please report this")


def _run(operator, context, work) -> set[str]:
    """Run `work(progress)`; bad input becomes an error report instead of a traceback."""
    try:
        with _Progress(context) as progress:
            message = work(progress)
    except Exception as error:
        operator.report({'ERROR'}, _error_text(error))
        return {'CANCELLED'}
    if message:
        operator.report({'INFO'}, message)
    return {'FINISHED'}


def _execute_steps(cls, operator, context) -> set[str]:
    """Run the class's steps to the end at once (scripts, background mode); `operator` is the
    instance (or a stand-in with `report`)."""
    from . import modal

    return _run(operator, context, lambda progress: cls.finished(
        operator, context, modal.run_to_end(cls.steps(operator, context), progress)))


class _Stepped:
    """An operator whose work is steps (`modal`): `execute` (each class's, by
    `_execute_steps`) runs them to the end at once, `invoke` from a window runs them a timer
    tick at a time, the stage in the status bar, Esc cancelling with nothing left behind.
    Subclasses give `steps(context)` and `finished(context, value) -> message`."""

    def invoke(self, context, event):
        from . import modal

        if bpy.app.background or context.window is None:
            return self.execute(context)
        try:
            steps = self.steps(context)
        except Exception as error:
            self.report({'ERROR'}, _error_text(error))
            return {'CANCELLED'}
        self._progress = _Progress(context, self.bl_label, cancel_hint=True).__enter__()
        self._runner = modal.StepRunner(steps, self._progress)
        self._timer = context.window_manager.event_timer_add(0.01, window=context.window)
        context.window_manager.modal_handler_add(self)
        return {'RUNNING_MODAL'}

    def modal(self, context, event):
        from . import modal

        if event.type in modal.VIEW_EVENTS:
            return {'PASS_THROUGH'}
        try:
            state = self._runner.handle(event.type)
        except Exception as error:
            self._end(context)
            self.report({'ERROR'}, _error_text(error))
            return {'CANCELLED'}
        if state == modal.RUNNING:
            return {'RUNNING_MODAL'}
        self._end(context)
        if state == modal.CANCELLED:
            self.report({'WARNING'}, f"{self.bl_label} cancelled: nothing was changed")
            return {'CANCELLED'}
        try:
            message = self.finished(context, self._runner.value)
        except Exception as error:
            self.report({'ERROR'}, _error_text(error))
            return {'CANCELLED'}
        if message:
            self.report({'INFO'}, message)
        return {'FINISHED'}

    def cancel(self, context):  # Blender ends the modal run (a file loads, the window closes)
        self._runner.cancel()
        self._end(context)

    def _end(self, context):
        context.window_manager.event_timer_remove(self._timer)
        self._progress.__exit__(None, None, None)


def _report_warnings(operator, pair, notes=None) -> None:
    """Every line the user should see (fallbacks, skipped stages, repairs) as operator reports."""
    for note in pair.notes if notes is None else notes:
        operator.report({'WARNING'}, note)
    if pair.euler_repairs:
        operator.report({'INFO'}, "Euler angles kept continuous near gimbal lock in: "
                                  + ", ".join(pair.euler_repairs))


class PCABLEND_OT_import_pair(_Stepped, bpy.types.Operator):
    """Import two BVH files with Blender's importer and use them as clips A and B"""

    bl_idname = "pca_blend.import_pair"
    bl_label = "Import BVH Pair"
    bl_options = {'REGISTER', 'UNDO'}

    filepath_a: StringProperty(name="File A", subtype='FILE_PATH')
    filepath_b: StringProperty(name="File B", subtype='FILE_PATH')

    @classmethod
    def poll(cls, context):
        if context.scene is None:
            cls.poll_message_set("Needs a scene")
            return False
        return True

    def execute(self, context):
        return _execute_steps(PCABLEND_OT_import_pair, self, context)

    def _paths(self, context) -> tuple[str, str]:
        settings = _settings(context)
        # Each file is checked before it is read (pipeline.read_checked): a FIFO or a device
        # such as /dev/zero is refused from its status, never opened to wait or read for ever.
        path_a = bpy.path.abspath(self.filepath_a or settings.filepath_a)
        path_b = bpy.path.abspath(self.filepath_b or settings.filepath_b)
        if not path_a or not path_b:
            raise PcaBlendError("Choose the BVH files for A and B first")
        return path_a, path_b

    def steps(self, context):
        from . import workflow

        path_a, path_b = PCABLEND_OT_import_pair._paths(self, context)
        return workflow.import_steps(context, path_a, path_b)

    def finished(self, context, value):
        settings = _settings(context)
        obj_a, obj_b, path_a, path_b = value
        settings.source_a, settings.source_b = obj_a, obj_b
        settings.action_a = settings.action_b = None  # each plays its own file's action
        settings.filepath_a, settings.filepath_b = path_a, path_b
        settings.eigenvalues.clear()
        settings.result = None  # a result of the previous pair is no result of this one
        settings.result_action = None
        settings.live_status = ""
        return f"Imported A '{obj_a.name}' and B '{obj_b.name}'"


class PCABLEND_OT_analyze(_Stepped, bpy.types.Operator):
    """Fit the PCA to clips A and B and show how much of the motion n components explain"""

    bl_idname = "pca_blend.analyze"
    bl_label = "Analyze"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return _sources_ready(cls, context)

    def execute(self, context):
        return _execute_steps(PCABLEND_OT_analyze, self, context)

    def steps(self, context):
        from . import workflow

        return workflow.analyze_steps(_settings(context), context.scene)

    def finished(self, context, analysed):
        settings = _settings(context)
        _report_warnings(self, analysed.pair, analysed.notes)
        analysis = analysed.analysis
        n = properties.effective_n(settings)
        return f"K = {analysis.channel_count}; n = {n} reaches σ = {analysis.sigma_at(n):.4f}"


class PCABLEND_OT_bake(_Stepped, bpy.types.Operator):
    """Bake the chosen recipe: onto a new armature copied from the base clip's, or (Target) as a new action
    and NLA track of the base rig itself"""

    bl_idname = "pca_blend.bake"
    bl_label = "Bake Blend"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return _sources_ready(cls, context)

    def execute(self, context):
        return _execute_steps(PCABLEND_OT_bake, self, context)

    def steps(self, context):
        from . import workflow

        return workflow.bake_steps(context)

    def finished(self, context, baked):
        result = baked.result
        _report_warnings(self, result.pair, baked.notes)
        for other in context.view_layer.objects:
            other.select_set(False)
        baked.obj.select_set(True)
        context.view_layer.objects.active = baked.obj
        where = (f"onto {quote(baked.obj.name)} as action and NLA track {quote(baked.action.name)}"
                 if _settings(context).result_action is not None else quote(baked.obj.name))
        return f"Baked {where} (K = {result.analysis.channel_count}, σ = {result.sigma:.4f})"


class PCABLEND_OT_export_bvh(bpy.types.Operator, ExportHelper):
    """Write the result's action as BVH: in the inputs' layout and axes, or a rig's own hierarchy (Y up)"""

    bl_idname = "pca_blend.export_bvh"
    bl_label = "Export BVH"
    bl_options = {'REGISTER', 'UNDO'}

    filename_ext = ".bvh"
    filter_glob: StringProperty(default="*.bvh", options={'HIDDEN'})
    overwrite: BoolProperty(name="Overwrite", default=False,
                            description="Replace the file if it exists already")

    @classmethod
    def poll(cls, context):
        return _result_ready(cls, context)

    def execute(self, context):
        from . import targets, workflow

        settings = _settings(context)
        obj, action = settings.result, workflow.result_action(settings)
        path = bpy.path.abspath(self.filepath)

        def work(progress):
            from ..core.io.atomic import check_writable

            if os.path.exists(path) and not self.overwrite:
                raise PcaBlendError(f"{path} exists already: tick Overwrite to replace it")
            check_writable(path, force=self.overwrite)  # a folder that takes no file: before any reading
            progress(0.2, "extract")
            targets.export_bvh(obj, action, path, force=self.overwrite)
            return f"Wrote {path}"

        return _run(self, context, work)


class PCABLEND_OT_compare(bpy.types.Operator):
    """Show A, B and the result together, each armature in its own bone colour (Reset puts them back)"""

    bl_idname = "pca_blend.compare"
    bl_label = "Compare"
    bl_options = {'REGISTER', 'UNDO'}

    mode: EnumProperty(
        name="Mode", default='OVERLAY',
        items=[('OVERLAY', "Overlay", "On top of one another"),
               ('SIDE_BY_SIDE', "Side by side", "Next to one another: A, the result, B")],
    )

    @classmethod
    def poll(cls, context):
        if not _sources_ready(cls, context) or not _result_ready(cls, context):
            return False
        settings = _settings(context)
        if settings.source_a == settings.source_b:
            cls.poll_message_set("A and B are one armature: Compare needs three")
            return False
        if settings.result in (settings.source_a, settings.source_b):
            cls.poll_message_set("The blend plays on the base rig itself: Compare needs a bake onto a new armature")
            return False
        return True

    def execute(self, context):
        from . import compare

        settings = _settings(context)
        objects = {"A": settings.source_a, "result": settings.result, "B": settings.source_b}
        compare.show(settings, objects, side_by_side=self.mode == 'SIDE_BY_SIDE')
        settings.compare_mode = self.mode
        self.report({'INFO'}, "A in blue, B in orange, the result in green (Reset puts them back)")
        return {'FINISHED'}


class PCABLEND_OT_compare_reset(bpy.types.Operator):
    """Switch Compare off: every armature it changed gets its own bone colours, drawing and offset back"""

    bl_idname = "pca_blend.compare_reset"
    bl_label = "Reset"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        from . import compare

        if context.scene is None or not compare.is_comparing(_settings(context)):
            cls.poll_message_set("Nothing is being compared")
            return False
        return True

    def execute(self, context):
        from . import compare

        count = compare.reset(_settings(context))
        self.report({'INFO'}, f"Compare off: {count} armature{'' if count == 1 else 's'} as before")
        return {'FINISHED'}


class PCABLEND_OT_add_foot(bpy.types.Operator):
    """Name a foot yourself: pick its ankle bone (the feet are found from the skeleton's shape otherwise)"""

    bl_idname = "pca_blend.add_foot"
    bl_label = "Add Foot"
    bl_options = {'REGISTER', 'UNDO'}

    def execute(self, context):
        _settings(context).feet.add()
        return {'FINISHED'}


class PCABLEND_OT_remove_foot(bpy.types.Operator):
    """Forget this foot"""

    bl_idname = "pca_blend.remove_foot"
    bl_label = "Remove Foot"
    bl_options = {'REGISTER', 'UNDO'}

    index: IntProperty(name="Index", min=0)

    def execute(self, context):
        feet = _settings(context).feet
        if self.index >= len(feet):
            self.report({'ERROR'}, f"there is no foot {self.index + 1}")
            return {'CANCELLED'}
        feet.remove(self.index)
        return {'FINISHED'}


classes = (PCABLEND_OT_import_pair, PCABLEND_OT_analyze, PCABLEND_OT_bake, PCABLEND_OT_export_bvh,
           PCABLEND_OT_compare, PCABLEND_OT_compare_reset, PCABLEND_OT_add_foot, PCABLEND_OT_remove_foot)
