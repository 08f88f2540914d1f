"""The whole blend on plain clips: pair the clips, fit the PCA, apply a recipe, clean up.

This is the pipeline that the panel's operators and the batch command share; it never
touches Blender.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..align.modes import DTW_BAND_SECONDS
from ..blas import on_one_blas_thread
from ..cleanup.steps import DEFAULT_CLAMP_DEG, Cleanup, CleanupSettings, RowsAndClips, clean_up
from ..errors import PcaBlendError
from ..motion.clip import Clip
from .analysis import Analysis, fit_pca
from .pair import DEFAULT_ALIGN, DEFAULT_BASE, PreparedPair, prepare_pair, result_clip, result_rows, rows_columns
from .recipes import Recipe, evaluate_recipe, parse_recipe
from .spaces import DEFAULT_SPACE

DEFAULT_RECIPE = "eq11"
DEFAULT_SIGMA = 0.9


@dataclass(frozen=True)
class BlendSettings:
    """What the user chose. Give `n_components` or `sigma` (a σ target); neither means σ 0.9."""

    recipe: str = DEFAULT_RECIPE
    n_components: int | None = None
    sigma: float | None = None
    base: str = DEFAULT_BASE
    frame_count: int | None = None  # resolution of the analysis (frames per cycle for 'cycle')
    align: str = DEFAULT_ALIGN
    align_facing: bool = True  # analyse without each clip's heading; the result takes the base's
    space: str = DEFAULT_SPACE  # the coordinates the PCA sees: 'tangent' or 'euler'
    up: str | None = None  # 'y' or 'z'; None: found from the skeleton
    feet: tuple[str, ...] | None = None  # ankle joint names; None: found from the skeleton's shape
    foot_lock: bool = True  # keep the base clip's planted feet planted (two-bone IK)
    smooth_hz: float | None = None  # zero-phase low-pass of the result's rotations, cut-off in Hz
    clamp_deg: float | None = DEFAULT_CLAMP_DEG  # hold each joint within the inputs' range plus this (None: off)
    dtw_band: float | None = DTW_BAND_SECONDS  # align='dtw': seconds either side of the diagonal (None: no band)

    @property
    def cleanup(self) -> CleanupSettings:
        return CleanupSettings(self.foot_lock, self.smooth_hz, self.clamp_deg)


@dataclass(frozen=True)
class BlendResult:
    """The blended clip and everything that explains it."""

    clip: Clip
    pair: PreparedPair
    analysis: Analysis
    recipe: Recipe
    n_components: int
    sigma: float  # σ(n) reached by the chosen n
    rows: np.ndarray  # (F_base, K) the recipe's rows, before clean-up
    raw_clip: Clip | None  # the blend before clean-up (None where not kept: `finish_blend`)
    cleanup: Cleanup

    @property
    def name(self) -> str:
        return self.clip.name

    @property
    def notes(self) -> tuple[str, ...]:
        """Every line the user should see: the pair's, then the clean-up's."""
        return self.pair.notes + self.cleanup.notes


@on_one_blas_thread
def analyze_pair(pair: PreparedPair) -> Analysis:
    """METHOD.md steps 2-4: stack A and B, mean pose, eigen-decomposition, σ."""
    return fit_pca(pair.fit_a, pair.fit_b)


def choose_n_components(analysis: Analysis, n_components: int | None, sigma: float | None) -> int:
    """n given directly (0..K), or the smallest k whose σ(k) reaches the target."""
    if n_components is not None and sigma is not None:
        raise PcaBlendError("give either n or a σ target, not both")
    if n_components is not None:
        return analysis.check_n(n_components)  # refuses 2.7 rather than rounding it
    return analysis.n_for_sigma(DEFAULT_SIGMA if sigma is None else sigma)


def blend_rows(pair: PreparedPair, analysis: Analysis, recipe: Recipe, n_components: int) -> np.ndarray:
    """(F_base, K) the recipe on the base clip's own frames, each paired with the other clip's."""
    return evaluate_recipe(recipe, analysis, pair.a_on_base, pair.b_on_base, n_components)


RECIPE_NAME_CHARACTERS = 32  # of a custom recipe's formula in a result's name


def recipe_label(recipe: Recipe) -> str:
    """A preset's id, or a custom recipe's formula without spaces, shortened to at most
    RECIPE_NAME_CHARACTERS ('…' marks a cut)."""
    if recipe.name != "custom":
        return recipe.name
    formula = recipe.formula().replace(" ", "")
    if len(formula) <= RECIPE_NAME_CHARACTERS:
        return formula
    return formula[:RECIPE_NAME_CHARACTERS - 1] + "…"


def uses_n(recipe: Recipe) -> bool:
    """Does n change the recipe's blend? Only through a top or rest term (eq9, A + B, has none)."""
    return any(term.endswith((".top", ".rest")) for term in recipe.terms)


def result_name(clip_a: Clip, clip_b: Clip, recipe: Recipe, n_components: int) -> str:
    """E.g. 'walk_a+walk_b eq11 n=5': the inputs, the recipe (a custom one by its formula) and
    n where n plays a part ('walk_a+walk_b eq9', 'walk_a+walk_b 0.5*A+0.5*B')."""
    name = f"{clip_a.name}+{clip_b.name} {recipe_label(recipe)}"
    return f"{name} n={n_components}" if uses_n(recipe) else name


