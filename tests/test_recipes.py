"""Recipes (METHOD.md step 6): the grammar, the presets eq9-eq13 and what they give."""

import ast
import re
from pathlib import Path

import numpy as np
import pytest

from pca_blend.core.method import recipes
from pca_blend.core.method.analysis import Analysis, fit_pca
from pca_blend.core.errors import PcaBlendError
from pca_blend.core.method.recipes import (
    PRESET_DESCRIPTIONS,
    PRESETS,
    TERMS,
    Recipe,
    evaluate_recipe,
    parse_recipe,
)

CHANNELS = 12
FRAMES = 75


def correlated_clips(constant: tuple[int, ...], seed: int):
    """Two (75, 12) 'walks' in radians from shared smooth signals; ``constant`` columns fixed."""
    rng = np.random.default_rng(seed)
    varying = [c for c in range(CHANNELS) if c not in constant]
    mixing = rng.normal(scale=0.4, size=(4, len(varying)))
    t = np.linspace(0.0, 2 * np.pi, FRAMES, endpoint=False)[:, None]
    clips = []
    for phase, amplitude in ((0.0, 1.0), (0.9, 1.4)):
        latent = amplitude * np.hstack(
            [np.sin(t + phase), np.cos(2 * t), np.sin(3 * t + phase), np.cos(t) ** 2]
        )
        motion = np.empty((FRAMES, CHANNELS))
        motion[:, varying] = latent @ mixing + rng.normal(scale=0.05, size=(FRAMES, len(varying)))
        motion[:, varying] += rng.normal(scale=0.1, size=len(varying))
        motion[:, list(constant)] = np.linspace(-0.3, 0.4, len(constant))
        clips.append(motion)
    return clips[0], clips[1]


@pytest.fixture(params=["full_rank", "constant_channels"])
def blend_case(request):
    """(analysis, A, B): equal frame counts, once without and once with 3 constant channels."""
    constant = (2, 5, 9) if request.param == "constant_channels" else ()
    a, b = correlated_clips(constant, seed=3)
    return fit_pca(a, b), a, b


def blend(recipe_text: str, case, n: int) -> np.ndarray:
    analysis, a, b = case
    return evaluate_recipe(parse_recipe(recipe_text), analysis, a, b, n)


def error_message(text: str) -> str:
    with pytest.raises(PcaBlendError) as error:
        parse_recipe(text)
    return str(error.value)


# --- presets ------------------------------------------------------------------------------


def test_presets_are_the_papers_five():
    assert PRESETS == {
        "eq9": "A + B",
        "eq10": "A + B.rest - mean",
        "eq11": "A.top + B.rest - mean",
        "eq12": "A.rest - mean + B",
        "eq13": "A.rest - mean + B.top",
    }


def test_every_preset_has_a_description():
    assert set(PRESET_DESCRIPTIONS) == set(PRESETS)
    assert all(PRESET_DESCRIPTIONS.values())


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_preset_parses_to_the_coefficients_of_its_formula(preset):
    recipe = parse_recipe(preset)
    assert recipe.name == preset
    assert recipe.text == PRESETS[preset]
    assert recipe.coefficients == parse_recipe(PRESETS[preset]).coefficients


def test_eq11_equals_its_formula_typed_out():
    assert parse_recipe("eq11").coefficients == {"A.top": 1.0, "B.rest": 1.0, "mean": -1.0}
    assert parse_recipe("eq11").coefficients == parse_recipe("A.top + B.rest - mean").coefficients


def test_preset_id_ignores_case_and_surrounding_space():
    assert parse_recipe("  EQ13\t").name == "eq13"


def test_typed_expression_is_a_custom_recipe_keeping_its_text():
    recipe = parse_recipe(" A + B ")
    assert recipe.name == "custom"
    assert recipe.text == " A + B "


# --- the grammar --------------------------------------------------------------------------


def test_multiplication_binds_tighter_than_addition():
    assert parse_recipe("A + 2*B - 0.5*mean").coefficients == {"A": 1.0, "B": 2.0, "mean": -0.5}


def test_number_may_stand_on_either_side_of_a_term():
    assert parse_recipe("2*A*3 + B.top*0.25").coefficients == {"A": 6.0, "B.top": 0.25}


def test_unary_minus_negates_a_term():
    assert parse_recipe("-A + B").coefficients == {"A": -1.0, "B": 1.0}


