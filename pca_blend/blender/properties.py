"""The add-on's settings, kept on the scene as ``scene.pca_blend``."""

import bpy
from bpy.props import (
    BoolProperty, CollectionProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty,
)

from ..core.method import analysis
from ..core.cleanup.steps import DEFAULT_CLAMP_DEG
from ..core.align.dtw import DEFAULT_BAND_SECONDS
from ..core.io.inputs import MAX_FRAMES
from ..core.method.pair import DEFAULT_ALIGN
from ..core.method.spaces import DEFAULT_SPACE
from ..core.method.recipes import PRESETS, PRESET_DESCRIPTIONS

CUSTOM_RECIPE = "CUSTOM"

RECIPE_ITEMS = [
    (name, name, f"{formula}: {PRESET_DESCRIPTIONS.get(name, '')}") for name, formula in PRESETS.items()
] + [(CUSTOM_RECIPE, "Custom", "Your own weighted sum of terms, typed below")]

ALIGN_ITEMS = [
    ('resample', "Resample", "Stretch both whole clips onto one timeline"),
    ('cycle', "Gait cycles", "Pair frames by gait phase: cut whole cycles at heel strikes, 60 frames each"),
    ('dtw', "Time warp", "Warp the other clip onto the base clip's timeline (dynamic time warping)"),
]

SPACE_ITEMS = [
    ('tangent', "Tangent", "Each joint's rotation relative to its mean rotation (no gimbal lock, no 180° seam)"),
    ('euler', "Euler", "The Euler channels themselves, as the paper does (breaks down near gimbal lock)"),
]

UP_ITEMS = [
    ('AUTO', "Auto", "Found from the skeleton: Y-up as BVH files are, Z-up as Blender's BVH exporter writes"),
    ('y', "Y", "The skeleton stands along its Y axis"),
    ('z', "Z", "The skeleton stands along its Z axis"),
]

TARGET_ITEMS = [
    ('NEW', "New armature", "A copy of the base rig's armature (its rest pose and bone names) plays the blend in "
                            "a new action"),
    ('BASE', "Onto the base rig", "The base armature itself gets the blend as a new action on a new NLA track "
                                  "(soloed), so your character, its meshes and constraints play it; its own "
                                  "action and tracks stay as they were"),
]

BASE_ITEMS = [
    ('A', "A", "The result keeps clip A's timeline, root path and hierarchy"),
    ('B', "B", "The result keeps clip B's timeline, root path and hierarchy (as in the paper)"),
]


# No property here has a Python callback (update, poll, get, set): under the bpy 4.2 module
# any such callback makes Python crash at exit. So the object pickers take any object (the
# operators' poll checks for armatures), and n follows a σ target by being computed from it
# (`effective_n`) rather than by an update function writing it. Even a plain method on a
# PropertyGroup does it, so the helpers over the settings are functions below the class.


class PCABLEND_PG_eigenvalue(bpy.types.PropertyGroup):
    value: FloatProperty(name="Eigenvalue")


class PCABLEND_PG_foot(bpy.types.PropertyGroup):
    name: StringProperty(name="Ankle", description="The ankle bone of a foot (its leg is found up the chain)")


class PCABLEND_PG_compared(bpy.types.PropertyGroup):
    obj: PointerProperty(name="Armature", type=bpy.types.Object, description="An armature Compare changed")
    saved: StringProperty(name="Own look", description="Its bone colours, drawing and offset before (JSON)")


