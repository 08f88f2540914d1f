"""Single-frame spikes: injected glitches found exactly and repaired to the neighbours' midpoint,
fast real motion and glitches of two frames left alone, and the real clips measured."""

import numpy as np
import pytest

from conftest import SAMPLE_DIR
from pca_blend.core.errors import PcaBlendError
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.rotations import so3
from pca_blend.core.rotations.euler import axis_rotation, euler_to_matrix
from pca_blend.core.rotations.spikes import (
    find_channel_spikes, find_spikes, repair_channel_spikes, repair_spikes, spikes_by_joint,
)

FRAME_RATES = (30, 60, 120)


def smooth_motion(fps: int, seconds: float = 6.0, joint_count: int = 4, seed: int = 0) -> np.ndarray:
    """(F, J, 3, 3) joints swinging about every axis on a gait-like rhythm (a harmonic and its
    double, up to ~45 deg from rest and ~250 deg/s, as a walk's legs), the same at any rate."""
    rng = np.random.default_rng(seed)
    time = np.arange(int(seconds * fps)) / fps
    amplitude = np.radians(np.stack([rng.uniform(10.0, 30.0, size=(joint_count, 3)),
                                     rng.uniform(2.0, 8.0, size=(joint_count, 3))]))
    frequency = rng.uniform(0.6, 1.0, size=(joint_count, 1))
    phase = rng.uniform(0.0, 2.0 * np.pi, size=(2, joint_count, 3))
    vectors = sum(amplitude[h] * np.sin(2.0 * np.pi * (h + 1) * frequency * time[:, None, None] + phase[h])
                  for h in range(2))
    rest = so3.exp(rng.normal(size=(joint_count, 3)))
    return rest @ so3.exp(vectors)


def glitch(rotations: np.ndarray, frame: int, joint: int, turn: np.ndarray) -> None:
    """Turn one frame of one joint by ``turn`` (3, 3) in its own frame, in place."""
    rotations[frame, joint] = rotations[frame, joint] @ turn


