"""The report's figures on every real walking pair, under the default alignment."""

import numpy as np
import pytest

from conftest import mocap_dir
from pca_blend.core.method.blend import BlendSettings, blend_clips
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.method.figures import blend_figures

PAIRS = (("131_01.bvh", "131_02.bvh"), ("142_05_EDIT_LOOP.bvh", "142_08_EDIT_LOOP.bvh"),
         ("137_33_EDIT_LOOP.bvh", "137_38_EDIT_LOOP.bvh"))
RECIPES = ("eq9", "eq10", "eq11", "eq12", "eq13")


@pytest.fixture(scope="module", params=PAIRS, ids=lambda p: f"{p[0][:6]}+{p[1][:6]}")
def real_pair(request):
    folder = mocap_dir()
    if folder is None:
        pytest.skip("PCA_BLEND_MOCAP_DIR is not set to a folder of real clips")
    return read_bvh(folder / request.param[0]), read_bvh(folder / request.param[1])


def figures_of(pair, **settings):
    result = blend_clips(*pair, BlendSettings(**settings))
    return result, blend_figures(result)


def _finite(figures):
    values = [v for k, v in figures.items() if isinstance(v, float)] + list(figures["foot_skate"].values())
    return all(np.isfinite(values))


@pytest.mark.parametrize("recipe", RECIPES)
def test_every_recipe_runs_under_the_default_alignment_with_finite_figures(real_pair, recipe):
    result, figures = figures_of(real_pair, recipe=recipe)
    assert result.pair.pairing.mode == "cycle" and not result.pair.pairing.warnings
    assert np.isfinite(result.clip.motion).all()
    assert _finite(figures)
    assert figures["contact_frames"] > 0


@pytest.mark.parametrize("recipe, input_", [("eq10", "a"), ("eq11", "a"), ("eq12", "b"), ("eq13", "b")])
def test_a_recipe_that_gives_back_an_input_measures_zero_to_it(real_pair, recipe, input_):
    k = real_pair[0].skeleton.rotation_columns().size
    _, figures = figures_of(real_pair, recipe=recipe, n_components=k, foot_lock=False)
    assert figures[f"geodesic_to_{input_}_deg"] < 1e-6
    assert figures[f"space_rms_to_{input_}_deg"] < 1e-9


def test_eq11s_distance_to_a_is_the_part_of_b_minus_a_outside_the_top_components(real_pair):
    result, figures = figures_of(real_pair, recipe="eq11")
    pair, analysis, n = result.pair, result.analysis, result.n_components
    outside = (pair.b_on_base - pair.a_on_base) @ analysis.eigenvectors[:, n:]
    rms = np.degrees(np.sqrt(np.sum(outside**2) / outside.shape[0] / analysis.channel_count))
    assert figures["space_rms_to_a_deg"] == pytest.approx(rms, rel=1e-9)


def test_the_base_clips_own_foot_skate_is_small_next_to_a_leg_length_a_second(real_pair):
    _, figures = figures_of(real_pair, recipe="eq11")
    assert figures["foot_skate"]["base_leg_lengths_per_s"] < 0.3


@pytest.mark.parametrize("recipe", ["eq10", "eq11", "eq12", "eq13"])
def test_the_foot_lock_brings_foot_skate_near_the_base_clips_own(real_pair, recipe):
    _, figures = figures_of(real_pair, recipe=recipe)
    skate = figures["foot_skate"]
    assert skate["result_leg_lengths_per_s"] <= 1.2 * skate["base_leg_lengths_per_s"] + 0.02
    assert skate["raw_leg_lengths_per_s"] > skate["result_leg_lengths_per_s"]  # it was needed


def test_eq9_foot_skate_is_reported_raw_and_cleaned(real_pair):
    _, figures = figures_of(real_pair, recipe="eq9")
    skate = figures["foot_skate"]
    assert np.isfinite([skate["raw_leg_lengths_per_s"], skate["result_leg_lengths_per_s"]]).all()
    assert figures["cleanup"]["foot_lock"] and figures["cleanup"]["locked_frames"] > 0


@pytest.mark.parametrize("recipe", ["eq10", "eq11", "eq12", "eq13"])
def test_no_joint_pops_under_the_defaults(real_pair, recipe):
    _, figures = figures_of(real_pair, recipe=recipe)
    assert figures["pops"]["count"] == 0, figures["pops"]
    assert figures["raw_pops"]["count"] == 0, figures["raw_pops"]


@pytest.mark.parametrize("recipe", ["eq10", "eq11", "eq12", "eq13"])
def test_the_paired_time_of_the_other_clip_never_goes_back_unless_it_loops(real_pair, recipe):
    result, _ = figures_of(real_pair, recipe=recipe)
    pairing = result.pair.pairing
    if not pairing.cyclic_other:
        assert np.all(np.diff(pairing.other_times) >= -1e-12)


def test_no_single_channel_holds_most_of_the_variance_in_the_tangent_space(real_pair):
    _, figures = figures_of(real_pair, recipe="eq11")
    assert figures["largest_channel"]["share"] < 0.5


@pytest.mark.parametrize("recipe", ["eq10", "eq11", "eq12", "eq13"])
def test_no_hinge_bends_more_than_five_degrees_beyond_the_inputs_range(real_pair, recipe):
    _, figures = figures_of(real_pair, recipe=recipe)
    hinges = figures["hinges"]
    assert hinges["joints"], "a walk has knees and elbows"
    assert hinges["worst_excess_deg"] <= 5.0, hinges


@pytest.mark.parametrize("recipe", ["eq10", "eq11", "eq12", "eq13"])
def test_the_foot_lock_keeps_the_root_calm_the_knees_gentle_and_the_feet_out_of_the_floor(real_pair, recipe):
    _, figures = figures_of(real_pair, recipe=recipe)
    lock = figures["foot_lock"]
    assert lock["root_acceleration_ratio"] <= 1.5, lock
    assert lock["knee_speed_ratio"] <= 1.5, lock
    assert lock["sink_max_leg_lengths"] <= 0.02 + 1e-9, lock
