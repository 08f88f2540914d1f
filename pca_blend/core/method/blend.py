"""The whole blend on plain clips: pair the clips, fit the PCA, apply a recipe, map back.

This is the pipeline that the panel's operators and the batch command share; it never
touches Blender.
"""

from __future__ import annotations

import operator
from dataclasses import dataclass

import numpy as np

from ..align.modes import ALIGN_MODES, Alignment, align as align_frames
from ..method.analysis import Analysis, fit_pca
from ..rotations.euler import recentre_drifting, unwrap
from ..motion.clip import Clip, check_frame_time
from ..errors import PcaBlendError
from ..method.recipes import Recipe, evaluate_recipe, parse_recipe
from ..motion.skeletons import check_same_layout, rotation_columns_matching
from ..cleanup.steps import Cleanup, CleanupSettings, clean_up

BASES = ("a", "b")
DEFAULT_RECIPE = "eq11"
DEFAULT_SIGMA = 0.9
DEFAULT_BASE = "b"  # as in the paper: the result takes B's root translation
DEFAULT_ALIGN = "cycle"  # measured best on the real walking pairs: README, "Which alignment, measured"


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
    foot_lock: bool = True  # keep the base clip's planted feet planted (two-bone IK)
    smooth_hz: float | None = None  # zero-phase low-pass of the result's rotations, cut-off in Hz
    clamp_deg: float | None = None  # hold each rotation channel within the inputs' range plus this

    @property
    def cleanup(self) -> CleanupSettings:
        return CleanupSettings(self.foot_lock, self.smooth_hz, self.clamp_deg)


@dataclass(frozen=True)
class PreparedPair:
    """Two clips made comparable: heading split off, unwrapped, on one branch, time-aligned."""

    clip_a: Clip
    clip_b: Clip
    base: str
    alignment: Alignment
    b_columns: np.ndarray  # B's rotation columns (motion indices) in A's column order
    base_heading: np.ndarray | None  # (F_base,) the base clip's heading, if facing is aligned
    euler_repairs: tuple[str, ...] = ()  # joints whose Euler triples were switched near gimbal lock
    a_all: np.ndarray | None = None  # (F_a, K) all of A's rotations as analysed (unwrapped, one branch)
    b_all: np.ndarray | None = None  # (F_b, K) all of B's, lined up with A's columns
    recentred: tuple[str, ...] = ()  # channels unwrapping had let drift by whole turns, put back

    @property
    def a(self) -> np.ndarray:
        """(N, K) rotations of A the PCA is fitted to."""
        return self.alignment.a_fit

    @property
    def b(self) -> np.ndarray:
        return self.alignment.b_fit

    @property
    def frame_count(self) -> int:
        return self.alignment.frame_count

    @property
    def base_clip(self) -> Clip:
        return self.clip_a if self.base == "a" else self.clip_b

    @property
    def channel_labels(self) -> list[str]:
        labels = self.clip_a.skeleton.channel_labels()
        return [labels[i] for i in self.clip_a.skeleton.rotation_columns()]


@dataclass(frozen=True)
class BlendResult:
    """The blended clip and everything that explains it."""

    clip: Clip
    pair: PreparedPair
    analysis: Analysis
    recipe: Recipe
    n_components: int
    sigma: float  # σ(n) reached by the chosen n
    raw_clip: Clip | None = None  # the blend before clean-up (None: no clean-up was asked for)
    cleanup: Cleanup | None = None

    @property
    def name(self) -> str:
        return self.clip.name


def _check_clip(clip: Clip, label: str) -> None:
    where = clip.source or clip.name
    if clip.frame_count < 2:
        count = clip.frame_count
        raise PcaBlendError(f"clip {label} ({where}) has {count} frame{'' if count == 1 else 's'}; "
                            "a blend needs at least 2")
    if clip.skeleton.rotation_columns().size == 0:
        raise PcaBlendError(f"clip {label} ({where}) has no rotation channels to analyse")
    check_frame_time(clip)
    if not np.isfinite(clip.motion).all():
        raise PcaBlendError(f"clip {label} ({where}) holds values that are not finite numbers")


def prepare_pair(
    clip_a: Clip, clip_b: Clip, *, base: str = DEFAULT_BASE, frame_count: int | None = None,
    align: str = DEFAULT_ALIGN, align_facing: bool = True,
) -> PreparedPair:
    """Check the skeletons and pair the two clips' frames for the analysis."""
    if base not in BASES:
        raise PcaBlendError(f"base must be 'a' or 'b', got {base!r}")
    if align not in ALIGN_MODES:
        raise PcaBlendError(f"unknown alignment mode {align!r}; choose from {', '.join(ALIGN_MODES)}")
    _check_clip(clip_a, "A")
    _check_clip(clip_b, "B")
    check_same_layout(clip_a, clip_b)
    if frame_count is not None:
        try:
            frame_count = operator.index(frame_count)
        except TypeError:
            raise PcaBlendError(f"the frame count must be a whole number, got {frame_count!r}") from None
        if frame_count < 2:
            raise PcaBlendError(f"the analysis needs at least 2 frames, got frame count {frame_count}")

    base_heading = None
    work_a, work_b = clip_a, clip_b
    if align_facing:
        from .heading import remove_heading

        # Frame by frame, before any resampling: blend the turn-free rest, so that (eq9 above
        # all) the heading both clips share is not added twice.
        work_a, heading_a = remove_heading(clip_a)
        work_b, heading_b = remove_heading(clip_b)
        base_heading = heading_a if base == "a" else heading_b

    b_columns = rotation_columns_matching(clip_a, clip_b)
    a = unwrap(work_a.rotations)
    b = unwrap(work_b.motion[:, b_columns])
    a, b, repairs = _stabilise(clip_a, a, b)
    a, b, drifting = recentre_drifting(a, b)
    labels = [clip_a.skeleton.channel_labels()[i] for i in clip_a.skeleton.rotation_columns()]
    # Contacts and cycles come from the clips as they are (their feet on their own paths).
    alignment = align_frames(align, clip_a, clip_b, a, b, base, frame_count)
    return PreparedPair(clip_a, clip_b, base, alignment, b_columns, base_heading, repairs, a, b,
                        tuple(labels[i] for i in drifting))


