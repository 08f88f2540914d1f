"""The smooth upper envelope the foot lock lowers the root by: never below the need, zero far
from it, gentle."""

import numpy as np
import pytest

from pca_blend.core.cleanup.envelope import hann_weights, running_maximum, upper_envelope
from pca_blend.core.errors import PcaBlendError


def bursts(seed: int, frames: int = 400) -> np.ndarray:
    """Non-negative values in a few bursts of random length and height, zero elsewhere."""
    rng = np.random.default_rng(seed)
    values = np.zeros(frames)
    for _ in range(5):
        start = int(rng.integers(0, frames - 20))
        values[start:start + int(rng.integers(1, 20))] = rng.uniform(0.0, 5.0, 1) * rng.uniform(0.5, 1.0)
    values[rng.integers(0, frames, 3)] = rng.uniform(0.0, 5.0, 3)  # single-frame spikes too
    return values


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("half_width", [1, 4, 15])
def test_the_envelope_is_never_below_the_values_nor_above_their_maximum(seed, half_width):
    values = bursts(seed)
    envelope = upper_envelope(values, half_width)
    assert np.all(envelope >= values)
    assert envelope.max() <= values.max() * (1.0 + 1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_the_envelope_is_zero_more_than_two_half_widths_from_any_value(seed):
    values = bursts(seed)
    half_width = 6
    envelope = upper_envelope(values, half_width)
    reach = np.convolve(values > 0.0, np.ones(4 * half_width + 1), mode="same") > 0.5
    assert np.array_equal(envelope[~reach], np.zeros(np.count_nonzero(~reach)))
    assert envelope[reach].min() >= 0.0 and np.count_nonzero(envelope[reach] > 0.0) > np.count_nonzero(values)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("half_width", [3, 10])
def test_the_second_difference_is_bounded_by_the_weights_slope_times_the_running_maximums_steps(seed, half_width):
    values = bursts(seed)
    peaks = running_maximum(values, half_width)
    envelope = upper_envelope(values, half_width)
    steps = np.abs(np.diff(peaks))
    # Steps of the running maximum within w + 1 frames of each frame.
    nearby = np.convolve(steps, np.ones(2 * half_width + 3), mode="same")[:-1]
    bound = np.pi / (2.0 * (half_width + 1) ** 2) * nearby
    assert np.all(np.abs(np.diff(envelope, 2)) <= bound + 1e-12)


def test_a_wider_window_gives_a_gentler_envelope():
    values = bursts(0)
    second = [np.abs(np.diff(upper_envelope(values, w), 2)).max() for w in (2, 5, 12)]
    assert second[0] > second[1] > second[2]


def test_the_running_maximum_is_the_maximum_over_the_window():
    values = bursts(3)
    for i in (0, 5, 200, 399):
        assert running_maximum(values, 5)[i] == values[max(i - 5, 0):i + 6].max()


def test_the_weights_are_positive_and_sum_to_one():
    for half_width in (0, 1, 7):
        weights = hann_weights(half_width)
        assert weights.shape == (2 * half_width + 1,) and np.all(weights > 0.0)
        assert abs(weights.sum() - 1.0) < 1e-15


def test_a_zero_window_gives_the_values_back_and_a_negative_one_is_refused():
    values = bursts(1)
    assert np.array_equal(upper_envelope(values, 0), values)
    with pytest.raises(PcaBlendError, match="half width"):
        upper_envelope(values, -1)
