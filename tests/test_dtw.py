"""Dynamic time warping: pose features, the slope-bounded path, and times across frame rates."""

import numpy as np
import pytest

from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.align.dtw import MAX_PATH_CELLS, dtw_path, pose_features, warp_times
from pca_blend.core.errors import PcaBlendError


def smooth_motion(times: np.ndarray, channel_count: int = 10, seed: int = 1) -> np.ndarray:
    """(len(times), channel_count) angles in radians: a few random sinusoids per channel."""
    rng = np.random.default_rng(seed)
    freqs = rng.uniform(0.3, 2.0, size=(3, channel_count))
    phases = rng.uniform(0.0, 2.0 * np.pi, size=(3, channel_count))
    amplitudes = rng.uniform(0.2, 1.0, size=(3, channel_count))
    return sum(
        amplitudes[q] * np.sin(2.0 * np.pi * freqs[q] * times[:, None] + phases[q]) for q in range(3)
    )


def distortion(times: np.ndarray, duration: float, amplitude: float) -> np.ndarray:
    """A smooth monotone time distortion u -> u + a sin(2 pi u / T), fixing 0 and T."""
    return times + amplitude * np.sin(2.0 * np.pi * times / duration)


def warped_pair(fps_reference: float, fps_other: float, duration: float = 4.0, amplitude: float = 0.25):
    """Reference motion f(t) and other motion f(w(u)); reference time t matches u = w^-1(t)."""
    reference_times = np.arange(int(round(duration * fps_reference)) + 1) / fps_reference
    other_times = np.arange(int(round(duration * fps_other)) + 1) / fps_other
    reference = smooth_motion(reference_times)
    other = smooth_motion(distortion(other_times, duration, amplitude))
    fine = np.linspace(0.0, duration, 20001)
    expected = np.interp(reference_times, distortion(fine, duration, amplitude), fine)
    return reference_times, reference, other_times, other, expected


def brute_force_corners(reference: np.ndarray, other: np.ndarray, slope: int) -> np.ndarray:
    """Corners of the cheapest path, by trying every path of steps (1, k) and (k, 1), k <= s.

    A step (a, b) costs 2 d at its first cell and d at each further cell (Sakoe-Chiba
    symmetric weighting); the start cell costs d(0, 0).
    """
    d = np.linalg.norm(reference[:, None, :] - other[None, :, :], axis=2)
    n, m = d.shape
    best = (np.inf, None)

    def walk(i: int, j: int, cost: float, corners: list) -> None:
        nonlocal best
        if (i, j) == (n - 1, m - 1):
            if cost < best[0]:
                best = (cost, list(corners))
            return
        for k in range(1, slope + 1):
            if i + 1 < n and j + k < m:  # (1, k): reference frame i + 1 meets j+1 .. j+k
                step = 2 * d[i + 1, j + 1] + d[i + 1, j + 2 : j + k + 1].sum()
                walk(i + 1, j + k, cost + step, corners + [(i + 1, j + k)])
            if k > 1 and i + k < n and j + 1 < m:  # (k, 1): i+1 .. i+k meet other frame j + 1
                step = 2 * d[i + 1, j + 1] + d[i + 2 : i + k + 1, j + 1].sum()
                walk(i + k, j + 1, cost + step, corners + [(i + k, j + 1)])

    walk(0, 0, d[0, 0], [(0, 0)])
    return np.array(best[1], dtype=float)


# --- pose features ---------------------------------------------------------------------


def test_pose_features_are_cosines_then_sines_of_every_channel():
    rotations = np.random.default_rng(0).uniform(-np.pi, np.pi, size=(7, 4))
    features = pose_features(rotations)
    assert features.shape == (7, 8)
    assert np.array_equal(features[:, :4], np.cos(rotations))
    assert np.array_equal(features[:, 4:], np.sin(rotations))


def test_pose_features_ignore_whole_turns():
    rotations = np.random.default_rng(1).uniform(-np.pi, np.pi, size=(9, 3))
    turned = rotations + 2.0 * np.pi * np.array([1.0, -2.0, 0.0])
    assert np.abs(pose_features(turned) - pose_features(rotations)).max() < 1e-12


