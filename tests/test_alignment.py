"""Time alignment: frames paired by gait cycle or time warp, in seconds, mapped back onto the base."""

import numpy as np
import pytest

from pca_blend.core.align.modes import ALIGN_MODES
from pca_blend.core.method.blend import BlendSettings, blend_clips, prepare_pair
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.motion.timing import resample

SAMPLE_A, SAMPLE_B = "sample_bvh/walk_a.bvh", "sample_bvh/walk_b.bvh"
STRIKES = np.array([0, 60, 120, 180])  # both samples: right heel strikes (sample_bvh/README.md)


@pytest.fixture(scope="module")
def walks():
    return read_bvh(SAMPLE_A), read_bvh(SAMPLE_B)


def at_rate(clip, factor):
    """The same motion sampled `factor` times as often (unwrapped channels resampled in time)."""
    count = (clip.frame_count - 1) * factor + 1
    from pca_blend.core.rotations.euler import unwrap

    motion = clip.motion.copy()
    rotations = clip.skeleton.rotation_columns()
    motion[:, rotations] = unwrap(motion[:, rotations])
    return clip.with_motion(resample(motion, count), frame_time=clip.frame_time / factor)


@pytest.mark.parametrize("mode", ALIGN_MODES)
def test_every_mode_keeps_the_base_clips_frames_frame_time_and_root_path(walks, mode):
    a, b = walks
    result = blend_clips(a, b, BlendSettings(align=mode, n_components=4, foot_lock=False)).clip
    assert (result.frame_count, result.frame_time) == (b.frame_count, b.frame_time)
    np.testing.assert_array_equal(result.motion[:, :3], b.motion[:, :3])


def test_the_foot_lock_only_lowers_the_base_root_by_at_most_five_percent_of_a_leg(walks):
    from pca_blend.core.gait.contacts import find_feet, leg_length

    a, b = walks
    result = blend_clips(a, b, BlendSettings(n_components=4)).clip
    np.testing.assert_array_equal(result.motion[:, [0, 2]], b.motion[:, [0, 2]])
    leg = min(leg_length(b.skeleton, foot) for foot in find_feet(b.skeleton))
    drop = b.motion[:, 1] - result.motion[:, 1]
    assert drop.min() >= -1e-9 and drop.max() <= 0.05 * leg + 1e-9 and drop.max() > 0


def test_cycle_mode_pairs_heel_strike_with_heel_strike_across_frame_rates(walks):
    a, b = walks  # A at 50 fps with 1.2 s cycles, B at 60 fps with 1 s cycles
    pair = prepare_pair(a, b, align="cycle")
    assert pair.pairing.mode == "cycle" and not pair.pairing.warnings
    # Base B's strike frames meet A at its own strikes: seconds, not frame numbers.
    np.testing.assert_allclose(pair.pairing.other_times[STRIKES], STRIKES * a.frame_time, atol=2.5 * a.frame_time)


def test_cycle_mode_time_normalises_every_cycle_to_sixty_frames_for_the_fit(walks):
    a, b = walks
    pair = prepare_pair(a, b, align="cycle")
    details = pair.pairing.details
    used = min(details["cycles_a"], details["cycles_b"])
    assert details["cycles_used"] == used
    assert pair.fit_a.shape[0] == pair.fit_b.shape[0] == 60 * used  # one frame count for both (METHOD.md)
    assert details["cycles_a"] >= 3 and details["cycles_b"] >= 3
    assert details["cycle_seconds_a"] == pytest.approx(1.2, abs=0.05)
    assert details["cycle_seconds_b"] == pytest.approx(1.0, abs=0.05)


def test_frames_sets_the_frames_per_cycle_in_cycle_mode(walks):
    a, b = walks
    pair = prepare_pair(a, b, align="cycle", frame_count=30)
    assert pair.fit_a.shape[0] == 30 * pair.pairing.details["cycles_used"]


def test_a_clip_without_a_gait_cycle_falls_back_with_a_warning(walks):
    a, b = walks
    standing = a.with_motion(np.repeat(a.motion[:1], a.frame_count, axis=0), source="standing.bvh")
    result = blend_clips(standing, b, BlendSettings(align="cycle", n_components=2))
    alignment = result.pair.pairing
    assert alignment.mode == "resample"
    assert len(alignment.warnings) == 1 and "standing.bvh" in alignment.warnings[0]
    assert np.isfinite(result.clip.motion).all()