def _stabilise(clip_a: Clip, a: np.ndarray, b: np.ndarray):
    """Euler triples kept continuous near gimbal lock, and B on A's branch (METHOD.md)."""
    from ..rotations.continuity import stabilise_pair

    a, b, repair = stabilise_pair(a, b, clip_a.skeleton.rotation_triples())
    return a, b, tuple(repair.labels)


def analyze_pair(pair: PreparedPair) -> Analysis:
    """METHOD.md steps 2-4: stack A and B, mean pose, eigen-decomposition, σ."""
    return fit_pca(pair.a, pair.b)


def choose_n_components(analysis: Analysis, n_components: int | None, sigma: float | None) -> int:
    """n given directly (0..K), or the smallest k whose σ(k) reaches the target."""
    if n_components is not None and sigma is not None:
        raise PcaBlendError("give either n or a σ target, not both")
    if n_components is not None:
        return analysis.check_n(n_components)  # refuses 2.7 rather than rounding it
    return analysis.n_for_sigma(DEFAULT_SIGMA if sigma is None else sigma)


def blend_rotations(pair: PreparedPair, analysis: Analysis, recipe: Recipe, n_components: int) -> np.ndarray:
    """(F_base, K) the recipe on the base clip's own frames, each paired with the other clip's
    (heading-free where facing is aligned; A's column order)."""
    alignment = pair.alignment
    return evaluate_recipe(recipe, analysis, alignment.a_on_base, alignment.b_on_base, n_components)


def result_clip(pair: PreparedPair, rotations: np.ndarray, name: str) -> Clip:
    """The base clip with the blended rotations: its timeline, root path and hierarchy, and
    its heading given back."""
    base_clip = pair.base_clip
    motion = base_clip.motion.copy()
    columns = base_clip.skeleton.rotation_columns() if pair.base == "a" else pair.b_columns
    motion[:, columns] = rotations
    clip = base_clip.with_motion(motion, name=name, source="")
    if pair.base_heading is not None:
        from .heading import apply_heading

        # The base's own root values as reference, so the result stays on the file's Euler branch.
        root = next(i for i, joint in enumerate(base_clip.skeleton.joints) if joint.parent == -1)
        reference = base_clip.motion[:, base_clip.skeleton.joint_rotation_columns(root)]
        clip = apply_heading(clip, pair.base_heading, reference=reference)
    return clip


def blend_pair(pair: PreparedPair, analysis: Analysis, recipe: Recipe, n_components: int,
               name: str | None = None) -> Clip:
    """The paper's blend, without clean-up, as a clip."""
    rotations = blend_rotations(pair, analysis, recipe, n_components)
    return result_clip(pair, rotations, name or result_name(pair.clip_a, pair.clip_b, recipe, n_components))


def result_name(clip_a: Clip, clip_b: Clip, recipe: Recipe, n_components: int) -> str:
    """E.g. 'walk_a+walk_b eq11 n=5': the inputs, the recipe and n."""
    return f"{clip_a.name}+{clip_b.name} {recipe.name} n={n_components}"


def blend_clips(clip_a: Clip, clip_b: Clip, settings: BlendSettings = BlendSettings()) -> BlendResult:
    """The whole method of METHOD.md on two clips, then the clean-up the settings ask for."""
    recipe = parse_recipe(settings.recipe)
    pair = prepare_pair(clip_a, clip_b, base=settings.base, frame_count=settings.frame_count,
                        align=settings.align, align_facing=settings.align_facing)
    analysis = analyze_pair(pair)
    n = choose_n_components(analysis, settings.n_components, settings.sigma)
    return finish_blend(pair, analysis, recipe, n, settings)


def finish_blend(pair: PreparedPair, analysis: Analysis, recipe: Recipe, n_components: int,
                 settings: BlendSettings = BlendSettings()) -> BlendResult:
    """Blend an analysed pair and clean the result up (joint limits, smoothing, planted feet)."""
    name = result_name(pair.clip_a, pair.clip_b, recipe, n_components)
    rotations = blend_rotations(pair, analysis, recipe, n_components)
    raw = result_clip(pair, rotations, name)
    cleanup = clean_up(rotations, raw, lambda cleaned: result_clip(pair, cleaned, name), (pair.a_all, pair.b_all),
                       pair.base_clip, settings.cleanup)
    return BlendResult(cleanup.clip, pair, analysis, recipe, n_components, float(analysis.sigma_at(n_components)),
                       raw, cleanup)