def test_velocity_features_are_per_second_at_any_frame_rate():
    rate = 0.7  # turns a second
    values = {}
    for fps in (120, 60):
        times = np.arange(2 * fps + 1) / fps
        rotations = np.column_stack([np.sin(2 * np.pi * rate * times), 0.5 * times])
        features = pose_features(rotations, frame_time=1.0 / fps, velocity_weight=1.0)
        assert features.shape == (times.size, 8)
        values[fps] = features[fps, 4:]  # the velocity part at t = 1 s
    angle = np.sin(2 * np.pi * rate)
    angle_speed = 2 * np.pi * rate * np.cos(2 * np.pi * rate)
    expected = [
        -np.sin(angle) * angle_speed,
        -np.sin(0.5) * 0.5,
        np.cos(angle) * angle_speed,
        np.cos(0.5) * 0.5,
    ]
    assert np.abs(values[120] - expected).max() < 2e-3
    assert np.abs(values[60] - expected).max() < 8e-3


def test_velocity_features_need_a_frame_time():
    with pytest.raises(PcaBlendError, match="frame time"):
        pose_features(np.zeros((5, 2)), velocity_weight=0.5)


# --- dtw_path ----------------------------------------------------------------------------


def test_identical_sequences_give_the_identity_path():
    features = pose_features(smooth_motion(np.linspace(0.0, 3.0, 240)))
    positions = dtw_path(features, features)
    assert np.abs(positions - np.arange(240)).max() < 1e-9


def test_path_recovers_a_known_time_warp_within_a_frame():
    fps = 60
    _, reference, _, other, expected = warped_pair(fps, fps)
    positions = dtw_path(pose_features(reference), pose_features(other))
    assert np.abs(positions - expected * fps).max() < 1.0


@pytest.mark.parametrize("slope, shape", [(2, (7, 9)), (2, (9, 6)), (3, (6, 11)), (3, (10, 7))])
def test_path_is_the_cheapest_slope_bounded_path(slope, shape):
    rng = np.random.default_rng(slope * 100 + shape[0])
    reference, other = rng.normal(size=(shape[0], 3)), rng.normal(size=(shape[1], 3))
    corners = brute_force_corners(reference, other, slope)
    expected = np.interp(np.arange(shape[0]), corners[:, 0], corners[:, 1])
    positions = dtw_path(reference, other, max_slope=slope, smoothing=0)
    assert np.abs(positions - expected).max() < 1e-12


@pytest.mark.parametrize("max_slope", [2.0, 3.0, 2.5])
def test_path_steps_stay_within_the_slope_bound_on_adversarial_inputs(max_slope):
    rng = np.random.default_rng(4)
    reference = rng.normal(size=(400, 6))
    # `other` freezes on one pose for a long stretch, then skips ahead: a free DTW would map
    # many reference frames onto the frozen one and then jump.
    other = np.concatenate([reference[:100], np.repeat(reference[100:101], 150, axis=0), reference[300:]])
    bound = int(max_slope)
    for pair in ((reference, other), (reference, rng.normal(size=(300, 6)))):
        steps = np.diff(dtw_path(*pair, max_slope=max_slope))
        assert steps.min() >= 1.0 / bound - 1e-9
        assert steps.max() <= bound + 1e-9


def test_path_rises_strictly_from_the_first_to_the_last_frame():
    rng = np.random.default_rng(5)
    positions = dtw_path(rng.normal(size=(150, 4)), rng.normal(size=(210, 4)))
    assert positions[0] == 0.0
    assert positions[-1] == 209.0
    assert np.all(np.diff(positions) > 0.0)


def test_lengths_at_the_slope_bound_leave_only_the_steepest_path():
    rng = np.random.default_rng(6)
    positions = dtw_path(rng.normal(size=(201, 3)), rng.normal(size=(101, 3)), max_slope=2)
    assert np.abs(positions - np.arange(201) / 2.0).max() < 1e-9


def test_lengths_beyond_the_slope_bound_are_an_error_naming_both_frame_counts():
    rng = np.random.default_rng(7)
    with pytest.raises(PcaBlendError, match=r"20 frames onto 50 reference frames .* at most 2"):
        dtw_path(rng.normal(size=(50, 3)), rng.normal(size=(20, 3)))


def test_one_frame_against_many_is_an_error():
    with pytest.raises(PcaBlendError, match="1 frames onto 10 reference frames"):
        dtw_path(np.zeros((10, 2)), np.zeros((1, 2)))


def test_window_keeps_the_path_inside_the_band():
    fps = 60
    _, reference, _, other, _ = warped_pair(fps, fps, amplitude=0.5)
    reference, other = pose_features(reference), pose_features(other)
    n, m = len(reference), len(other)

    def offsets(positions):
        return np.abs(positions / (m - 1) - np.arange(n) / (n - 1))

    assert offsets(dtw_path(reference, other)).max() > 0.1  # the free path leaves the band
    assert offsets(dtw_path(reference, other, window=0.05)).max() <= 0.05 + 1e-9


