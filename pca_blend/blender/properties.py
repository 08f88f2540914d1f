"""The add-on's settings, kept on the scene as ``scene.pca_blend``."""

from __future__ import annotations

import bpy
from bpy.props import (
    CollectionProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty,
)

from ..core import analysis
from ..core.recipes import PRESETS, PRESET_DESCRIPTIONS

CUSTOM_RECIPE = "CUSTOM"

RECIPE_ITEMS = [
    (name, name, f"{formula}: {PRESET_DESCRIPTIONS.get(name, '')}") for name, formula in PRESETS.items()
] + [(CUSTOM_RECIPE, "Custom", "Your own weighted sum of terms, typed below")]

BASE_ITEMS = [
    ('A', "A", "The result keeps clip A's timeline, root path and hierarchy"),
    ('B', "B", "The result keeps clip B's timeline, root path and hierarchy (as in the paper)"),
]


def _sigma_target_changed(settings, _context) -> None:
    # Setting a σ target picks n (once an analysis has given the eigenvalues).
    eigenvalues = settings.eigenvalue_list()
    if eigenvalues:
        settings["n_components"] = analysis.n_for_sigma_from_eigenvalues(eigenvalues, settings.sigma_target)


# The object pickers take any object (the operators' poll checks for armatures): a
# PointerProperty with a poll function crashes Python at exit under the bpy 4.2 module.


class PCABLEND_PG_eigenvalue(bpy.types.PropertyGroup):
    value: FloatProperty(name="Eigenvalue")


class PCABLEND_PG_settings(bpy.types.PropertyGroup):
    filepath_a: StringProperty(name="File A", subtype='FILE_PATH', description="BVH file of clip A")
    filepath_b: StringProperty(name="File B", subtype='FILE_PATH', description="BVH file of clip B")
    source_a: PointerProperty(name="A", type=bpy.types.Object,
                              description="Armature carrying clip A")
    source_b: PointerProperty(name="B", type=bpy.types.Object,
                              description="Armature carrying clip B")
    n_components: IntProperty(
        name="n", min=0, default=5,
        description="Number of principal components in the 'top' terms (0..K)",
    )
    sigma_target: FloatProperty(
        name="σ target", min=0.0001, max=1.0, default=0.9, precision=4,
        description="Share of the variance to explain: picks the smallest n whose σ(n) reaches it",
        update=_sigma_target_changed,
    )
    recipe: EnumProperty(name="Recipe", items=RECIPE_ITEMS, default="eq11")
    custom_recipe: StringProperty(
        name="Formula", default="A.top + B.rest - mean",
        description="Weighted sum of A, B, A.top, A.rest, B.top, B.rest and mean",
    )
    base: EnumProperty(name="Base", items=BASE_ITEMS, default='B')
    frame_count: IntProperty(
        name="Frames", min=0, default=0,
        description="Frame count of the analysis (0: the base clip's own)",
    )
    eigenvalues: CollectionProperty(type=PCABLEND_PG_eigenvalue)
    analysis_key: StringProperty(
        name="Analysed", description="Which sources and settings the stored eigenvalues belong to",
    )
    result: PointerProperty(name="Result", type=bpy.types.Object,
                            description="The armature of the last bake")

    def eigenvalue_list(self) -> list[float]:
        return [item.value for item in self.eigenvalues]

    def sigma_reached(self) -> float | None:
        """σ(n) for the current n, or None before an analysis."""
        eigenvalues = self.eigenvalue_list()
        if not eigenvalues:
            return None
        curve = analysis.sigma_from_eigenvalues(eigenvalues)
        return float(curve[min(self.n_components, len(curve) - 1)])

    def recipe_text(self) -> str:
        return self.custom_recipe if self.recipe == CUSTOM_RECIPE else self.recipe

    def current_analysis_key(self) -> str:
        names = [o.name if o else "" for o in (self.source_a, self.source_b)]
        return f"{names[0]}|{names[1]}|{self.base}|{self.frame_count}"


classes = (PCABLEND_PG_eigenvalue, PCABLEND_PG_settings)


def register() -> None:
    bpy.types.Scene.pca_blend = PointerProperty(type=PCABLEND_PG_settings)


def unregister() -> None:
    del bpy.types.Scene.pca_blend