def test_unary_signs_combine():
    assert parse_recipe("--A + -+B - -mean").coefficients == {"A": 1.0, "B": -1.0, "mean": 1.0}


def test_unary_minus_after_multiplication():
    assert parse_recipe("2*-A").coefficients == {"A": -2.0}


def test_parentheses_distribute_a_weight():
    assert parse_recipe("0.5*(A + B)").coefficients == {"A": 0.5, "B": 0.5}
    assert parse_recipe("(A + B)*0.5").coefficients == {"A": 0.5, "B": 0.5}


def test_minus_before_parentheses_negates_every_term():
    coefficients = parse_recipe("B - (A.rest - mean)").coefficients
    assert coefficients == {"A.rest": -1.0, "B": 1.0, "mean": 1.0}


def test_nested_parentheses_multiply_out():
    coefficients = parse_recipe("2*(A - 0.5*(B - mean))").coefficients
    assert coefficients == {"A": 2.0, "B": -1.0, "mean": 1.0}


def test_number_in_parentheses_may_weight_a_term():
    assert parse_recipe("(1 - 0.25)*A + (2)*(B)").coefficients == {"A": 0.75, "B": 2.0}


def test_scientific_and_short_decimal_numbers():
    coefficients = parse_recipe("2e-1*A + 1E1*B + .5*mean + 1.*A.top + 2.5e+0*B.top").coefficients
    assert coefficients == {"A": 0.2, "A.top": 1.0, "B": 10.0, "B.top": 2.5, "mean": 0.5}


def test_whitespace_and_tabs_anywhere():
    spaced = parse_recipe("\tA.top+B.rest \t-\n  mean  ").coefficients
    assert spaced == parse_recipe("eq11").coefficients


def test_names_ignore_letter_case():
    assert parse_recipe("a.TOP + b.Rest - MEAN").coefficients == parse_recipe("eq11").coefficients


def test_weights_of_the_same_term_add_up():
    assert parse_recipe("A + A + 0.5*B - B").coefficients == {"A": 2.0, "B": -0.5}


def test_terms_that_cancel_are_dropped():
    assert parse_recipe("A - A + B").coefficients == {"B": 1.0}
    assert parse_recipe("0*A.top + B").coefficients == {"B": 1.0}


def test_coefficients_come_in_canonical_term_order():
    recipe = parse_recipe("mean + B.rest + B + A.rest + A.top + B.top + A")
    assert list(recipe.coefficients) == list(TERMS)
    assert recipe.terms == TERMS


def test_every_term_name_parses_to_itself():
    for name in TERMS:
        assert parse_recipe(name).coefficients == {name: 1.0}


# --- formula --------------------------------------------------------------------------------


def test_formula_of_eq11_reads_like_the_paper():
    assert parse_recipe("eq11").formula() == "A.top + B.rest - mean"


def test_formula_writes_weights_and_a_leading_minus():
    assert parse_recipe("2*B - 0.5*A + 1e-3*mean").formula() == "-0.5*A + 2*B + 0.001*mean"


@pytest.mark.parametrize(
    "text", [*sorted(PRESETS), "-0.1*A + 3*B.top - 2.5e-7*mean", "0.1*A.rest + 0.2*A.rest + B"]
)
def test_formula_parses_back_to_the_same_coefficients(text):
    recipe = parse_recipe(text)
    assert parse_recipe(recipe.formula()).coefficients == recipe.coefficients


def test_recipe_built_directly_drops_zero_weights_and_orders_terms():
    recipe = Recipe("custom", "", {"mean": -1, "A": 0, "B.rest": 2})
    assert list(recipe.coefficients.items()) == [("B.rest", 2.0), ("mean", -1.0)]


def test_recipe_built_directly_rejects_unknown_term():
    with pytest.raises(PcaBlendError, match="unknown term 'C'"):
        Recipe("custom", "", {"C": 1.0})


# --- errors ---------------------------------------------------------------------------------


def test_unknown_name_error_points_at_the_name():
    assert error_message("A.top + B.rst") == (
        "recipe 'A.top + B.rst': unknown name 'B.rst' at column 9\n"
        "  A.top + B.rst\n"
        "          ^"
    )


