"""Resampling to a common frame count over normalised clip time."""

import numpy as np
import pytest

from pca_blend.core.motion.clip import Clip, Joint, Skeleton
from pca_blend.core.errors import PcaBlendError
from pca_blend.core.motion.timing import resample


def make_clip(frame_count: int, frame_time: float = 1 / 120) -> Clip:
    root = Joint(
        "Hips",
        -1,
        np.zeros(3),
        ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
    )
    leg = Joint("LeftUpLeg", 0, np.array([10.0, -5.0, 0.0]), ("Zrotation", "Xrotation", "Yrotation"))
    motion = np.random.default_rng(0).normal(size=(frame_count, 9))
    return Clip("walk", Skeleton((root, leg)), frame_time, motion, source="walk.bvh")


def test_resample_maps_first_to_first_and_last_to_last_exactly():
    values = np.random.default_rng(1).normal(size=(37, 4))
    result = resample(values, 60)
    assert np.array_equal(result[0], values[0])
    assert np.array_equal(result[-1], values[-1])


def test_resample_to_the_same_count_returns_an_equal_copy():
    values = np.random.default_rng(2).normal(size=(12, 3))
    result = resample(values, 12)
    assert np.array_equal(result, values)
    assert result is not values
    result[0, 0] += 1.0
    assert result[0, 0] != values[0, 0]


def test_resample_keeps_straight_lines_straight():
    source_time = np.linspace(0.0, 1.0, 23)
    values = np.column_stack([3.0 - 2.0 * source_time, 0.5 + 7.0 * source_time])
    target_time = np.linspace(0.0, 1.0, 60)
    expected = np.column_stack([3.0 - 2.0 * target_time, 0.5 + 7.0 * target_time])
    assert np.abs(resample(values, 60) - expected).max() < 1e-12


def test_resample_interpolates_linearly_between_neighbours():
    values = np.array([[0.0], [10.0], [40.0]])
    # 5 frames over 3: times 0, 0.5, 1, 1.5, 2
    assert np.allclose(resample(values, 5)[:, 0], [0.0, 5.0, 10.0, 25.0, 40.0], atol=1e-12)


def test_resample_keeps_original_frames_where_the_grids_meet():
    values = np.random.default_rng(3).normal(size=(5, 2))
    assert np.abs(resample(values, 9)[::2] - values).max() < 1e-12


def test_resample_repeats_a_single_frame():
    values = np.array([[1.0, 2.0, 3.0]])
    assert np.array_equal(resample(values, 4), np.repeat(values, 4, axis=0))


def test_resample_to_one_frame_gives_the_first_frame():
    values = np.random.default_rng(4).normal(size=(8, 2))
    assert np.array_equal(resample(values, 1), values[:1])


def test_resample_accepts_more_trailing_axes():
    values = np.random.default_rng(5).normal(size=(10, 4, 3))
    flat = resample(values.reshape(10, 12), 17).reshape(17, 4, 3)
    assert np.array_equal(resample(values, 17), flat)


@pytest.mark.parametrize("frame_count", [0, -3, 2.5, True])
def test_resample_to_a_bad_frame_count_is_an_error(frame_count):
    with pytest.raises(PcaBlendError, match="frames"):
        resample(np.zeros((5, 2)), frame_count)


def test_resample_of_no_frames_is_an_error():
    with pytest.raises(PcaBlendError, match="no frames"):
        resample(np.zeros((0, 2)), 10)


