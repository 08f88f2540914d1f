"""Gait cycles from heel strikes, loops read around the seam, and the phase maps."""

from functools import lru_cache

import numpy as np
import pytest

from conftest import SAMPLE_DIR, mocap_files
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.motion.clip import Clip
from pca_blend.core.gait.contacts import detect_contacts
from pca_blend.core.gait.cycles import (
    LOOP_DEGREES,
    GaitCycles,
    find_cycles,
    gait_contacts,
    frame_at_phase,
    phase_of_frames,
    seam_angle,
)
from pca_blend.core.errors import PcaBlendError
from pca_blend.core.gait.feet import find_feet
from skeleton_shapes import quadruped_walk, z_up_clip

FRAMES_PER_CYCLE = 60  # sample_bvh/README.md: 4 cycles of 60 frames, right heel strikes 0, 60, ...
SAMPLE_NAMES = ("walk_a", "walk_b")
REAL = [path.name for path in mocap_files()]
STARTS_AND_STOPS = [pytest.param(name, id=name[:-4]) for name in REAL if "LOOP" not in name]
LOOPS = [pytest.param(name, id=name[:-4]) for name in REAL if "LOOP" in name]


@lru_cache(maxsize=None)
def sample(name: str) -> Clip:
    return read_bvh(SAMPLE_DIR / f"{name}.bvh")


@lru_cache(maxsize=None)
def real(folder: str, name: str) -> Clip:
    return read_bvh(f"{folder}/{name}")


def frames(clip: Clip, start: int, stop: int) -> Clip:
    return clip.with_motion(clip.motion[start:stop])


def strikes(contacts: np.ndarray, side: int) -> np.ndarray:
    column = contacts[:, side]
    return np.flatnonzero(column[1:] & ~column[:-1]) + 1


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_sample_cycles_are_the_generators_60_frames(name):
    cycles = find_cycles(sample(name))
    assert cycles.count == 4
    assert np.all(np.abs(np.diff(cycles.boundaries) - FRAMES_PER_CYCLE) <= 2)


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_sample_cycles_start_at_the_right_heel_strikes(name):
    cycles = find_cycles(sample(name))
    assert cycles.foot == "right"
    expected = FRAMES_PER_CYCLE * np.arange(5)
    assert np.all(np.abs(cycles.boundaries - expected) <= 1)


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_samples_are_loops(name):
    # the generator builds each walk from periodic functions of a 240-frame time span
    clip = sample(name)
    cycles = find_cycles(clip)
    assert cycles.cyclic
    assert cycles.boundaries[-1] - cycles.boundaries[0] == clip.frame_count


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_each_sample_cycle_holds_one_left_step(name):
    clip = sample(name)
    cycles = find_cycles(clip)
    left = strikes(detect_contacts(clip), 0)
    for start, stop in zip(cycles.boundaries[:-1], cycles.boundaries[1:]):
        assert np.count_nonzero((left > start) & (left < stop)) == 1


def test_a_clip_cut_mid_cycle_keeps_only_its_whole_cycles():
    clip = frames(sample("walk_b"), 0, 200)  # right strikes at 60, 120, 180; ends mid-cycle
    cycles = find_cycles(clip)
    assert not cycles.cyclic
    assert cycles.count == 2
    assert np.all(np.abs(cycles.boundaries - [60, 120, 180]) <= 1)


def test_the_foot_with_more_whole_cycles_delimits_them():
    clip = frames(sample("walk_b"), 10, 235)  # left strikes 30, 90, 150, 210; right 60, 120, 180
    cycles = find_cycles(clip)
    assert cycles.foot == "left"
    assert cycles.count == 3
    assert np.all(np.abs(cycles.boundaries - ([30, 90, 150, 210] - np.array(10))) <= 1)


def test_a_one_cycle_loop_runs_from_its_strike_over_the_seam():
    clip = frames(sample("walk_b"), 30, 90)  # one cycle, right strike on frame 60 - 30
    cycles = find_cycles(clip)
    assert cycles.cyclic
    assert cycles.count == 1
    assert cycles.foot == "right"
    assert abs(cycles.boundaries[0] - 30) <= 1
    assert cycles.boundaries[1] == cycles.boundaries[0] + clip.frame_count


def test_a_standing_clip_has_no_cycle():
    clip = sample("walk_a")
    standing = clip.with_motion(np.repeat(clip.motion[:1], 120, axis=0))
    assert find_cycles(standing) is None