@pytest.mark.parametrize(
    ("text", "message", "column"),
    [
        ("A / 2", "unexpected character '/'", 3),
        ("A @ B", "unexpected character '@'", 3),
        ("A.top ** 2", "unexpected '**' (there are no powers)", 7),
        ("A + B)", "unmatched ')'", 6),
        ("2 * (A + (B - mean)", "unclosed parenthesis", 5),
        ("A + B -", "trailing '-'", 7),
        ("A *", "trailing '*'", 3),
        ("A + ()", "unexpected ')'", 6),
        ("A * B.top", "cannot multiply two motion terms", 3),
        ("(A + B)*(A - B)", "cannot multiply two motion terms", 8),
        ("A + 1", "a number alone is not a motion", 5),
        ("-2 + A", "a number alone is not a motion", 1),
        ("2*3", "a number alone is not a motion", 1),
        ("2 A", "missing operator before 'A'", 3),
        ("(A B)", "missing operator or ')' before 'B'", 4),
        ("A + C", "unknown name 'C'", 5),
        ("A + B.", "unknown name 'B.'", 5),
        ("A + 1e999*B", "number '1e999' is too large", 5),
        ("__import__('os')", "unexpected character \"'\"", 12),
        ("__import__", "unknown name '__import__'", 1),
    ],
)
def test_error_names_the_column_of_the_offending_character(text, message, column):
    lines = error_message(text).split("\n")
    assert lines[0] == f"recipe {text!r}: {message} at column {column}"
    assert lines[1] == f"  {text}"
    assert lines[2] == "  " + " " * (column - 1) + "^"


def test_caret_stays_under_its_character_after_tabs():
    lines = error_message("A +\t\tB.rst").split("\n")
    assert lines[0].endswith("at column 6")
    assert lines[2] == "  " + "   \t\t" + "^"


def test_empty_recipe_is_an_error():
    for text in ("", "   \t"):
        assert error_message(text).startswith("recipe is empty: give a preset (eq9, eq10")


def test_recipe_whose_terms_cancel_is_an_error():
    message = error_message("A - A")
    assert message == "recipe 'A - A': the terms cancel out, nothing is left to blend"
    assert "cancel out" in error_message("0*B.top")


def test_recipe_must_be_text():
    with pytest.raises(PcaBlendError, match="must be text"):
        parse_recipe(None)


def test_recipes_module_never_calls_eval_exec_or_compile():
    tree = ast.parse(Path(recipes.__file__).read_text(encoding="utf-8"))
    calls = [node.func for node in ast.walk(tree) if isinstance(node, ast.Call)]
    builtins_called = {func.id for func in calls if isinstance(func, ast.Name)}
    methods_called = {func.attr for func in calls if isinstance(func, ast.Attribute)}
    assert not builtins_called & {"eval", "exec", "compile", "__import__"}
    assert "literal_eval" not in methods_called  # re.compile (a regex) is fine
    imports = [node for node in ast.walk(tree) if isinstance(node, ast.Import)]
    imported = {alias.name for node in imports for alias in node.names}
    assert not imported & {"ast", "builtins"}


# --- evaluation -------------------------------------------------------------------------------


@pytest.mark.parametrize("preset", ["eq10", "eq11"])
def test_eq10_and_eq11_with_all_components_give_clip_a(blend_case, preset):
    _, a, _ = blend_case
    assert np.allclose(blend(preset, blend_case, CHANNELS), a, rtol=0, atol=1e-9)


@pytest.mark.parametrize("preset", ["eq12", "eq13"])
def test_eq12_and_eq13_with_all_components_give_clip_b(blend_case, preset):
    _, _, b = blend_case
    assert np.allclose(blend(preset, blend_case, CHANNELS), b, rtol=0, atol=1e-9)


def test_eq11_with_zero_components_gives_clip_b(blend_case):
    _, _, b = blend_case
    assert np.allclose(blend("eq11", blend_case, 0), b, rtol=0, atol=1e-9)


def test_eq13_with_zero_components_gives_clip_a(blend_case):
    _, a, _ = blend_case
    assert np.allclose(blend("eq13", blend_case, 0), a, rtol=0, atol=1e-9)


def test_eq9_is_a_plus_b_literally(blend_case):
    _, a, b = blend_case
    for n in (0, 5, CHANNELS):
        assert np.array_equal(blend("eq9", blend_case, n), a + b)


def test_eq13_distance_to_b_is_difference_outside_top_components(blend_case):
    analysis, a, b = blend_case
    for n in range(CHANNELS + 1):
        distance = np.linalg.norm(blend("eq13", blend_case, n) - b)
        expected = np.linalg.norm((a - b) @ analysis.projector_rest(n))
        assert distance == pytest.approx(expected, abs=1e-9)