@on_one_blas_thread
def blend_clips(clip_a: Clip, clip_b: Clip, settings: BlendSettings = BlendSettings(), *,
                still: tuple[tuple[str, ...], tuple[str, ...]] = ((), ()),
                carry_rotations: bool = False) -> BlendResult:
    """The whole method of METHOD.md on two clips, then the clean-up the settings ask for;
    `still` names the joints A's and B's sources leave unanimated (see `prepare_pair`);
    `carry_rotations` as `finish_blend` has it."""
    recipe = parse_recipe(settings.recipe)
    pair = prepare_pair(clip_a, clip_b, base=settings.base, frame_count=settings.frame_count,
                        align=settings.align, align_facing=settings.align_facing, space=settings.space,
                        up=settings.up, feet=settings.feet, still_a=still[0], still_b=still[1],
                        dtw_band=settings.dtw_band)
    analysis = analyze_pair(pair)
    n = choose_n_components(analysis, settings.n_components, settings.sigma)
    return finish_blend(pair, analysis, recipe, n, settings.cleanup, carry_rotations=carry_rotations)


@dataclass(frozen=True)
class PairConstants:
    """What finishing a blend needs of an analysed pair that no choice of n, recipe or
    clean-up changes: worked out once where the same pair is finished again and again (Live)."""

    limit_basis: object  # the joint limits' axes (`RowsAndClips.limit_basis`)
    limit_ranges: tuple[np.ndarray, np.ndarray] | None  # the inputs' ranges along them (None: not known)
    floor: np.ndarray | None  # the base's ground level per foot point (None: no feet, or not known)
    root: int  # the motion root's joint index in the base clip
    base_feet: object = None  # the base's ankles the foot lock follows (`footlock.base_feet`; None: not known)


@on_one_blas_thread
def pair_constants(pair: PreparedPair) -> PairConstants:
    from ..cleanup.footlock import base_feet
    from ..cleanup.limits import basis_ranges
    from ..gait.contacts import ground_levels

    base = pair.base_clip
    gait = pair.base_gait
    basis = pair.space.limit_basis(pair.a_all, pair.b_all)
    return PairConstants(basis, basis_ranges(pair.a_all, pair.b_all, basis),
                         None if gait is None else ground_levels(base, gait.feet, pair.up),
                         base.skeleton.joint_index(pair.motion_root),
                         None if gait is None else base_feet(base, gait.feet))


@on_one_blas_thread
def finish_blend(pair: PreparedPair, analysis: Analysis, recipe: Recipe, n_components: int,
                 cleanup: CleanupSettings = CleanupSettings(), *, constants: PairConstants | None = None,
                 keep_raw: bool = True, carry_rotations: bool = False) -> BlendResult:
    """Blend an analysed pair and clean the result up (joint limits, smoothing, planted feet).

    ``constants`` (`pair_constants`) saves working them out again; without ``keep_raw`` the
    blend before clean-up is made into a clip only where the clean-up needs it (Live shows
    the cleaned result alone), and `BlendResult.raw_clip` may be None. With
    ``carry_rotations`` the result clip keeps the rotations it was made from
    (`Clip.joint_rotations`), which save a bake that follows turning its channels back into
    matrices; without it they are let go (the memory of a long clip).
    """
    name = result_name(pair.clip_a, pair.clip_b, recipe, n_components)
    rows = blend_rows(pair, analysis, recipe, n_components)
    changes_rows = cleanup.clamp_deg is not None or cleanup.smooth_hz is not None
    raw = result_clip(pair, rows, name) if keep_raw or not changes_rows else None
    if changes_rows:  # the clean-up makes a clip of its own rows: the raw one's rotations are of no use to it
        raw = _without_rotations(raw)
    base = pair.base_clip
    if constants is None:  # once only: what the clean-up asks for is worked out where it runs
        constants = PairConstants(pair.space.limit_basis(pair.a_all, pair.b_all), None, None,
                                  base.skeleton.joint_index(pair.motion_root))
    space = RowsAndClips(
        to_clip=lambda cleaned, template, columns: result_clip(pair, cleaned, name, template, columns),
        to_rows=lambda clip, columns: result_rows(pair, clip, columns),
        input_ranges=(pair.a_all, pair.b_all), limit_basis=constants.limit_basis,
        limit_ranges=constants.limit_ranges, columns_of=lambda joints: rows_columns(pair, joints))
    gait = pair.base_gait
    done = clean_up(rows, raw, space, base, cleanup, feet=None if gait is None else gait.feet,
                    contacts=None if gait is None else gait.contacts, up=pair.up, root=constants.root,
                    floor=constants.floor, base_feet=constants.base_feet)
    done, raw = _let_go_of_rotations(done, raw, keep_result=carry_rotations)
    return BlendResult(done.clip, pair, analysis, recipe, n_components, float(analysis.sigma_at(n_components)),
                       rows, raw, done)


def _without_rotations(clip: Clip | None) -> Clip | None:
    """The clip without the rotations it carries (itself where it carries none)."""
    if clip is None or clip.joint_rotations is None:
        return clip
    return clip.with_motion(clip.motion, joint_rotations=None)


def _let_go_of_rotations(done: Cleanup, raw: Clip | None, keep_result: bool) -> tuple[Cleanup, Clip | None]:
    """The clean-up and the raw blend without the rotations their clips carry
    (`Clip.joint_rotations`, 72 bytes a joint a frame: 144 MB a clip of 100k frames and 20
    joints), the result's kept if ``keep_result``; a raw blend that is the result stays it."""
    result = done.clip if keep_result else _without_rotations(done.clip)
    raw = result if raw is done.clip else _without_rotations(raw)
    lock = done.foot_lock
    if lock is not None:
        lock = replace(lock, clip=_without_rotations(lock.clip))
    return replace(done, clip=result, foot_lock=lock), raw
