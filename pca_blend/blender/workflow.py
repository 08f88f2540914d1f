"""From the scene's settings to a blend and a baked result: shared by the operators and Live."""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass

import bpy

from ..core.errors import PcaBlendError
from ..core.io.messages import quote
from ..core.method.analysis import Analysis
from ..core.method.blend import BlendResult, BlendSettings, choose_n_components, finish_blend
from ..core.method.pair import PreparedPair
from ..core.method.recipes import parse_recipe
from . import compare, compat, live_cache, modal, pipeline, properties, rigs, targets
from .sources import Source, SourceClips, read_sources


def blend_settings(settings) -> BlendSettings:
    """The core's settings from the panel's."""
    by_sigma = settings.pick_n_by_sigma
    return BlendSettings(
        recipe=properties.recipe_text(settings), base=settings.base.lower(),
        frame_count=settings.frame_count or None, align=settings.align, align_facing=settings.align_facing,
        dtw_band=settings.dtw_band,
        space=settings.space, up=properties.up_axis(settings), feet=properties.feet_names(settings),
        n_components=None if by_sigma else properties.effective_n(settings),
        sigma=settings.sigma_target if by_sigma else None,
        **properties.cleanup_settings(settings),
    )


def import_steps(context, path_a: str, path_b: str):
    """`pipeline.import_pair_steps` with the panel's base; returns (A's armature, B's, path A,
    path B)."""
    obj_a, obj_b = yield from pipeline.import_pair_steps(context, path_a, path_b, context.scene.pca_blend.base)
    return obj_a, obj_b, path_a, path_b


def base_object(settings) -> bpy.types.Object:
    return settings.source_a if settings.base == 'A' else settings.source_b


def actions_listing(obj: bpy.types.Object) -> str:
    """What to pick for the armature: the actions that animate it, by name."""
    names = [quote(action.name) for action in compat.actions_of(obj)]
    if not names:
        return "no action in this file animates it"
    return "its actions: " + ", ".join(names[:8]) + (f" and {len(names) - 8} more" if len(names) > 8 else "")


def scene_sources(settings) -> tuple[Source, Source]:
    """A and B as the panel names them, checked: armatures, and actions that animate them."""
    sources = []
    picked = (("A", settings.source_a, settings.action_a), ("B", settings.source_b, settings.action_b))
    for label, obj, action in picked:
        if obj is None:
            raise PcaBlendError(f"pick an armature for {label}")
        if obj.type != 'ARMATURE':
            raise PcaBlendError(f"{label}: {quote(obj.name)} is not an armature")
        if action is not None and not compat.animates(obj, action):
            raise PcaBlendError(f"{label}: action {quote(action.name)} does not animate armature "
                                f"{quote(obj.name)}; {actions_listing(obj)}")
        if action is None and compat.assigned_action(obj) is None:
            raise PcaBlendError(f"{label}: armature {quote(obj.name)} plays no action: pick one "
                                f"({actions_listing(obj)})")
        sources.append(Source(obj, action))
    return sources[0], sources[1]


def base_source(settings, sources: tuple[Source, Source]) -> Source:
    return sources[0] if settings.base == 'A' else sources[1]


def read_scene_sources(settings) -> SourceClips:
    """Both sources read in the base's layout (`sources.read_sources`); A = B refused."""
    return read_sources(*scene_sources(settings), base=settings.base.lower())


def store_analysis(settings, analysis) -> None:
    """Keep the eigenvalues on the settings so the panel can show σ without refitting."""
    settings.eigenvalues.clear()
    for value in analysis.eigenvalues:
        settings.eigenvalues.add().value = float(value)
    settings.analysis_key = properties.current_analysis_key(settings)


@dataclass(frozen=True)
class Analysed:
    """An analysis of the scene's sources and what the user should be told about it."""

    pair: PreparedPair
    analysis: Analysis
    source_notes: tuple[str, ...]  # bones an action leaves at rest

    @property
    def notes(self) -> tuple[str, ...]:
        return self.source_notes + self.pair.notes


def _check_against_clips(chosen: BlendSettings, read: SourceClips) -> None:
    """What the read clips allow of the request, before the long work: n at most K, a
    smoothing cut-off below half the base clip's frame rate (the batch command's checks)."""
    K = read.clip_a.skeleton.rotation_columns().size
    if chosen.n_components is not None and chosen.n_components > K:
        raise PcaBlendError(f"n must be between 0 and K={K} (the rotation channels), got {chosen.n_components}")
    base_clip = read.clip_a if chosen.base == "a" else read.clip_b
    nyquist = 0.5 / base_clip.frame_time
    if chosen.smooth_hz is not None and chosen.smooth_hz >= nyquist:
        raise PcaBlendError(f"the smoothing cut-off {chosen.smooth_hz:g} Hz must be below half the base clip's "
                            f"frame rate ({nyquist:g} Hz for {base_clip.source or base_clip.name})")


def analysed_steps(settings, scene=None, *, to_blend: bool = False
                   ) -> Generator[tuple[float, str], None, tuple[Analysed, BlendSettings]]:
    """Steps: read both sources, pair them and fit the PCA, each stage kept (`live_cache`) and
    skipped while its inputs stay the same. `to_blend` checks what a blend needs (n, the
    smoothing) before any long work."""
    scene = scene or bpy.context.scene
    chosen = blend_settings(settings)
    parse_recipe(chosen.recipe)  # a bad recipe is found before anything is read
    sources = scene_sources(settings)
    key = live_cache.sources_key(sources, chosen.base, scene)
    if not live_cache.has_read(key):
        yield 0.05, "extract"
    read = live_cache.read(key, lambda: read_sources(*sources, scene, base=chosen.base))
    if to_blend:
        _check_against_clips(chosen, read)
    if not live_cache.has_pair(key, chosen):
        yield 0.2, "pair"
    pair = live_cache.prepared(key, read, chosen)
    yield 0.5, "analyze"
    analysis, _ = live_cache.fitted(pair)
    return Analysed(pair, analysis, read.notes), chosen