def test_eq13_distance_to_b_never_grows_with_n(blend_case):
    _, _, b = blend_case
    distances = [np.linalg.norm(blend("eq13", blend_case, n) - b) for n in range(CHANNELS + 1)]
    assert distances[0] > distances[-1]
    assert np.all(np.diff(distances) <= 1e-9)


def test_eq11_distance_to_a_is_difference_outside_top_components(blend_case):
    analysis, a, b = blend_case
    for n in range(CHANNELS + 1):
        distance = np.linalg.norm(blend("eq11", blend_case, n) - a)
        expected = np.linalg.norm((b - a) @ analysis.projector_rest(n))
        assert distance == pytest.approx(expected, abs=1e-9)


def test_eq11_distance_to_a_never_grows_with_n(blend_case):
    _, a, _ = blend_case
    distances = [np.linalg.norm(blend("eq11", blend_case, n) - a) for n in range(CHANNELS + 1)]
    assert distances[0] > distances[-1]
    assert np.all(np.diff(distances) <= 1e-9)


@pytest.mark.parametrize("n", [0, 4, CHANNELS])
def test_each_preset_is_the_sum_of_its_terms(blend_case, n):
    analysis, a, b = blend_case
    expected = {
        "eq10": a + analysis.rest_centered(b, n),  # eq. (10)
        "eq11": analysis.top(a, n) + analysis.rest_centered(b, n),  # eq. (11)
        "eq12": analysis.rest_centered(a, n) + b,  # eq. (12)
        "eq13": analysis.rest_centered(a, n) + analysis.top(b, n),  # eq. (13)
    }
    for preset, value in expected.items():
        assert np.allclose(blend(preset, blend_case, n), value, rtol=0, atol=1e-9), preset


def test_custom_recipe_is_its_weighted_sum_of_terms(blend_case):
    analysis, a, b = blend_case
    n = 3
    result = blend("0.5*A.top - 2*B.rest + 3*mean + A.rest - 0.25*(A - B.top)", blend_case, n)
    expected = (
        0.5 * analysis.top(a, n)
        - 2 * analysis.rest(b, n)
        + 3 * analysis.mean
        + analysis.rest(a, n)
        - 0.25 * (a - analysis.top(b, n))
    )
    assert np.allclose(result, expected, rtol=0, atol=1e-9)


def test_mean_term_is_the_mean_pose_on_every_frame(blend_case):
    analysis, a, _ = blend_case
    assert np.array_equal(blend("mean", blend_case, 2), np.tile(analysis.mean, (len(a), 1)))


