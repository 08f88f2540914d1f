"""Joint-range limits: channels held within the range the inputs span (issue 4, "Joint limits")."""

import math
from pathlib import Path

import numpy as np
import pytest

from pca_blend.core.method.blend import analyze_pair, prepare_pair
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.errors import PcaBlendError
from pca_blend.core.cleanup.limits import clamp_to_inputs, input_ranges
from pca_blend.core.method.recipes import evaluate_recipe, parse_recipe

A = np.array([[0.0, 1.0], [0.2, 1.5], [-0.1, 1.2]])
B = np.array([[0.3, 0.9], [0.1, 1.1]])


def test_input_ranges_are_min_and_max_over_both_inputs():
    low, high = input_ranges(A, B)
    np.testing.assert_array_equal(low, [-0.1, 0.9])
    np.testing.assert_array_equal(high, [0.3, 1.5])


def test_input_ranges_refuse_inputs_with_different_channel_counts():
    with pytest.raises(PcaBlendError, match="2 and 3 channels"):
        input_ranges(A, np.zeros((4, 3)))


def test_clamp_moves_and_counts_only_values_outside_the_range():
    values = np.array([[-0.5, 1.0], [0.0, 2.0], [0.4, 0.0], [0.3, 1.5]])
    result = clamp_to_inputs(values, A, B, 0.0)
    np.testing.assert_array_equal(result.values, [[-0.1, 1.0], [0.0, 1.5], [0.3, 0.9], [0.3, 1.5]])
    np.testing.assert_array_equal(result.per_channel, [2, 2])
    assert result.held == 4


def test_a_value_on_a_bound_is_not_counted():
    values = np.array([[-0.1, 0.9], [0.3, 1.5]])
    result = clamp_to_inputs(values, A, B, 0.0)
    assert result.held == 0
    np.testing.assert_array_equal(result.values, values)


def test_the_widening_is_in_degrees():
    one_degree = math.pi / 180.0
    values = np.array([[0.3 + 0.5 * one_degree, 1.5 + 1.5 * one_degree]])
    result = clamp_to_inputs(values, A, B, 1.0)
    np.testing.assert_array_equal(result.per_channel, [0, 1])
    assert result.values[0, 0] == values[0, 0]
    assert result.values[0, 1] == pytest.approx(1.5 + one_degree, abs=1e-15)


@pytest.mark.parametrize("widen", [-1.0, -1e-9, float("nan"), float("inf")])
def test_a_widening_below_0_degrees_or_not_finite_is_refused(widen):
    with pytest.raises(PcaBlendError, match="0 degrees or more"):
        clamp_to_inputs(A, A, B, widen)


def test_clamping_a_different_channel_count_is_refused():
    with pytest.raises(PcaBlendError, match="3 channels to the ranges of inputs with 2"):
        clamp_to_inputs(np.zeros((5, 3)), A, B, 0.0)


def test_the_inputs_themselves_are_never_held():
    rng = np.random.default_rng(4)
    a, b = rng.normal(size=(50, 6)), rng.normal(size=(30, 6))
    for values in (a, b):
        result = clamp_to_inputs(values, a, b, 0.0)
        assert result.held == 0
        np.testing.assert_array_equal(result.values, values)


@pytest.fixture(scope="module")
def sample_eq9():
    """eq9 of the two sample walks on the base's frames, with the inputs it was made from."""
    root = Path(__file__).resolve().parent.parent / "sample_bvh"
    pair = prepare_pair(read_bvh(root / "walk_a.bvh"), read_bvh(root / "walk_b.bvh"), space="euler")
    analysis = analyze_pair(pair)
    a, b = pair.a_on_base, pair.b_on_base
    # eq9 is A + B: it uses no components, so n does not matter.
    return evaluate_recipe(parse_recipe("eq9"), analysis, a, b, 0), a, b


def count_outside(values, a, b, widen_deg):
    """The count, written out: per channel its range over both inputs' frames, then each value."""
    widen = widen_deg * math.pi / 180.0
    count = 0
    for channel in range(values.shape[1]):
        inputs = [float(v) for v in a[:, channel]] + [float(v) for v in b[:, channel]]
        low, high = min(inputs) - widen, max(inputs) + widen
        for frame in range(values.shape[0]):
            if not low <= float(values[frame, channel]) <= high:
                count += 1
    return count


@pytest.mark.parametrize("widen", [0.0, 2.0, 10.0])
def test_held_count_on_the_samples_matches_an_independent_count_of_eq9_outside(sample_eq9, widen):
    eq9, a, b = sample_eq9
    expected = count_outside(eq9, a, b, widen)
    assert expected > 0  # eq9 exaggerates: some values do leave the inputs' range
    assert clamp_to_inputs(eq9, a, b, widen).held == expected


@pytest.mark.parametrize("widen", [0.0, 2.0, 10.0])
def test_eq9_values_inside_the_range_are_untouched_and_the_rest_lie_on_a_bound(sample_eq9, widen):
    eq9, a, b = sample_eq9
    result = clamp_to_inputs(eq9, a, b, widen)
    low, high = input_ranges(a, b)
    low, high = low - math.radians(widen), high + math.radians(widen)
    inside = (eq9 >= low) & (eq9 <= high)
    assert inside.any() and not inside.all()
    np.testing.assert_array_equal(result.values[inside], eq9[inside])
    moved = result.values[~inside]
    bounds = np.where(eq9 < low, low, high)[~inside]
    np.testing.assert_array_equal(moved, bounds)
    assert np.count_nonzero(result.values != eq9) == result.held


def test_a_block_basis_turns_every_piece_of_a_long_clip_as_the_dense_matrix_does():
    """Long clips are turned a piece of rows at a time (below OpenBLAS' threading size): every
    row comes out as ``values @ B`` would give it, the last piece's as the first's."""
    from pca_blend.core.cleanup.limits import TURNED_ROWS, BlockBasis
    from pca_blend.core.rotations.so3 import exp

    rng = np.random.default_rng(8)
    axes = exp(rng.normal(size=(5, 3)))
    blocks = tuple((np.arange(3 * g, 3 * g + 3), axes[g]) for g in range(5))
    basis = BlockBasis(blocks)
    values = rng.normal(size=(2 * TURNED_ROWS + 17, 16))  # three pieces; column 15 in no block
    dense = basis.dense(16)
    np.testing.assert_allclose(basis.coordinates(values), values @ dense, rtol=0, atol=1e-14)
    np.testing.assert_allclose(basis.values(basis.coordinates(values)), values, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(basis.coordinates(values)[:, 15], values[:, 15])