def test_window_too_narrow_for_any_path_is_an_error():
    rng = np.random.default_rng(8)
    with pytest.raises(PcaBlendError, match="widen the window"):
        dtw_path(rng.normal(size=(50, 2)), rng.normal(size=(70, 2)), window=1e-6)


def test_adding_a_whole_turn_to_a_channel_of_other_changes_nothing():
    fps = 60
    _, reference, _, other, _ = warped_pair(fps, fps)
    turned = other.copy()
    turned[:, 3] += 2.0 * np.pi
    turned[:, 5] -= 4.0 * np.pi
    plain = dtw_path(pose_features(reference), pose_features(other))
    assert np.abs(dtw_path(pose_features(reference), pose_features(turned)) - plain).max() < 1e-9


def test_slope_bound_below_one_is_an_error():
    with pytest.raises(PcaBlendError, match="slope bound"):
        dtw_path(np.zeros((5, 2)), np.zeros((5, 2)), max_slope=0.5)


def test_features_of_different_widths_are_an_error():
    with pytest.raises(PcaBlendError, match="4 and 6 features"):
        dtw_path(np.zeros((5, 4)), np.zeros((5, 6)))


def test_search_beyond_the_memory_limit_is_refused_before_allocating():
    frames = 30_000  # the slope region of 30,000 x 30,000 holds about 3e8 cells
    assert frames * frames / 3 > MAX_PATH_CELLS
    features = np.zeros((frames, 1))
    with pytest.raises(PcaBlendError, match="smaller window"):
        dtw_path(features, features)


def test_path_recovers_a_known_time_warp_over_2000_frames_within_a_frame():
    # The size of a long capture: the whole slope-bounded search, not just a toy.
    fps, frame_count = 120, 2000
    _, reference, _, other, expected = warped_pair(fps, fps, duration=(frame_count - 1) / fps, amplitude=0.5)
    assert reference.shape[0] == other.shape[0] == frame_count
    positions = dtw_path(pose_features(reference), pose_features(other))
    assert positions.shape == (frame_count,)
    assert np.abs(positions - expected * fps).max() < 1.0


# --- warp_times ----------------------------------------------------------------------------


def test_warp_times_of_a_clip_onto_itself_is_the_identity():
    times = np.arange(361) / 120.0
    features = pose_features(smooth_motion(times))
    assert np.abs(warp_times(times, features, times, features) - times).max() < 1e-9


def test_warp_times_match_the_same_motion_at_120_and_60_fps_within_one_frame():
    reference_times, reference, other_times, other, expected = warped_pair(120, 60)
    warped = warp_times(reference_times, pose_features(reference), other_times, pose_features(other))
    assert warped.shape == reference_times.shape
    assert np.abs(warped - expected).max() < 1.0 / 120


def test_warp_times_of_unwarped_motion_at_two_rates_is_the_identity_in_seconds():
    reference_times = np.arange(241) / 60.0
    other_times = np.arange(481) / 120.0
    warped = warp_times(
        reference_times,
        pose_features(smooth_motion(reference_times)),
        other_times,
        pose_features(smooth_motion(other_times)),
    )
    assert np.abs(warped - reference_times).max() < 0.5 / 120


def test_warp_times_keep_the_first_and_last_times_and_the_slope_bound_in_seconds():
    rng = np.random.default_rng(10)
    reference_times = 0.25 + np.arange(300) / 120.0
    other_times = 1.0 + np.arange(130) / 50.0
    warped = warp_times(
        reference_times, rng.normal(size=(300, 5)), other_times, rng.normal(size=(130, 5))
    )
    assert warped[0] == other_times[0]
    assert warped[-1] == other_times[-1]
    slopes = np.diff(warped) / np.diff(reference_times)
    assert slopes.min() >= 0.5 - 1e-9
    assert slopes.max() <= 2.0 + 1e-9


def test_warp_times_beyond_the_slope_bound_are_an_error_naming_both_frame_counts():
    rng = np.random.default_rng(11)
    reference_times, other_times = np.arange(121) / 120.0, np.arange(31) / 10.0
    message = r"31 frames \(3.000 s\) onto 121 reference frames \(1.000 s\)"
    with pytest.raises(PcaBlendError, match=message):
        warp_times(reference_times, rng.normal(size=(121, 2)), other_times, rng.normal(size=(31, 2)))


def test_warp_times_need_one_time_per_frame():
    with pytest.raises(PcaBlendError, match="10 frames of features"):
        warp_times(np.arange(9) / 60.0, np.zeros((10, 2)), np.arange(10) / 60.0, np.zeros((10, 2)))


