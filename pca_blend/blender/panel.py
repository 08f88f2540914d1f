"""The sidebar panel: View3D › Sidebar › PCA Blend."""

from __future__ import annotations

import bpy

from ..core.recipes import PRESETS
from . import properties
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
        box.prop(settings, "source_a")
        box.prop(settings, "source_b")

        box = layout.box()
        box.label(text="Analysis", icon='GRAPH')
        row = box.row(align=True)
        row.prop(settings, "base", expand=True)
        box.prop(settings, "align")
        box.prop(settings, "align_facing")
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
            if settings.analysis_key != properties.current_analysis_key(settings):
                box.label(text="Sources or settings changed: analyze again", icon='ERROR')

        box = layout.box()
        box.label(text="Recipe", icon='NODE_COMPOSITING')
        box.prop(settings, "recipe", text="")
        if settings.recipe == CUSTOM_RECIPE:
            box.prop(settings, "custom_recipe", text="")
        else:
            box.label(text=PRESETS[settings.recipe])
        box.operator("pca_blend.bake", icon='RENDER_ANIMATION')

        row = layout.row()
        row.prop(settings, "result")
        layout.operator("pca_blend.export_bvh", icon='EXPORT')


classes = (PCABLEND_PT_main,)
