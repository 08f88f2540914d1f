"""The zero-phase Butterworth low-pass and mean jerk (issue 4, "Less jitter")."""

import math
import os

import numpy as np
import pytest

from pca_blend.core.errors import PcaBlendError
from pca_blend.core.cleanup.filters import butterworth_sections, lowpass, mean_jerk


def times(frame_rate: float, seconds: float) -> np.ndarray:
    return np.arange(int(round(frame_rate * seconds))) / frame_rate


def expected_gain(frequency: float, cutoff: float, frame_rate: float, order: int) -> float:
    """|H|² of a prewarped bilinear Butterworth run forward and back."""
    ratio = math.tan(math.pi * frequency / frame_rate) / math.tan(math.pi * cutoff / frame_rate)
    return 1.0 / (1.0 + ratio ** (2 * order))


def sine_amplitude_and_phase(signal: np.ndarray, t: np.ndarray, frequency: float) -> tuple[float, float]:
    """Least-squares fit of A sin(2 pi f t + phase)."""
    basis = np.stack([np.sin(2 * np.pi * frequency * t), np.cos(2 * np.pi * frequency * t)], axis=1)
    (s, c), *_ = np.linalg.lstsq(basis, signal, rcond=None)
    return float(np.hypot(s, c)), float(np.arctan2(c, s))


def frequency_response(sections: np.ndarray, omega: np.ndarray) -> np.ndarray:
    z_inv = np.exp(-1j * omega)
    response = np.ones_like(z_inv)
    for b0, b1, b2, a0, a1, a2 in sections:
        response *= (b0 + b1 * z_inv + b2 * z_inv**2) / (a0 + a1 * z_inv + a2 * z_inv**2)
    return response


@pytest.mark.parametrize("order", [1, 2, 3, 4, 8])
def test_sections_have_the_butterworth_response(order):
    frame_rate, cutoff = 120.0, 6.0
    sections = butterworth_sections(cutoff, 1.0 / frame_rate, order)
    omega = np.linspace(0.0, 0.99 * np.pi, 400)
    ratio = np.tan(omega / 2) / math.tan(math.pi * cutoff / frame_rate)
    np.testing.assert_allclose(np.abs(frequency_response(sections, omega)) ** 2,
                               1.0 / (1.0 + ratio ** (2 * order)), rtol=0, atol=1e-9)


def test_sections_are_minus_3_db_at_the_cutoff():
    sections = butterworth_sections(5.0, 1.0 / 60.0, 2)
    gain = abs(frequency_response(sections, np.array([2 * np.pi * 5.0 / 60.0]))[0]) ** 2
    assert gain == pytest.approx(0.5, abs=1e-9)


@pytest.mark.parametrize("order", [1, 2, 4])
@pytest.mark.parametrize("frame_rate,cutoff", [(30.0, 3.0), (120.0, 6.0), (1000.0, 0.5)])
def test_a_constant_passes_unchanged(order, frame_rate, cutoff):
    values = np.tile([0.3, -2.0, 7.5], (200, 1))
    np.testing.assert_allclose(lowpass(values, 1.0 / frame_rate, cutoff, order=order), values, rtol=0, atol=1e-9)


@pytest.mark.parametrize("order", [1, 2, 4])
@pytest.mark.parametrize("frame_rate,cutoff", [(30.0, 3.0), (120.0, 6.0), (1000.0, 0.5)])
def test_a_straight_line_passes_unchanged(order, frame_rate, cutoff):
    t = times(frame_rate, 3.0)
    values = np.stack([0.5 + 2.0 * t, -1.0 - 0.7 * t], axis=1)
    np.testing.assert_allclose(lowpass(values, 1.0 / frame_rate, cutoff, order=order), values, rtol=0, atol=1e-9)


def test_a_sine_well_below_the_cutoff_keeps_its_gain():
    frame_rate, cutoff, frequency = 120.0, 6.0, 0.5
    t = times(frame_rate, 10.0)
    filtered = lowpass(np.sin(2 * np.pi * frequency * t)[:, None], 1.0 / frame_rate, cutoff)[:, 0]
    amplitude, _ = sine_amplitude_and_phase(filtered, t, frequency)
    assert amplitude == pytest.approx(1.0, rel=0.01)