class PCABLEND_PG_settings(bpy.types.PropertyGroup):
    filepath_a: StringProperty(name="File A", subtype='FILE_PATH', description="BVH file of clip A")
    filepath_b: StringProperty(name="File B", subtype='FILE_PATH', description="BVH file of clip B")
    source_a: PointerProperty(name="A", type=bpy.types.Object,
                              description="Armature carrying clip A")
    action_a: PointerProperty(name="Action", type=bpy.types.Action,
                              description="A's action (empty: the one armature A plays)")
    source_b: PointerProperty(name="B", type=bpy.types.Object,
                              description="Armature carrying clip B")
    action_b: PointerProperty(name="Action", type=bpy.types.Action,
                              description="B's action (empty: the one armature B plays); with the armature of "
                                          "A, another of its actions")
    n_components: IntProperty(
        name="n", min=0, default=5,
        description="Number of principal components in the 'top' terms (0..K)",
    )
    sigma_target: FloatProperty(
        name="σ target", min=0.0001, max=1.0, default=0.9, precision=4,
        description="Share of the variance to explain: picks the smallest n whose σ(n) reaches it",
    )
    pick_n_by_sigma: BoolProperty(
        name="Pick n by σ target", default=True,
        description="Use the smallest n whose σ(n) reaches the σ target; off: give n yourself",
    )
    recipe: EnumProperty(name="Recipe", items=RECIPE_ITEMS, default="eq11")
    custom_recipe: StringProperty(
        name="Formula", default="A.top + B.rest - mean",
        description="Weighted sum of A, B, A.top, A.rest, B.top, B.rest and mean",
    )
    base: EnumProperty(name="Base", items=BASE_ITEMS, default='B')
    align: EnumProperty(name="Align", items=ALIGN_ITEMS, default=DEFAULT_ALIGN,
                        description="How the frames of the two clips are paired for the analysis")
    dtw_band: FloatProperty(
        name="Warp band", default=DEFAULT_BAND_SECONDS, min=0.01, soft_max=10.0, unit='TIME_ABSOLUTE',
        description="Time warp: how far the warp may stray, in seconds, from the two clips' timelines "
                    "stretched onto each other (wider finds warps further off, at more cost; batch: --dtw-band)",
    )
    space: EnumProperty(name="Rotation space", items=SPACE_ITEMS, default=DEFAULT_SPACE,
                        description="The coordinates the PCA sees")
    up: EnumProperty(name="Up axis", items=UP_ITEMS, default='AUTO',
                     description="Which way the skeleton stands (contacts, facing and the foot lock use it)")
    feet: CollectionProperty(type=PCABLEND_PG_foot, name="Feet",
                             description="The ankle bones of the feet; empty: found from the skeleton's shape")
    align_facing: BoolProperty(
        name="Align facing", default=True,
        description="Blend without each clip's heading and give the result the base clip's "
                    "(off: blend the headings too, as the paper does)",
    )
    frame_count: IntProperty(
        name="Frames", min=0, max=MAX_FRAMES, default=0,
        description="Frame count of the analysis, per cycle when aligning gait cycles "
                    f"(0: the base clip's own, or 60 per cycle; at most {MAX_FRAMES:,})",
    )
    foot_lock: BoolProperty(
        name="Lock feet", default=True,
        description="Keep the feet planted where the base clip's feet stand (two-bone IK on each leg)",
    )
    use_smooth: BoolProperty(name="Smooth", default=False,
                             description="Low-pass filter the result's rotations (zero phase) against jitter")
    smooth_hz: FloatProperty(name="Cut-off", default=6.0, min=0.1, soft_max=30.0, unit='NONE',
                             description="Cut-off frequency of the smoothing, in Hz")
    use_clamp: BoolProperty(name="Limit joints", default=True,
                            description="Hold each joint within the range the two inputs span (off: the recipe's "
                                        "sum as it is)")
    clamp_deg: FloatProperty(name="Widen", default=DEFAULT_CLAMP_DEG, min=0.0, soft_max=45.0,
                             description="Degrees by which the inputs' range is widened")
    live: BoolProperty(
        name="Live", default=False,
        description="Re-bake the result in place whenever n, σ, the recipe or a clean-up setting changes",
    )
    live_status: StringProperty(name="Live status", description="What the last live re-bake said")
    compare_mode: EnumProperty(
        name="Compare", default='OVERLAY',
        items=[('OVERLAY', "Overlay", "A, B and the result on top of one another, each in its own colour"),
               ('SIDE_BY_SIDE', "Side by side", "A, B and the result next to one another")],
    )
    compared: CollectionProperty(type=PCABLEND_PG_compared, name="Compared",
                                 description="The armatures Compare changed, and their own look (Reset)")
    eigenvalues: CollectionProperty(type=PCABLEND_PG_eigenvalue)
    analysis_key: StringProperty(
        name="Analysed", description="Which sources and settings the stored eigenvalues belong to",
    )
    target: EnumProperty(name="Target", items=TARGET_ITEMS, default='NEW',
                         description="Where Bake Blend puts the result")
    result: PointerProperty(name="Result", type=bpy.types.Object,
                            description="The armature that plays the last bake")
    result_action: PointerProperty(
        name="Result action", type=bpy.types.Action,
        description="The action of the last bake onto the base rig (empty after a bake onto a new armature: "
                    "the result armature's own action)",
    )