def test_eq9_computes_no_projection(blend_case, monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("a projection was computed")

    for method in ("top", "rest", "top_centered", "rest_centered"):
        monkeypatch.setattr(Analysis, method, refuse)
    blend("eq9", blend_case, 4)


def test_eq10_projects_only_clip_b(blend_case, monkeypatch):
    _, _, b = blend_case
    projected = []

    def spy(original):
        def recording(self, motion, n):
            projected.append(motion)
            return original(self, motion, n)

        return recording

    for method in ("top", "rest", "top_centered", "rest_centered"):
        monkeypatch.setattr(Analysis, method, spy(getattr(Analysis, method)))
    blend("eq10", blend_case, 4)
    assert projected
    assert all(motion is b or np.array_equal(motion, b) for motion in projected)


def test_evaluation_rejects_clips_of_different_frame_counts(blend_case):
    analysis, a, b = blend_case
    with pytest.raises(PcaBlendError, match="same frame count: A has 75 frames, B has 74"):
        evaluate_recipe(parse_recipe("eq11"), analysis, a, b[:-1], 3)


def test_evaluation_rejects_clips_with_other_channel_count(blend_case):
    analysis, a, b = blend_case
    with pytest.raises(PcaBlendError, match=r"clip B must have shape \(frame_count, 12\)"):
        evaluate_recipe(parse_recipe("eq11"), analysis, a, b[:, :-1], 3)


def test_evaluation_rejects_n_above_k(blend_case):
    analysis, a, b = blend_case
    message = f"n must be between 0 and K={CHANNELS}, got {CHANNELS + 1}"
    with pytest.raises(PcaBlendError, match=message):
        evaluate_recipe(parse_recipe("eq9"), analysis, a, b, CHANNELS + 1)


# --- bounds: length, nesting and the size of a message ------------------------------------

LONGEST_MESSAGE = 300  # what the batch command and the panel show in full


def _in_limits(message: str) -> None:
    assert len(message) <= LONGEST_MESSAGE, (len(message), message)
    assert "Traceback" not in message and "RecursionError" not in message


@pytest.mark.parametrize("text", [
    "(" * 400 + "A" + ")" * 400,
    "-" * 999 + "A",
    "+-" * 300 + "A",
    "(-" * 60 + "A" + ")" * 60,
], ids=["400 parentheses", "999 minus signs", "600 signs", "120 levels, mixed"])
def test_nesting_past_100_levels_is_refused_at_the_101st(text):
    message = error_message(text)
    _in_limits(message)
    first = message.split("\n")[0]
    assert re.fullmatch(r"recipe of [\d,]+ characters: nested more than 100 levels deep "
                        r"\(each '\(' and each sign opens one\) at column 101", first), first


def test_100_levels_of_parentheses_and_signs_parse():
    assert parse_recipe("(" * 100 + "A" + ")" * 100).coefficients == {"A": 1.0}
    assert parse_recipe("-" * 100 + "A").coefficients == {"A": 1.0}
    assert parse_recipe("(-" * 50 + "B.top" + ")" * 50).coefficients == {"B.top": 1.0}


def test_the_deepest_recipe_needs_little_of_the_stack():
    """100 levels take about 300 frames: the parser never comes near Python's recursion limit."""
    import sys

    depth = len(__import__("inspect").stack())
    previous = sys.getrecursionlimit()
    sys.setrecursionlimit(depth + 400)
    try:
        assert parse_recipe("(" * 100 + "A" + ")" * 100).coefficients == {"A": 1.0}
        with pytest.raises(PcaBlendError, match="nested more than 100 levels"):
            parse_recipe("(" * 4000 + "A" + ")" * 4000)
    finally:
        sys.setrecursionlimit(previous)


def test_a_recipe_of_10000_characters_parses_and_one_more_is_refused():
    longest = "A" + " + A" * 2499 + " " * 3  # 10,000 characters
    assert len(longest) == recipes.MAX_RECIPE_CHARACTERS
    assert parse_recipe(longest).coefficients == {"A": 2500.0}
    message = error_message(longest + " ")
    _in_limits(message)
    assert message == ("recipe of 10,001 characters ('A + A + A + A + A + A + A + A + A + A + '…) is too long: "
                       "pca_blend reads recipes of at most 10,000 characters")


@pytest.mark.parametrize("text, column", [
    ("A + " * 2000 + "C" + " + A" * 400, 8001),
    ("A +" + " A +" * 2000, 8003),
    ("(" * 30 + "A" * 9000, 31),
    ("A + B" + " " * 9000 + "2", 9006),
    ("x" * 9999, 1),
], ids=["unknown name in the middle", "trailing sign", "a long name", "far apart", "one long name"])
def test_errors_in_long_recipes_show_a_window_around_the_column(text, column):
    message = error_message(text)
    _in_limits(message)
    first, shown, caret = message.split("\n")
    assert first.startswith(f"recipe of {len(text):,} characters: ") and first.endswith(f"at column {column}")
    # The caret stands under the offending character of the window, the cut ends marked.
    window = shown[2:]
    at = caret.index("^") - 2
    start = max(0, column - 1 - recipes.CONTEXT_CHARACTERS)
    assert window[at] == text[column - 1]
    assert window.startswith("…") == (start > 0)
    assert window.endswith("…") == (column + recipes.CONTEXT_CHARACTERS < len(text))
    assert window.strip("…") == text[start:column + recipes.CONTEXT_CHARACTERS]


def test_long_tokens_are_cut_in_messages():
    message = error_message("A + " + "y" * 5000)
    _in_limits(message)
    assert "unknown name 'yyyyyyyyyyyyyyyyyyyyyyyyyyyyyyyyyyyyyyyy'… (5,000 characters)" in message


def test_a_long_recipe_that_cancels_is_named_by_its_start():
    message = error_message("A - A + " * 1000 + "B - B")
    _in_limits(message)
    assert message == ("recipe of 8,005 characters ('A - A + A - A + A - A + A - A + A - A + '…): the terms cancel out, "
                       "nothing is left to blend")