def test_contacts_of_another_shape_are_rejected():
    clip = sample("walk_a")
    with pytest.raises(PcaBlendError, match="do not fit clip"):
        find_cycles(clip, np.ones((clip.frame_count, 3), dtype=bool))


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_sample_cycles_do_not_depend_on_frame_rate(name):
    clip = sample(name)
    half = clip.with_motion(clip.motion[::2], frame_time=2.0 * clip.frame_time)
    full_cycles, half_cycles = find_cycles(clip), find_cycles(half)
    assert half_cycles.count == full_cycles.count
    seconds_full = full_cycles.boundaries * clip.frame_time
    seconds_half = half_cycles.boundaries * half.frame_time
    assert np.all(np.abs(seconds_half - seconds_full) <= half.frame_time)


@pytest.mark.mocap
@pytest.mark.parametrize("name", STARTS_AND_STOPS)
def test_start_walk_stop_clips_have_several_whole_cycles_of_about_a_second(mocap, name):
    clip = real(str(mocap), name)
    cycles = find_cycles(clip)
    assert not cycles.cyclic
    assert cycles.count >= 2
    seconds = np.diff(cycles.boundaries) * clip.frame_time
    assert np.all((seconds > 0.5) & (seconds < 2.0)), seconds
    assert 0.8 < np.median(seconds) < 1.5


@pytest.mark.mocap
@pytest.mark.parametrize("name", STARTS_AND_STOPS)
def test_start_walk_stop_clips_do_not_loop(mocap, name):
    assert seam_angle(real(str(mocap), name)) > 2 * LOOP_DEGREES


@pytest.mark.mocap
@pytest.mark.parametrize("name", LOOPS)
def test_edited_loops_are_cyclic_with_one_or_two_cycles(mocap, name):
    clip = real(str(mocap), name)
    cycles = find_cycles(clip)
    assert cycles.cyclic
    assert cycles.count in (1, 2)
    assert cycles.boundaries[-1] - cycles.boundaries[0] == clip.frame_count


@pytest.mark.mocap
@pytest.mark.parametrize("name", LOOPS)
def test_edited_loops_end_where_they_start(mocap, name):
    assert seam_angle(real(str(mocap), name)) < LOOP_DEGREES / 5


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_sample_feet_stand_for_a_plausible_part_of_each_cycle(name):
    clip = sample(name)
    cycles = find_cycles(clip)
    span = np.arange(int(cycles.boundaries[0]), int(cycles.boundaries[-1])) % clip.frame_count
    fractions = detect_contacts(clip)[span].mean(axis=0)
    assert np.all((fractions > 0.55) & (fractions < 0.72)), fractions


@pytest.mark.mocap
@pytest.mark.parametrize("name", REAL)
def test_real_feet_stand_for_a_plausible_part_of_the_walk(mocap, name):
    clip = real(str(mocap), name)
    cycles = find_cycles(clip)
    span = np.arange(int(cycles.boundaries[0]), int(cycles.boundaries[-1])) % clip.frame_count
    fractions = detect_contacts(clip)[span].mean(axis=0)
    # Walking stance is 55-65 % of a cycle, an old man's up to ~78 % (137_33; its own
    # annotation says 75 %); the Michael-Jackson-style 131_02 stands on tiptoe ~84 %.
    upper = 0.9 if name.startswith("131") else 0.8
    assert np.all((fractions > 0.4) & (fractions < upper)), fractions


def test_phase_is_the_cycle_number_at_each_boundary():
    cycles = GaitCycles(np.array([10.0, 30.0, 60.0]), "right", False)
    phase = phase_of_frames(cycles, 80)
    assert phase[[10, 30, 60]] == pytest.approx([0.0, 1.0, 2.0], abs=1e-12)
    assert phase[20] == pytest.approx(0.5, abs=1e-12)
    assert phase[40] == pytest.approx(1.0 + 10.0 / 30.0, abs=1e-12)


def test_phase_goes_on_at_the_end_cycles_rates_outside_them():
    cycles = GaitCycles(np.array([10.0, 30.0, 60.0]), "right", False)
    phase = phase_of_frames(cycles, 80)
    assert phase[0] == pytest.approx(-0.5, abs=1e-12)  # first cycle: 20 frames
    assert phase[75] == pytest.approx(2.5, abs=1e-12)  # last cycle: 30 frames