def test_a_sine_well_below_the_cutoff_is_not_shifted_in_time():
    frame_rate, cutoff, frequency = 120.0, 6.0, 0.5
    t = times(frame_rate, 10.0)
    signal = np.sin(2 * np.pi * frequency * t + 0.3)
    filtered = lowpass(signal[:, None], 1.0 / frame_rate, cutoff)[:, 0]
    _, phase = sine_amplitude_and_phase(filtered, t, frequency)
    assert phase == pytest.approx(0.3, abs=1e-4)  # a one-way filter would lag by ~0.12 rad

    def peaks(x):
        return np.flatnonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:])) + 1

    np.testing.assert_array_equal(peaks(filtered), peaks(signal))


@pytest.mark.parametrize("order", [1, 2, 3])
def test_a_sine_at_4x_the_cutoff_is_attenuated_by_the_butterworth_amount(order):
    frame_rate, cutoff = 120.0, 2.0
    frequency = 4.0 * cutoff
    t = times(frame_rate, 20.0)
    filtered = lowpass(np.sin(2 * np.pi * frequency * t)[:, None], 1.0 / frame_rate, cutoff, order=order)[:, 0]
    interior = slice(len(t) // 4, 3 * len(t) // 4)
    amplitude, _ = sine_amplitude_and_phase(filtered[interior], t[interior], frequency)
    expected = expected_gain(frequency, cutoff, frame_rate, order)
    assert expected < 0.07  # a strong cut: 1/(1 + 4^(2n)) without prewarping
    assert amplitude == pytest.approx(expected, rel=0.03)


def test_channels_are_filtered_independently():
    rng = np.random.default_rng(3)
    values = np.cumsum(rng.normal(size=(150, 3)), axis=0)
    together = lowpass(values, 1.0 / 60.0, 4.0)
    one_by_one = np.column_stack([lowpass(values[:, [c]], 1.0 / 60.0, 4.0)[:, 0] for c in range(3)])
    np.testing.assert_allclose(together, one_by_one, rtol=0, atol=1e-12)


def test_smoothing_lowers_the_jerk_of_noisy_motion():
    rng = np.random.default_rng(7)
    frame_rate = 120.0
    t = times(frame_rate, 5.0)
    motion = np.stack([np.sin(2 * np.pi * 1.0 * t), np.cos(2 * np.pi * 0.7 * t)], axis=1)
    noisy = motion + rng.normal(scale=0.01, size=motion.shape)
    before = mean_jerk(noisy, 1.0 / frame_rate)
    after = mean_jerk(lowpass(noisy, 1.0 / frame_rate, 6.0), 1.0 / frame_rate)
    assert after < 0.05 * before
    assert after > mean_jerk(motion, 1.0 / frame_rate) * 0.5  # the motion itself is kept


def test_the_same_motion_at_60_and_120_fps_gives_the_same_curve():
    def motion(t):
        return (np.sin(2 * np.pi * 1.0 * t + 0.4) + 0.3 * np.sin(2 * np.pi * 7.0 * t)
                + 0.2 * np.sin(2 * np.pi * 13.0 * t))[:, None]

    # Both over the same 4 s, end frames included: 241 and 481 frames.
    t60, t120 = np.arange(241) / 60.0, np.arange(481) / 120.0
    at_60 = lowpass(motion(t60), 1.0 / 60.0, 4.0)[:, 0]
    at_120 = lowpass(motion(t120), 1.0 / 120.0, 4.0)[:, 0]
    # The fast parts are cut (they differ by up to 0.5 before filtering), the curves agree.
    assert np.max(np.abs(at_60 - motion(t60)[:, 0])) > 0.3
    np.testing.assert_allclose(at_120[::2], at_60, rtol=0, atol=0.01)


@pytest.mark.parametrize("frame_count", [3, 4, 5, 8])
def test_short_clips_are_smoothed_and_still_pass_lines(frame_count):
    t = np.arange(frame_count) / 30.0
    line = np.stack([1.0 + 3.0 * t, -2.0 * t], axis=1)
    np.testing.assert_allclose(lowpass(line, 1.0 / 30.0, 2.0), line, rtol=0, atol=1e-9)
    bumpy = line + np.array([[0.0, 0.0]] + [[0.1 * (-1) ** i, 0.0] for i in range(frame_count - 2)] + [[0.0, 0.0]])
    smoothed = lowpass(bumpy, 1.0 / 30.0, 2.0)
    assert np.isfinite(smoothed).all()
    assert np.max(np.abs(smoothed - line)) < np.max(np.abs(bumpy - line))


@pytest.mark.parametrize("frame_count", [1, 2])
def test_clips_of_fewer_than_3_frames_come_out_unchanged(frame_count):
    values = np.arange(frame_count * 2, dtype=float).reshape(frame_count, 2) ** 2
    np.testing.assert_array_equal(lowpass(values, 1.0 / 30.0, 2.0), values)


@pytest.mark.parametrize("cutoff", [0.0, -1.0, float("nan")])
def test_a_cutoff_of_zero_or_less_is_refused(cutoff):
    with pytest.raises(PcaBlendError, match=r"cut-off .* Hz .*frame rate of 60 frames per second"):
        lowpass(np.zeros((50, 2)), 1.0 / 60.0, cutoff)


@pytest.mark.parametrize("cutoff", [30.0, 45.0])
def test_a_cutoff_at_or_above_nyquist_is_refused(cutoff):
    with pytest.raises(PcaBlendError, match=rf"cut-off {cutoff:g} Hz .*below 30 Hz.*60 frames per second"):
        lowpass(np.zeros((50, 2)), 1.0 / 60.0, cutoff)


@pytest.mark.parametrize("order", [0, 9, 2.0, True])
def test_a_filter_order_outside_1_to_8_is_refused(order):
    with pytest.raises(PcaBlendError, match="filter order"):
        lowpass(np.zeros((50, 2)), 1.0 / 60.0, 5.0, order=order)


def test_values_that_are_not_finite_are_refused():
    values = np.zeros((20, 2))
    values[5, 1] = np.nan
    with pytest.raises(PcaBlendError, match="not finite"):
        lowpass(values, 1.0 / 60.0, 5.0)


def test_mean_jerk_of_a_cubic_is_its_third_derivative():
    frame_time = 1.0 / 50.0
    t = np.arange(40) * frame_time
    values = np.stack([2.0 * t**3 - t, -0.5 * t**3 + 4.0 * t**2], axis=1)
    # d3/dt3: 12 and -3, so the mean magnitude is 7.5 (exact for cubics).
    assert mean_jerk(values, frame_time) == pytest.approx(7.5, rel=1e-9)


def test_mean_jerk_of_fewer_than_4_frames_is_zero():
    assert mean_jerk(np.array([[0.0], [1.0], [8.0]]), 0.1) == 0.0


def test_mean_jerk_scales_with_the_frame_rate():
    rng = np.random.default_rng(2)
    values = rng.normal(size=(30, 2))
    assert mean_jerk(values, 0.01) == pytest.approx(mean_jerk(values, 0.02) * 8.0, rel=1e-12)


def _scipy_signal():
    """scipy.signal, pinned in every test environment; outside CI its absence only skips."""
    if os.environ.get("CI") == "true":
        import scipy.signal  # CI must run this check: a missing scipy is a broken environment

        return scipy.signal
    return pytest.importorskip("scipy.signal")


def test_matches_scipy_filtfilt_with_odd_padding():
    signal = _scipy_signal()
    rng = np.random.default_rng(5)
    frame_rate, cutoff, order = 120.0, 4.0, 2
    values = np.cumsum(rng.normal(size=(400, 3)), axis=0)
    np.testing.assert_allclose(
        np.abs(frequency_response(butterworth_sections(cutoff, 1.0 / frame_rate, order), np.linspace(0, 3, 50))),
        np.abs(signal.sosfreqz(signal.butter(order, cutoff, fs=frame_rate, output="sos"), np.linspace(0, 3, 50))[1]),
        rtol=0, atol=1e-12)
    ours = lowpass(values, 1.0 / frame_rate, cutoff, order=order)
    theirs = signal.filtfilt(*signal.butter(order, cutoff, fs=frame_rate), values, axis=0, padtype="odd")
    # The edges differ by design (we take the chord off and pad longer); the middle agrees.
    np.testing.assert_allclose(ours[100:-100], theirs[100:-100], rtol=0, atol=1e-5)