def glitches(fps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Smooth motion, the same with injected single-frame glitches, and where they are."""
    clean = smooth_motion(fps)
    frame_count = clean.shape[0]
    spoiled = clean.copy()
    expected = np.zeros(clean.shape[:2], dtype=bool)
    toe, knee = 3, 1
    # A toe that flips a half turn for one frame and back, twice; a 40-degree glitch on a
    # knee about an oblique axis, and one on the toe about another.
    for frame in (frame_count // 5, frame_count // 2):
        glitch(spoiled, frame, toe, axis_rotation(np.pi, "X"))
        expected[frame, toe] = True
    oblique = so3.exp(np.radians(40.0) * np.array([1.0, 2.0, -1.0]) / np.sqrt(6.0))
    glitch(spoiled, frame_count // 3, knee, oblique)
    glitch(spoiled, 3 * frame_count // 4, toe, so3.exp(np.radians(40.0) * np.array([0.0, 0.6, 0.8])))
    expected[frame_count // 3, knee] = expected[3 * frame_count // 4, toe] = True
    return clean, spoiled, expected


@pytest.mark.parametrize("fps", FRAME_RATES)
def test_injected_single_frame_flips_and_glitches_are_found_exactly(fps):
    _, spoiled, expected = glitches(fps)
    assert np.array_equal(find_spikes(spoiled), expected)


@pytest.mark.parametrize("fps", FRAME_RATES)
def test_a_spike_is_repaired_to_its_neighbours_midpoint_and_nothing_else_changes(fps):
    clean, spoiled, expected = glitches(fps)
    repaired, spikes = repair_spikes(spoiled)
    assert np.array_equal(spikes, expected)
    frames, joints = np.nonzero(expected)
    before, after = spoiled[frames - 1, joints], spoiled[frames + 1, joints]
    # The midpoint: the same turn from each neighbour, and half the turn between them.
    to_before = so3.geodesic_angle(repaired[frames, joints], before)
    to_after = so3.geodesic_angle(repaired[frames, joints], after)
    assert np.abs(to_before - to_after).max() < 1e-12
    assert np.abs(to_before - 0.5 * so3.geodesic_angle(before, after)).max() < 1e-12
    assert np.array_equal(repaired[~expected], spoiled[~expected])
    # Smooth motion's midpoint lies near the true pose, nearer as the square of the frame rate.
    assert np.degrees(so3.geodesic_angle(repaired, clean)).max() < 1.5 * (30.0 / fps) ** 2


@pytest.mark.parametrize("fps", FRAME_RATES)
def test_smooth_motion_has_no_spikes(fps):
    assert not find_spikes(smooth_motion(fps, seed=fps)).any()


@pytest.mark.parametrize("fps", FRAME_RATES)
def test_a_quick_swing_that_is_not_undone_is_no_spike(fps):
    rotations = smooth_motion(fps, seed=5)
    frame_count = rotations.shape[0]
    # 120 degrees in 2.5 frames, then held: far beyond the joint's typical turn, never undone.
    ease = 1.0 / (1.0 + np.exp(-(np.arange(frame_count) - frame_count / 2) / 0.6))
    swing = so3.exp(np.radians(120.0) * ease[:, None] * np.array([0.0, 0.0, 1.0]))
    rotations[:, 2] = rotations[:, 2] @ swing
    steps = np.degrees(so3.geodesic_angle(rotations[:-1, 2], rotations[1:, 2]))
    assert steps.max() > 3.0 * np.percentile(steps, 95)  # it is far beyond the typical turn
    assert not find_spikes(rotations).any()


@pytest.mark.parametrize("degrees_per_frame", [5.0, 25.0, 60.0, 100.0])
def test_a_steady_spin_is_no_spike(degrees_per_frame):
    frame_count = 240
    angles = np.radians(degrees_per_frame) * np.arange(frame_count)
    tilt = so3.exp(np.array([0.3, 0.0, 0.2]))
    about_y = tilt @ axis_rotation(angles, "Y")
    wobbling = about_y @ axis_rotation(0.2 * np.sin(angles / 7.0), "X")  # the axis precesses
    assert not find_spikes(np.stack([about_y, wobbling], axis=1)).any()


@pytest.mark.parametrize("name", ["walk_a", "walk_b"])
@pytest.mark.parametrize("fps", FRAME_RATES)
def test_the_noise_free_sample_walks_have_no_spikes_at_any_frame_rate(name, fps):
    clip = read_bvh(SAMPLE_DIR / f"{name}.bvh")
    rotations = np.stack([euler_to_matrix(clip.rotations[:, columns], order)
                          for _, order, columns in clip.skeleton.rotation_triples()], axis=1)
    positions = np.arange(0.0, clip.frame_count - 1, 1.0 / (fps * clip.frame_time))
    assert not find_spikes(so3.sample_rotations(rotations, positions)).any()


def test_two_glitched_frames_in_a_row_are_not_single_frame_spikes():
    rotations = smooth_motion(120, seed=7)
    flip = axis_rotation(np.pi, "X")
    glitch(rotations, 100, 0, flip)  # the same half turn on two frames
    glitch(rotations, 101, 0, flip)
    glitch(rotations, 200, 1, flip)  # two different ones
    glitch(rotations, 201, 1, axis_rotation(np.pi, "Y"))
    repaired, spikes = repair_spikes(rotations)
    assert not spikes.any()
    assert np.array_equal(repaired, rotations)


def test_a_joint_alternating_between_two_poses_keeps_the_odd_frames_out():
    # N G N G N G N: the good frames between the glitches look like spikes too; the glitches are
    # the ends of the run and every other frame.
    rotations = smooth_motion(120, seed=8)
    for frame in (150, 152, 154):
        glitch(rotations, frame, 2, axis_rotation(np.pi, "Z"))
    spikes = find_spikes(rotations)
    assert np.flatnonzero(spikes[:, 2]).tolist() == [150, 152, 154]
    assert spikes.sum() == 3


def test_a_one_frame_wobble_between_two_holds_is_left_alone():
    # Held at pose P, then P Q P Q, then held at Q: which frames are the glitch has no answer.
    pose, other = np.eye(3), axis_rotation(np.radians(90.0), "X")
    rotations = np.stack([pose] * 50 + [other, pose] + [other] * 50)[:, None]
    assert not find_spikes(rotations).any()


def test_first_and_last_frames_are_never_spikes():
    rotations = smooth_motion(60, seed=9)
    glitch(rotations, 0, 0, axis_rotation(np.pi, "X"))
    glitch(rotations, -1, 0, axis_rotation(np.pi, "X"))
    assert not find_spikes(rotations).any()


def test_a_still_joint_with_a_glitch_above_the_floor_has_one_spike_and_noise_has_none():
    rng = np.random.default_rng(10)
    noise = so3.exp(np.radians(0.3) * rng.normal(size=(300, 3)))  # capture noise, a still joint
    still = noise.copy()
    still[140] = still[140] @ axis_rotation(np.radians(12.0), "Y")
    below_floor = noise.copy()
    below_floor[140] = below_floor[140] @ axis_rotation(np.radians(8.0), "Y")
    spikes = find_spikes(np.stack([noise, still, below_floor], axis=1))
    assert np.flatnonzero(spikes[:, 1]).tolist() == [140]
    assert not spikes[:, [0, 2]].any()


def test_spikes_by_joint_names_the_joints_and_frames():
    _, spoiled, expected = glitches(60)
    found = spikes_by_joint(find_spikes(spoiled), ["Hips", "Knee", "Ankle", "Toe"])
    assert found == {"Knee": [120], "Toe": [72, 180, 270]}


def test_wrong_shapes_are_named():
    with pytest.raises(PcaBlendError, match=r"\(F, J, 3, 3\)"):
        find_spikes(np.zeros((10, 3, 3)))
    with pytest.raises(PcaBlendError, match=r"\(F, K\)"):
        find_channel_spikes(np.zeros(10))
    with pytest.raises(PcaBlendError, match="2 joint names"):
        spikes_by_joint(np.zeros((5, 3), dtype=bool), ["a", "b"])


# Angle channels (joints with one or two rotation channels).

def channel_motion(fps: int) -> np.ndarray:
    """(F, 3) a knee bending 0..60 deg, a joint turning steadily past +-180 deg (stored wrapped
    into (-pi, pi], as a file holds it) and a still one, radians."""
    time = np.arange(3 * fps) / fps
    knee = np.radians(30.0 - 30.0 * np.cos(2.0 * np.pi * time))
    turning = np.radians(170.0 + 40.0 * np.sin(np.pi * time))
    wrapped = np.angle(np.exp(1j * turning))
    return np.column_stack([knee, wrapped, np.zeros_like(time)])


@pytest.mark.parametrize("fps", FRAME_RATES)
def test_channels_with_wraps_have_no_spikes(fps):
    angles = channel_motion(fps)
    assert np.abs(np.diff(angles[:, 1])).max() > np.pi  # the wraps are there
    assert not find_channel_spikes(angles).any()


@pytest.mark.parametrize("fps", FRAME_RATES)
def test_channel_spikes_are_found_and_repaired_on_their_own_branch(fps):
    angles = channel_motion(fps)
    spoiled = angles.copy()
    frame_count = len(angles)
    spoiled[frame_count // 3, 0] += np.radians(40.0)
    flip = np.flatnonzero(np.abs(np.diff(angles[:, 1])) > np.pi)[0] + 1  # just past a wrap
    spoiled[flip, 1] += np.pi  # a half turn for one frame, at the seam
    spoiled[frame_count // 2, 2] -= np.radians(15.0)
    repaired, spikes = repair_channel_spikes(spoiled)
    expected = np.zeros_like(spikes)
    expected[frame_count // 3, 0] = expected[flip, 1] = expected[frame_count // 2, 2] = True
    assert np.array_equal(spikes, expected)
    assert np.array_equal(repaired[~expected], spoiled[~expected])
    # Back near the clean value on the circle, and on the branch of the frame before: the
    # half turn just past the wrap comes back above +180 deg, next to the frame before it.
    assert np.degrees(np.abs(np.angle(np.exp(1j * (repaired - angles))))).max() < 1.5 * (30.0 / fps) ** 2
    assert repaired[flip, 1] > np.pi and abs(repaired[flip, 1] - angles[flip - 1, 1]) < np.radians(10.0)
    knee = frame_count // 3
    assert repaired[knee, 0] == pytest.approx(0.5 * (angles[knee - 1, 0] + angles[knee + 1, 0]), abs=1e-15)


# The real clips: measured, not assumed.

def _clip_rotations(clip, stride: int = 1) -> tuple[np.ndarray, list[str]]:
    triples = [t for t in clip.skeleton.rotation_triples() if len(t[1]) == 3]
    rotations = np.stack([euler_to_matrix(clip.rotations[::stride, columns], order)
                          for _, order, columns in triples], axis=1)
    return rotations, [name for name, _, _ in triples]


# Spikes found in each real clip at its own 120 fps and subsampled to 60 and 30 fps.
# 131_01's right thumb flips its rotation (its bone turning 140-165 deg) for six frames at
# 120 fps, at 237-242 and 809-814: at 30 fps those are single frames (samples 60 and 203).
REAL_SPIKES = {
    ("131_01", 1): {}, ("131_01", 2): {}, ("131_01", 4): {"RThumb": [60, 203]},
    ("131_02", 1): {}, ("131_02", 2): {}, ("131_02", 4): {},
}


@pytest.mark.parametrize("stride", [1, 2, 4])
@pytest.mark.parametrize("name", ["131_01", "131_02", "137_33_EDIT_LOOP", "137_38_EDIT_LOOP",
                                  "142_05_EDIT_LOOP", "142_08_EDIT_LOOP"])
def test_real_clips_spikes_as_measured(mocap, name, stride):
    rotations, names = _clip_rotations(read_bvh(mocap / f"{name}.bvh"), stride)
    assert spikes_by_joint(find_spikes(rotations), names) == REAL_SPIKES.get((name, stride), {})


@pytest.mark.parametrize("name", ["131_01", "131_02"])
def test_the_131_right_thumb_flips_are_whole_turns_of_several_frames_not_spikes(mocap, name):
    # The right thumb's Euler angles sit near +-180 deg and its middle angle near +-80 deg; its
    # rotation itself flips by a half turn and back some frames later. Those are rotation
    # flips, not Euler wraps, and they last 3 frames or more: no single-frame spike.
    rotations, names = _clip_rotations(read_bvh(mocap / f"{name}.bvh"))
    thumb = rotations[:, names.index("RThumb")]
    flips = np.flatnonzero(np.degrees(so3.geodesic_angle(thumb[:-1], thumb[1:])) > 150.0) + 1
    assert len(flips) in (8, 26)  # 131_01: 4 flipped stretches, 131_02: 13
    assert np.diff(flips)[::2].min() >= 3
    assert not find_spikes(rotations).any()
