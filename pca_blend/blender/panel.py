"""The sidebar panel: View3D › Sidebar › PCA Blend."""

from __future__ import annotations

import bpy

from ..core.method import analysis
from ..core.method.recipes import PRESETS
from . import compare, properties
from .properties import CUSTOM_RECIPE


class PCABLEND_PT_main(bpy.types.Panel):
    bl_label = "PCA Blend"
    bl_idname = "PCABLEND_PT_main"
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "PCA Blend"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.pca_blend

        box = layout.box()
        box.label(text="Clips", icon='ARMATURE_DATA')
        box.prop(settings, "filepath_a")
        box.prop(settings, "filepath_b")
        box.operator("pca_blend.import_pair", icon='IMPORT')
        draw_source(box, settings, "a")
        draw_source(box, settings, "b")

        box = layout.box()
        box.label(text="Analysis", icon='GRAPH')
        row = box.row(align=True)
        row.prop(settings, "base", expand=True)
        box.prop(settings, "align")
        if settings.align == 'dtw':
            box.prop(settings, "dtw_band")
        box.prop(settings, "align_facing")
        box.prop(settings, "space")
        box.prop(settings, "up")
        draw_feet(box, settings)
        box.prop(settings, "frame_count")
        box.operator("pca_blend.analyze", icon='SORTSIZE')
        box.prop(settings, "pick_n_by_sigma")
        if settings.pick_n_by_sigma:
            box.prop(settings, "sigma_target")
        else:
            box.prop(settings, "n_components")
        sigma = properties.sigma_reached(settings)
        if sigma is None:
            box.label(text="Analyze to see K and σ")
        elif properties.effective_n(settings) > len(settings.eigenvalues):
            box.label(text=f"n is more than K = {len(settings.eigenvalues)}", icon='ERROR')
        else:
            box.label(text=f"K = {len(settings.eigenvalues)}   n = {properties.effective_n(settings)}   σ(n) = {sigma:.4f}")
            if properties.n_is_limited(settings):
                box.label(text=f"n is limited to K = {len(settings.eigenvalues)}", icon='INFO')
            if settings.analysis_key != properties.current_analysis_key(settings):
                box.label(text="Sources or settings changed: analyze again", icon='ERROR')
            draw_sigma_curve(box, settings)

        box = layout.box()
        box.label(text="Recipe", icon='NODE_COMPOSITING')
        box.prop(settings, "recipe", text="")
        if settings.recipe == CUSTOM_RECIPE:
            box.prop(settings, "custom_recipe", text="")
        else:
            box.label(text=PRESETS[settings.recipe])

        box = layout.box()
        box.label(text="Clean-up", icon='MOD_SMOOTH')
        box.prop(settings, "foot_lock")
        row = box.row(align=True)
        row.prop(settings, "use_smooth")
        sub = row.row(align=True)
        sub.active = settings.use_smooth
        sub.prop(settings, "smooth_hz")
        row = box.row(align=True)
        row.prop(settings, "use_clamp")
        sub = row.row(align=True)
        sub.active = settings.use_clamp
        sub.prop(settings, "clamp_deg")

        box = layout.box()
        box.prop(settings, "target")
        row = box.row(align=True)
        row.operator("pca_blend.bake", icon='RENDER_ANIMATION')
        row.prop(settings, "live", toggle=True, icon='REC')
        if settings.live and settings.live_status:
            box.label(text=settings.live_status)
        box.prop(settings, "result")
        if settings.result_action is not None:
            box.label(text=f"Plays '{settings.result_action.name}' on its NLA track", icon='NLA')
        row = box.row(align=True)
        row.prop(settings, "compare_mode", text="")
        row.operator("pca_blend.compare", icon='OVERLAY').mode = settings.compare_mode
        if compare.is_comparing(settings):
            row.operator("pca_blend.compare_reset", icon='LOOP_BACK')
        box.operator("pca_blend.export_bvh", icon='EXPORT')



ACTIONS_SHOWN = 4  # the hint names at most this many of an armature's actions


def draw_source(layout, settings, label: str) -> None:
    """A source: its armature, its action, and a hint saying which actions animate it."""
    from . import compat

    column = layout.column(align=True)
    column.prop(settings, f"source_{label}")
    obj, action = getattr(settings, f"source_{label}"), getattr(settings, f"action_{label}")
    column.prop(settings, f"action_{label}")
    if obj is None or obj.type != 'ARMATURE':
        return
    actions = compat.actions_of(obj)
    names = ", ".join(a.name for a in actions[:ACTIONS_SHOWN]) + (" …" if len(actions) > ACTIONS_SHOWN else "")
    if action is not None and action not in actions:
        column.label(text=f"'{action.name}' does not animate '{obj.name}'", icon='ERROR')
    elif action is None:
        playing = properties.picked_action(obj, None)
        column.label(text=f"Reads '{playing.name}', the one it plays" if playing else "Pick one of its actions",
                     icon='INFO')
    if actions and (action is None or action not in actions):
        column.label(text=f"Its actions: {names}")
    elif not actions:
        column.label(text="No action animates it", icon='ERROR')


def draw_feet(layout, settings) -> None:
    """The feet: pickers of the base armature's bones, or a note that they are found by shape."""
    column = layout.column(align=True)
    base = settings.source_a if settings.base == 'A' else settings.source_b
    bones = base.data if base is not None and base.type == 'ARMATURE' else None
    if not settings.feet:
        column.label(text="Feet: found from the skeleton's shape")
    for index, foot in enumerate(settings.feet):
        row = column.row(align=True)
        if bones is not None:
            row.prop_search(foot, "name", bones, "bones", text=f"Foot {index + 1}")
        else:
            row.prop(foot, "name", text=f"Foot {index + 1}")
        row.operator("pca_blend.remove_foot", text="", icon='X').index = index
    column.operator("pca_blend.add_foot", icon='ADD')


def draw_sigma_curve(layout, settings) -> None:
    """σ(k) as bars for the first components (the paper's Fig. 2), the chosen n marked."""
    curve = analysis.sigma_from_eigenvalues(properties.eigenvalue_list(settings))
    n = properties.effective_n(settings)
    column = layout.column(align=True)
    for k in range(1, sigma_bar_count(curve) + 1):
        marker = "  ◀ n" if k == n else ""
        column.progress(factor=float(curve[k]), text=f"k = {k}: σ = {curve[k]:.3f}{marker}")


SIGMA_BARS_MAX = 20  # bars for at most this many components


def sigma_bar_count(curve) -> int:
    """How many bars: up to 20, or to the first k whose σ passes 0.999."""
    count = len(curve) - 1
    for k in range(1, len(curve)):
        if curve[k] > 0.999:
            count = k
            break
    return min(count, SIGMA_BARS_MAX)


classes = (PCABLEND_PT_main,)