@pytest.mark.parametrize("mode", ["cycle", "dtw"])
def test_the_same_motion_at_twice_the_frame_rate_pairs_by_seconds(walks, mode):
    _, b = walks
    fast = at_rate(b, 2)  # 120 fps copy of B
    pair = prepare_pair(fast, b, align=mode)
    base_seconds = np.arange(b.frame_count) * b.frame_time
    np.testing.assert_allclose(pair.pairing.other_times, base_seconds, atol=1.5 * b.frame_time)


def test_dtw_recovers_a_smooth_time_warp(walks):
    _, b = walks
    frames = np.arange(b.frame_count, dtype=float)
    warp = frames + 12.0 * np.sin(np.pi * frames / (b.frame_count - 1))  # monotone, ends fixed
    from pca_blend.core.align.modes import sample_frames
    from pca_blend.core.rotations.euler import unwrap

    motion = b.motion.copy()
    rotations = b.skeleton.rotation_columns()
    motion[:, rotations] = unwrap(motion[:, rotations])
    warped = b.with_motion(sample_frames(motion, warp), source="warped.bvh")
    pair = prepare_pair(warped, b, align="dtw")
    # Base frame i shows the pose of warped frame j where warp[j] = i.
    expected = np.interp(frames, warp, frames) * b.frame_time
    assert np.abs(pair.pairing.other_times - expected).max() < 3 * b.frame_time


def test_looping_clips_count_as_cyclic(mocap):
    a = read_bvh(mocap / "142_05_EDIT_LOOP.bvh")
    b = read_bvh(mocap / "142_08_EDIT_LOOP.bvh")
    details = prepare_pair(a, b, align="cycle").pairing.details
    assert details["cyclic_a"] and details["cyclic_b"]


def test_the_default_alignment_is_gait_cycles():
    assert BlendSettings().align == "cycle"


def test_dtw_falls_back_with_a_warning_when_one_clip_is_more_than_twice_as_long(walks):
    a, b = walks
    short = a.with_motion(a.motion[:100], source="short.bvh")  # 2 s against B's 4 s
    pair = prepare_pair(short, b.with_motion(np.concatenate([b.motion, b.motion[1:]]), source="long.bvh"),
                        align="dtw")
    assert pair.pairing.mode == "resample" and pair.pairing.details["requested"] == "dtw"
    assert len(pair.pairing.warnings) == 1


def test_the_dtw_fallback_names_what_the_user_can_do(walks):
    # Changed deliberately: the message once asked to raise a slope bound no option exposes.
    a, b = walks
    short = a.with_motion(a.motion[:100], source="short.bvh")  # 1.98 s against B's 7.97 s
    long = b.with_motion(np.concatenate([b.motion, b.motion[1:]]), source="long.bvh")
    warning = prepare_pair(short, long, align="dtw").pairing.warnings[0]
    assert "slope" not in warning
    assert "B lasts 7.97 s and A 1.98 s" in warning
    assert "trim B to under 3.96 s (or choose --align cycle)" in warning


def test_a_dtw_band_too_narrow_for_any_path_falls_back_naming_the_band_option(walks):
    _, b = walks
    shorter = b.with_motion(b.motion[:181], source="shorter.bvh")  # 3 s against 4 s: off the grid's diagonal
    pair = prepare_pair(shorter, b, align="dtw", dtw_band=1e-4)
    assert pair.pairing.mode == "resample"
    assert "widen the warp band (--dtw-band)" in pair.pairing.warnings[0]


def test_the_dtw_band_reaches_the_time_warp(walks):
    _, b = walks
    frames = np.arange(b.frame_count, dtype=float)
    warp = frames + 40.0 * np.sin(np.pi * frames / (b.frame_count - 1))  # up to 0.67 s off the diagonal
    from pca_blend.core.align.modes import sample_frames
    from pca_blend.core.rotations.euler import unwrap

    motion = b.motion.copy()
    rotations = b.skeleton.rotation_columns()
    motion[:, rotations] = unwrap(motion[:, rotations])
    warped = b.with_motion(sample_frames(motion, warp), source="warped.bvh")
    seconds = np.arange(b.frame_count) * b.frame_time
    wide = prepare_pair(warped, b, align="dtw", dtw_band=1.0).pairing
    narrow = prepare_pair(warped, b, align="dtw", dtw_band=0.2).pairing
    assert wide.details["dtw_band_seconds"] == 1.0 and narrow.details["dtw_band_seconds"] == 0.2
    assert np.abs(wide.other_times - seconds).max() > 0.5
    assert np.abs(narrow.other_times - seconds).max() <= 0.2 + b.frame_time



