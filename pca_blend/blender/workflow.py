"""From the scene's settings to a blend and a baked result: shared by the operators and Live."""

from __future__ import annotations

import bpy

from ..core.method.blend import BlendResult, BlendSettings, blend_clips
from ..core.errors import PcaBlendError
from . import pipeline, properties


def blend_settings(settings) -> BlendSettings:
    """The core's settings from the panel's."""
    by_sigma = settings.pick_n_by_sigma
    return BlendSettings(
        recipe=properties.recipe_text(settings), base=settings.base.lower(),
        frame_count=settings.frame_count or None, align=settings.align, align_facing=settings.align_facing,
        space=settings.space, up=properties.up_axis(settings), feet=properties.feet_names(settings),
        n_components=None if by_sigma else settings.n_components,
        sigma=settings.sigma_target if by_sigma else None,
        **properties.cleanup_settings(settings),
    )


def base_object(settings) -> bpy.types.Object:
    return settings.source_a if settings.base == 'A' else settings.source_b


def store_analysis(settings, analysis) -> None:
    """Keep the eigenvalues on the settings so the panel can show σ without refitting."""
    settings.eigenvalues.clear()
    for value in analysis.eigenvalues:
        settings.eigenvalues.add().value = float(value)
    settings.analysis_key = properties.current_analysis_key(settings)


def analyze_scene(settings, progress=None):
    """Extract both sources' actions, pair them and fit the PCA; the eigenvalues are kept."""
    from ..core.method.blend import analyze_pair
    from ..core.method.pair import prepare_pair

    progress = progress or (lambda fraction, text: None)
    progress(0.1, "extract")
    clip_a = pipeline.extract_clip(settings.source_a)
    clip_b = pipeline.extract_clip(settings.source_b)
    progress(0.5, "analyze")
    chosen = blend_settings(settings)
    pair = prepare_pair(clip_a, clip_b, base=chosen.base, frame_count=chosen.frame_count,
                        align=chosen.align, align_facing=chosen.align_facing, space=chosen.space, up=chosen.up,
                        feet=chosen.feet)
    analysis = analyze_pair(pair)
    store_analysis(settings, analysis)
    return pair, analysis


def blend_scene(settings, progress=None) -> BlendResult:
    """Extract both sources' actions and blend them as the settings say."""
    progress = progress or (lambda fraction, text: None)
    progress(0.05, "extract")
    clip_a = pipeline.extract_clip(settings.source_a)
    clip_b = pipeline.extract_clip(settings.source_b)
    progress(0.3, "analyze and blend")
    result = blend_clips(clip_a, clip_b, blend_settings(settings))
    store_analysis(settings, result.analysis)
    return result


def bake_scene(context, progress=None, *, in_place: bool = False) -> tuple[bpy.types.Object, BlendResult]:
    """Blend and bake: a new result armature, or (in place) new keys on the current result's action.

    In place needs a result baked from the current base and still in the scene; raises
    otherwise (Live then asks for a bake).
    """
    settings = context.scene.pca_blend
    base = base_object(settings)
    if in_place and not pipeline.is_result_of(settings.result, base, context.scene):
        raise PcaBlendError("bake a result for the current A, B and base first")
    progress = progress or (lambda fraction, text: None)
    result = blend_scene(settings, progress)
    settings.n_components = result.n_components
    progress(0.6, "bake")
    # The result plays at the base clip's frame rate, whichever clip is the base now.
    pipeline.set_scene_timing(context.scene, result.clip, max(context.scene.frame_end, result.clip.frame_count))
    if in_place:
        pipeline.rebake_in_place(settings.result, result.clip)
        return settings.result, result
    obj = pipeline.bake_result(context, base, result.clip)
    settings.result = obj
    return obj, result