# --- real clips --------------------------------------------------------------------------


@pytest.mark.mocap
@pytest.mark.parametrize(
    "base, other",
    [
        ("142_05_EDIT_LOOP.bvh", "142_08_EDIT_LOOP.bvh"),
        ("131_01.bvh", "131_02.bvh"),
        ("131_02.bvh", "131_01.bvh"),
    ],
)
def test_real_pairs_warp_monotonically_and_match_poses_better_than_uniform_stretch(mocap, base, other):
    clip_a, clip_b = read_bvh(mocap / base), read_bvh(mocap / other)
    times_a = np.arange(clip_a.frame_count) * clip_a.frame_time
    times_b = np.arange(clip_b.frame_count) * clip_b.frame_time
    features_a, features_b = pose_features(clip_a.rotations), pose_features(clip_b.rotations)
    warped = warp_times(times_a, features_a, times_b, features_b)
    slopes = np.diff(warped) / np.diff(times_a)
    assert warped[0] == 0.0 and warped[-1] == times_b[-1]
    assert slopes.min() >= 0.5 - 1e-9 and slopes.max() <= 2.0 + 1e-9

    def mean_distance(matched_times):
        matched = np.column_stack([np.interp(matched_times, times_b, column) for column in features_b.T])
        return np.linalg.norm(features_a - matched, axis=1).mean()

    assert mean_distance(warped) < mean_distance(times_a * times_b[-1] / times_a[-1])


# --- the band --------------------------------------------------------------------------------


def features_warped_by(frames: int, deviation: float, seed: int = 3):
    """Smooth features and the same features warped by up to ``deviation`` frames (ends kept)."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames, dtype=float)
    mixing = rng.normal(size=(3, 6))
    curve = lambda x: np.stack([np.sin(x / 9.0), np.cos(x / 13.0), np.sin(x / 5.0 + 1.0)], axis=1) @ mixing
    warp = t + deviation * np.sin(np.pi * t / (frames - 1))
    return curve(t), curve(warp)


def test_a_banded_warp_equals_the_full_one_where_the_best_path_lies_in_the_band():
    reference, other = features_warped_by(400, 12.0)
    full = dtw_path(reference, other, smoothing=0)
    assert np.abs(full - np.arange(400)).max() > 8.0  # the path leaves the diagonal
    banded = dtw_path(reference, other, band=30.0, smoothing=0)
    np.testing.assert_array_equal(banded, full)


def test_a_banded_path_stays_in_its_band():
    reference, other = features_warped_by(400, 40.0)
    diagonal = np.arange(400, dtype=float)
    assert np.abs(dtw_path(reference, other, smoothing=0) - diagonal).max() > 25.0
    for band in (3.0, 10.0):
        positions = dtw_path(reference, other, band=band, smoothing=0)
        assert np.abs(positions - diagonal).max() <= band + 1e-9
        assert np.all(np.diff(positions) > 0) and positions[-1] == 399


def test_the_cells_a_band_searches_grow_linearly_with_the_frames():
    from pca_blend.core.align.dtw import _allowed_columns

    def cells(frames: int, band: float | None) -> int:
        low, high = _allowed_columns(frames, int(frames * 1.3), 2, None, band)
        return int(np.maximum(high - low + 1, 0).sum())

    assert cells(20_000, 60.0) == pytest.approx(2 * cells(10_000, 60.0), rel=0.01)
    assert cells(40_000, 60.0) == pytest.approx(4 * cells(10_000, 60.0), rel=0.01)
    assert cells(10_000, 60.0) <= 10_000 * 121
    assert cells(20_000, None) == pytest.approx(4 * cells(10_000, None), rel=0.01)  # without: the square


def test_warp_times_keeps_its_band_in_seconds():
    rate = 60.0
    reference, other = features_warped_by(600, 90.0)  # up to 1.5 s off at 60 Hz
    times = np.arange(600) / rate
    assert np.abs(warp_times(times, reference, times, other, band=None) - times).max() > 1.0
    for band in (0.25, 0.5):
        assert np.abs(warp_times(times, reference, times, other, band=band) - times).max() <= band + 1e-9


@pytest.mark.parametrize("band", [0.0, -1.0, float("nan"), float("inf"), True])
def test_a_band_must_be_a_positive_number(band):
    with pytest.raises(PcaBlendError, match="DTW band must be a positive number"):
        warp_times(np.arange(10) / 60.0, np.zeros((10, 2)), np.arange(10) / 60.0, np.zeros((10, 2)), band=band)