def test_a_cyclic_clip_reads_the_frames_before_its_first_strike_one_loop_later():
    cycles = GaitCycles(np.array([30.0, 60.0, 90.0]), "right", True)  # 60 frames, 2 cycles
    phase = phase_of_frames(cycles, 60)
    assert phase[0] == pytest.approx(1.0, abs=1e-12)  # frame 0 is frame 60, the second boundary
    assert phase[15] == pytest.approx(1.5, abs=1e-12)
    assert np.all((phase >= 0.0) & (phase < 2.0))


def test_a_cyclic_phase_map_rejects_another_frame_count():
    cycles = GaitCycles(np.array([30.0, 90.0]), "right", True)
    with pytest.raises(PcaBlendError, match="span 60 frames, but the clip has 61"):
        phase_of_frames(cycles, 61)


def test_frame_at_phase_inverts_phase_of_frames_inside_the_cycles():
    cycles = GaitCycles(np.array([12.0, 71.5, 133.0, 190.0]), "left", False)
    inside = np.arange(12, 191)
    phase = phase_of_frames(cycles, 200)
    assert frame_at_phase(cycles, phase[inside]) == pytest.approx(inside, abs=1e-9)


def test_frame_at_phase_inverts_phase_of_frames_on_a_loop():
    cycles = GaitCycles(np.array([41.0, 100.0, 145.0]), "right", True)  # 104 frames
    every = np.arange(104)
    assert frame_at_phase(cycles, phase_of_frames(cycles, 104)) == pytest.approx(every, abs=1e-9)


def test_phases_outside_the_cycles_wrap_into_them():
    cycles = GaitCycles(np.array([12.0, 71.5, 133.0]), "left", False)
    assert frame_at_phase(cycles, 2.25) == pytest.approx(frame_at_phase(cycles, 0.25), abs=1e-12)
    assert frame_at_phase(cycles, -0.25) == pytest.approx(frame_at_phase(cycles, 1.75), abs=1e-12)
    assert frame_at_phase(cycles, 2.0) == pytest.approx(133.0, abs=1e-12)


def test_frames_of_a_loop_wrap_into_the_clip():
    cycles = GaitCycles(np.array([30.0, 90.0]), "right", True)  # 60 frames
    assert frame_at_phase(cycles, 0.75) == pytest.approx(15.0, abs=1e-12)  # 30 + 45 - 60


@pytest.mark.mocap
def test_found_cycles_round_trip_through_the_phase_maps(mocap):
    clip = real(str(mocap), "131_01.bvh")
    cycles = find_cycles(clip)
    inside = np.arange(int(np.ceil(cycles.boundaries[0])), int(cycles.boundaries[-1]) + 1)
    phase = phase_of_frames(cycles, clip.frame_count)
    assert frame_at_phase(cycles, phase[inside]) == pytest.approx(inside, abs=1e-9)
    assert np.all(np.diff(phase) > 0)


# --- any up axis, any number of feet


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_sample_cycles_are_the_same_z_up(name):
    clip = sample(name)
    turned, plain = find_cycles(z_up_clip(clip), up="z"), find_cycles(clip)
    assert np.array_equal(turned.boundaries, plain.boundaries)
    assert (turned.foot, turned.cyclic) == (plain.foot, plain.cyclic)


@pytest.mark.mocap
@pytest.mark.parametrize("name", REAL)
def test_real_cycles_are_the_same_z_up(mocap, name):
    clip = real(str(mocap), name)
    turned, plain = find_cycles(z_up_clip(clip), up="z"), find_cycles(clip)
    assert (turned is None) == (plain is None)
    if plain is not None:
        assert np.array_equal(turned.boundaries, plain.boundaries)


def test_a_quadrupeds_cycles_are_those_of_its_hind_pair():
    # The hind right paw strikes at 0.4 s + 0.8 s k (frames 24 + 48 k at 60 fps); contacts
    # begin at most a frame late (the speed is a central difference).
    walk = quadruped_walk()
    cycles = find_cycles(walk.clip)
    assert (cycles.count, cycles.foot, cycles.cyclic) == (4, "right", True)
    assert np.all(np.abs(cycles.boundaries - (24 + 48 * np.arange(5))) <= 1)


def test_cycles_of_a_chosen_pair_of_feet():
    # The front right paw strikes a quarter cycle after the hind right: frames 36 + 48 k.
    walk = quadruped_walk()
    feet = find_feet(walk.clip.skeleton)
    cycles = find_cycles(walk.clip, feet=feet[2:])
    assert np.all(np.abs(cycles.boundaries - (36 + 48 * np.arange(5))) <= 1)
    assert np.array_equal(gait_contacts(walk.clip, feet=feet[2:]), detect_contacts(walk.clip, feet[2:]))