# Helpers over the settings live outside the PropertyGroup: see the note above.


def eigenvalue_list(settings: PCABLEND_PG_settings) -> list[float]:
    return [item.value for item in settings.eigenvalues]


def effective_n(settings: PCABLEND_PG_settings) -> int | None:
    """The n a bake uses: picked by the σ target, or given, at most K once analysed (the
    panel limits n to K); None if it needs an analysis."""
    eigenvalues = eigenvalue_list(settings)
    if not settings.pick_n_by_sigma:
        if eigenvalues and settings.analysis_key == current_analysis_key(settings):
            return min(settings.n_components, len(eigenvalues))
        return settings.n_components
    if not eigenvalues:
        return None
    return analysis.n_for_sigma_from_eigenvalues(eigenvalues, settings.sigma_target)


def n_is_limited(settings: PCABLEND_PG_settings) -> bool:
    """Is the n given more than K, so a bake uses K?"""
    return not settings.pick_n_by_sigma and effective_n(settings) < settings.n_components


def sync_n(settings: PCABLEND_PG_settings) -> bool:
    """Keep one n: the stored n becomes the one a bake would use (σ's pick, or at most K);
    True if it changed."""
    n = effective_n(settings)
    if n is None or n == settings.n_components:
        return False
    settings.n_components = n
    return True


def sigma_reached(settings: PCABLEND_PG_settings) -> float | None:
    """σ(n) for the n a bake would use, or None before an analysis."""
    eigenvalues = eigenvalue_list(settings)
    n = effective_n(settings)
    if not eigenvalues or n is None:
        return None
    curve = analysis.sigma_from_eigenvalues(eigenvalues)
    return float(curve[min(n, len(curve) - 1)])


def cleanup_settings(settings: PCABLEND_PG_settings) -> dict:
    """The clean-up part of the core's BlendSettings."""
    return {
        "foot_lock": settings.foot_lock,
        "smooth_hz": settings.smooth_hz if settings.use_smooth else None,
        "clamp_deg": settings.clamp_deg if settings.use_clamp else None,
    }


def recipe_text(settings: PCABLEND_PG_settings) -> str:
    return settings.custom_recipe if settings.recipe == CUSTOM_RECIPE else settings.recipe


def picked_action(obj, action):
    """The action a source reads: the one picked, else the one its armature plays (or None)."""
    if action is not None or obj is None:
        return action
    anim = obj.animation_data
    return anim.action if anim is not None else None


def current_analysis_key(settings: PCABLEND_PG_settings) -> str:
    """Which sources and settings an analysis belongs to (shown as stale once they change)."""
    sources = []
    for obj, action in ((settings.source_a, settings.action_a), (settings.source_b, settings.action_b)):
        action = picked_action(obj, action)
        sources += [obj.name if obj else "", action.name if action else ""]
    feet = ",".join(foot.name for foot in settings.feet)
    band = repr(settings.dtw_band) if settings.align == 'dtw' else ""  # the band matters to a time warp only
    return "|".join([*sources, settings.base, str(settings.frame_count), settings.align, band,
                     str(settings.align_facing), settings.space, settings.up, feet])


def up_axis(settings: PCABLEND_PG_settings) -> str | None:
    """The up axis the user chose, or None to find it from the skeleton."""
    return None if settings.up == 'AUTO' else settings.up


def feet_names(settings: PCABLEND_PG_settings) -> tuple[str, ...] | None:
    """The ankle bones the user picked, or None to find the feet from the skeleton."""
    names = tuple(foot.name.strip() for foot in settings.feet if foot.name.strip())
    return names or None


classes = (PCABLEND_PG_eigenvalue, PCABLEND_PG_foot, PCABLEND_PG_compared, PCABLEND_PG_settings)


def register() -> None:
    bpy.types.Scene.pca_blend = PointerProperty(type=PCABLEND_PG_settings)


def unregister() -> None:
    del bpy.types.Scene.pca_blend