@pytest.mark.parametrize("mode", ALIGN_MODES)
def test_both_clips_enter_the_analysis_with_one_frame_count(walks, mode):
    a, b = walks
    shorter = a.with_motion(a.motion[:150])  # two whole cycles against B's four
    pair = prepare_pair(shorter, b, align=mode)
    assert pair.fit_a.shape == pair.fit_b.shape


def test_the_clips_most_central_cycles_are_used():
    from pca_blend.core.align.modes import _central_cycles

    np.testing.assert_array_equal(_central_cycles(np.arange(0, 301, 60), 2), [60, 120, 180])
    np.testing.assert_array_equal(_central_cycles(np.arange(0, 241, 60), 4), np.arange(0, 241, 60))


def _cycles(boundaries, cyclic=False):
    from pca_blend.core.gait.cycles import GaitCycles

    return GaitCycles(np.asarray(boundaries, dtype=float), "right", cyclic)


@pytest.mark.parametrize("base_strikes, other_strikes", [
    ([20, 80, 140, 200], [30, 100]),  # the base has three cycles, the other one
    ([30, 100], [20, 80, 140, 200]),  # the other way round
    ([0, 60, 120, 180], [10, 70, 130, 190]),
])
def test_cycle_pairing_of_a_clip_that_does_not_loop_never_goes_back_in_time(base_strikes, other_strikes):
    from pca_blend.core.align.modes import _paired_positions

    positions = _paired_positions(_cycles(base_strikes), 240, _cycles(other_strikes), 230)
    steps = np.diff(positions)
    assert np.all(steps >= -1e-12)
    # Outside the paired cycles the other clip runs at its own speed, or holds.
    outside = (np.arange(239) < base_strikes[0]) | (np.arange(239) >= base_strikes[-1])
    assert np.all((np.abs(steps[outside] - 1.0) < 1e-9) | (np.abs(steps[outside]) < 1e-9) | ~outside[outside])
    # The cycles both clips have pair strike with strike.
    used = min(len(base_strikes), len(other_strikes)) - 1
    start_base, start_other = (len(base_strikes) - 1 - used) // 2, (len(other_strikes) - 1 - used) // 2
    for k in range(used + 1):
        assert positions[base_strikes[start_base + k]] == pytest.approx(other_strikes[start_other + k])


def test_cycle_pairing_of_a_looping_base_with_a_clip_that_does_not_loop_goes_forwards():
    from pca_blend.core.align.modes import _paired_positions

    looping = _cycles([40, 100, 160, 240 + 40], cyclic=True)  # 240 frames, strikes every 60 or 120
    positions = _paired_positions(looping, 240, _cycles([25, 85, 145]), 200)
    assert np.all(np.diff(positions) >= -1e-12)


def test_a_looping_other_clip_is_read_round_and_round():
    from pca_blend.core.align.modes import _paired_positions

    positions = _paired_positions(_cycles([0, 60, 120, 180]), 200, _cycles([10, 10 + 50], cyclic=True), 50)
    assert positions.min() >= 0.0 and positions.max() < 50.0
    steps = np.diff(positions)
    assert np.count_nonzero(steps < 0) >= 2  # it wraps at its seam, once a cycle


@pytest.mark.mocap
def test_the_start_walk_stop_pair_is_paired_forwards_in_time(mocap):
    a = read_bvh(mocap / "131_01.bvh")
    b = read_bvh(mocap / "131_02.bvh")
    for base in ("a", "b"):
        pair = prepare_pair(a, b, base=base, align="cycle")
        assert pair.pairing.mode == "cycle"
        assert np.all(np.diff(pair.pairing.other_times) >= -1e-12)


def test_cycle_mode_holds_the_analysis_to_its_frame_bound_with_the_most_central_cycles(walks):
    from pca_blend.core.align.modes import MAX_ANALYSIS_FRAMES

    a, b = walks  # three or more whole cycles each
    per_cycle = MAX_ANALYSIS_FRAMES // 2
    pair = prepare_pair(a, b, align="cycle", frame_count=per_cycle)
    assert pair.fit_a.shape[0] == 2 * per_cycle <= MAX_ANALYSIS_FRAMES
    assert any("most central" in warning for warning in pair.pairing.warnings)
