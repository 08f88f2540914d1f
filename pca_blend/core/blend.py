"""The whole blend on plain clips: pair the clips, fit the PCA, apply a recipe, map back.

This is the pipeline that the panel's operators and the batch command share; it never
touches Blender.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .analysis import Analysis, fit_pca
from .angles import align_branch, unwrap
from .clip import Clip
from .errors import PcaBlendError
from .recipes import Recipe, evaluate_recipe, parse_recipe
from .skeletons import check_same_layout, rotation_columns_matching
from .timing import resample

ALIGN_MODES = ("resample",)
BASES = ("a", "b")
DEFAULT_RECIPE = "eq11"
DEFAULT_SIGMA = 0.9
DEFAULT_BASE = "b"  # as in the paper: the result takes B's root translation


@dataclass(frozen=True)
class BlendSettings:
    """What the user chose. Give `n_components` or `sigma` (a σ target); neither means σ 0.9."""

    recipe: str = DEFAULT_RECIPE
    n_components: int | None = None
    sigma: float | None = None
    base: str = DEFAULT_BASE
    frame_count: int | None = None  # resolution of the analysis; None: the base clip's
    align: str = "resample"


@dataclass(frozen=True)
class PreparedPair:
    """Two clips made comparable: unwrapped, on one branch, resampled to one frame count."""

    clip_a: Clip
    clip_b: Clip
    base: str
    a: np.ndarray  # (frame_count, K) rotations of A in radians, A's column order
    b: np.ndarray  # (frame_count, K) rotations of B, lined up with A's columns
    b_columns: np.ndarray  # B's rotation columns (motion indices) in A's column order

    @property
    def frame_count(self) -> int:
        return int(self.a.shape[0])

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

    @property
    def name(self) -> str:
        return self.clip.name


def _check_clip(clip: Clip, label: str) -> None:
    where = clip.source or clip.name
    if clip.frame_count == 0:
        raise PcaBlendError(f"clip {label} ({where}) has no frames")
    if clip.skeleton.rotation_columns().size == 0:
        raise PcaBlendError(f"clip {label} ({where}) has no rotation channels to analyse")


def prepare_pair(
    clip_a: Clip, clip_b: Clip, *, base: str = DEFAULT_BASE, frame_count: int | None = None,
    align: str = "resample",
) -> PreparedPair:
    """Check the skeletons and bring both clips' rotations onto one common frame count."""
    if base not in BASES:
        raise PcaBlendError(f"base must be 'a' or 'b', got {base!r}")
    if align not in ALIGN_MODES:
        raise PcaBlendError(f"unknown alignment mode {align!r}; choose from {', '.join(ALIGN_MODES)}")
    _check_clip(clip_a, "A")
    _check_clip(clip_b, "B")
    check_same_layout(clip_a, clip_b)
    base_clip = clip_a if base == "a" else clip_b
    count = base_clip.frame_count if frame_count is None else int(frame_count)
    if count < 2:
        raise PcaBlendError(f"the analysis needs at least 2 frames, got frame count {count}")

    b_columns = rotation_columns_matching(clip_a, clip_b)
    a = unwrap(clip_a.rotations)
    # METHOD.md: one branch for both clips, so +179° in A and -179° in B are 2° apart.
    b = align_branch(a, unwrap(clip_b.motion[:, b_columns]))
    return PreparedPair(clip_a, clip_b, base, resample(a, count), resample(b, count), b_columns)


def analyze_pair(pair: PreparedPair) -> Analysis:
    """METHOD.md steps 2-4: stack A and B, mean pose, eigen-decomposition, σ."""
    return fit_pca(pair.a, pair.b)


def choose_n_components(analysis: Analysis, n_components: int | None, sigma: float | None) -> int:
    """n given directly (0..K), or the smallest k whose σ(k) reaches the target."""
    if n_components is not None and sigma is not None:
        raise PcaBlendError("give either n or a σ target, not both")
    if n_components is not None:
        return analysis.check_n(int(n_components))
    return analysis.n_for_sigma(DEFAULT_SIGMA if sigma is None else float(sigma))


def blend_pair(pair: PreparedPair, analysis: Analysis, recipe: Recipe, n_components: int,
               name: str | None = None) -> Clip:
    """Apply the recipe and map the blend back onto the base clip's own frames and hierarchy."""
    blended = evaluate_recipe(recipe, analysis, pair.a, pair.b, n_components)
    base_clip = pair.base_clip
    on_base_frames = resample(blended, base_clip.frame_count)
    motion = base_clip.motion.copy()
    columns = base_clip.skeleton.rotation_columns() if pair.base == "a" else pair.b_columns
    motion[:, columns] = on_base_frames
    return base_clip.with_motion(
        motion, name=name or result_name(pair.clip_a, pair.clip_b, recipe, n_components), source=""
    )


def result_name(clip_a: Clip, clip_b: Clip, recipe: Recipe, n_components: int) -> str:
    """E.g. 'walk_a+walk_b eq11 n=5': the inputs, the recipe and n."""
    return f"{clip_a.name}+{clip_b.name} {recipe.name} n={n_components}"


def blend_clips(clip_a: Clip, clip_b: Clip, settings: BlendSettings = BlendSettings()) -> BlendResult:
    """The whole method of METHOD.md on two clips."""
    recipe = parse_recipe(settings.recipe)
    pair = prepare_pair(clip_a, clip_b, base=settings.base, frame_count=settings.frame_count,
                        align=settings.align)
    analysis = analyze_pair(pair)
    n = choose_n_components(analysis, settings.n_components, settings.sigma)
    clip = blend_pair(pair, analysis, recipe, n)
    return BlendResult(clip, pair, analysis, recipe, n, float(analysis.sigma_at(n)))