def analyze_steps(settings, scene=None) -> Generator[tuple[float, str], None, Analysed]:
    """Read both sources, pair them and fit the PCA; then (and only then) the eigenvalues are
    kept and n becomes the one a bake uses: σ's pick, or the one given at most K (one n)."""
    analysed, _ = yield from analysed_steps(settings, scene)
    store_analysis(settings, analysed.analysis)
    properties.sync_n(settings)
    return analysed


def analyze_scene(settings, progress=None) -> Analysed:
    return modal.run_to_end(analyze_steps(settings), progress)


def blend_steps(settings, scene=None, *, keep_raw: bool = True
                ) -> Generator[tuple[float, str], None, tuple[BlendResult, tuple[str, ...]]]:
    """Steps of `analysed_steps`, then the blend as the settings say, cleaned up; without
    `keep_raw` only the cleaned clip is made (Live: `finish_blend`)."""
    analysed, chosen = yield from analysed_steps(settings, scene, to_blend=True)
    analysis = analysed.analysis
    _, constants = live_cache.fitted(analysed.pair)
    n = choose_n_components(analysis, chosen.n_components, chosen.sigma)
    yield 0.6, "blend and clean up"
    result = finish_blend(analysed.pair, analysis, parse_recipe(chosen.recipe), n, chosen.cleanup,
                          constants=constants, keep_raw=keep_raw, carry_rotations=True)
    return result, analysed.source_notes


def blend_scene(settings, progress=None) -> tuple[BlendResult, tuple[str, ...]]:
    """Read both sources and blend them as the settings say; the sources' notes too."""
    result, notes = modal.run_to_end(blend_steps(settings), progress)
    store_analysis(settings, result.analysis)
    return result, notes


@dataclass(frozen=True)
class Baked:
    """A bake: the armature that plays it, its action, the blend, and what to tell of the
    sources and the target (bones left at rest, an NLA switched off)."""

    obj: bpy.types.Object
    action: bpy.types.Action
    result: BlendResult
    source_notes: tuple[str, ...]

    @property
    def notes(self) -> tuple[str, ...]:
        return self.source_notes + self.result.notes


def result_action(settings) -> bpy.types.Action | None:
    """The action of the last bake: the one baked onto the base rig, else the action of a result
    armature (one pca_blend made); None for any other armature (such as a source whose blend
    was deleted: its own action is no result)."""
    if settings.result_action is not None:
        return settings.result_action
    obj = settings.result
    if obj is None or targets.RESULT_PROPERTY not in obj:
        return None
    return compat.assigned_action(obj)


def _rekeyable(settings, scene, sources: tuple[Source, Source]) -> bool:
    """Is the last bake one Live may key again: of the current base and target, and no source's action?"""
    base = base_source(settings, sources).obj
    source_actions = tuple(source.resolved_action() for source in sources)
    if settings.target == targets.ONTO_BASE:
        return settings.result == base and targets.is_onto_base_result(settings.result_action, base, source_actions)
    return (settings.result_action is None and pipeline.is_result_of(settings.result, base, scene)
            and compat.assigned_action(settings.result) not in source_actions)


def bake_steps(context, *, in_place: bool = False) -> Generator[tuple[float, str], None, Baked]:
    """Steps of a blend and its bake as the Target says: onto a new armature, or onto the base
    rig; in place, new keys on the last bake's own action (Live). The settings change only
    once the bake is made, so a run stopped at a stage leaves them as they were.

    In place needs a bake of the current base and target that is no source's action; raises
    otherwise (Live then asks for a bake).
    """
    settings = context.scene.pca_blend
    sources = scene_sources(settings)
    base = base_source(settings, sources)
    if in_place and not _rekeyable(settings, context.scene, sources):
        raise PcaBlendError("bake a result for the current A, B, base and target first")
    result, notes = yield from blend_steps(settings, context.scene, keep_raw=not in_place)
    yield 0.85, "bake"
    if in_place:
        action = result_action(settings)
        targets.rekey(settings.result, action, base, result.clip, result.clip.name)
        baked = Baked(settings.result, action, result, notes)
    elif settings.target == targets.ONTO_BASE:
        action = targets.bake_onto_base(context, base, result.clip, result.clip.name)
        settings.result, settings.result_action = base.obj, action
        off = targets.playing_note(base.obj)
        baked = Baked(base.obj, action, result, notes + ((off,) if off else ()))
    else:
        obj = targets.bake_new_armature(context, base, result.clip)
        compare.take_own_look(settings, obj, base.obj)  # not the compared base's colours or offset
        settings.result, settings.result_action = obj, None
        baked = Baked(obj, compat.assigned_action(obj), result, notes)
    if settings.analysis_key != properties.current_analysis_key(settings) or \
            len(settings.eigenvalues) != result.analysis.channel_count:
        store_analysis(settings, result.analysis)
    if settings.n_components != result.n_components:
        settings.n_components = result.n_components
    if rigs.has_stored_skeleton(base.obj):
        # A BVH pair's result plays at the base clip's frame rate; a rig's keeps its scene's.
        scene = context.scene
        pipeline.set_scene_timing(scene, result.clip, max(scene.frame_end, result.clip.frame_count))
    return baked


def bake_scene(context, progress=None, *, in_place: bool = False) -> Baked:
    """`bake_steps` run to the end."""
    return modal.run_to_end(bake_steps(context, in_place=in_place), progress)
