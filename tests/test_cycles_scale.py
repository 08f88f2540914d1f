"""Gait cycles of long walks: the longest run of whole cycles found by binary searches and
index ranges, the same as 0.1's cycle-by-cycle scan."""

import numpy as np
import pytest

from pca_blend.core.gait.cycles import STRIKE_MARGIN, _longest_boundaries, find_cycles
from pca_blend.core.io.bvh import read_bvh


def reference_longest(own, other, max_frames):
    """0.1's scan: every cycle counts the other foot's strikes over all of them."""
    best, run = [], []
    for start, stop in zip(own[:-1], own[1:]):
        margin = STRIKE_MARGIN * (stop - start)
        steps = np.count_nonzero((other > start + margin) & (other < stop - margin))
        if stop - start <= max_frames and steps == 1:
            run = (run or [float(start)]) + [float(stop)]
            if len(run) > len(best):
                best = run
        else:
            run = []
    return np.array(best)


@pytest.mark.parametrize("seed", range(8))
def test_the_longest_run_of_whole_cycles_is_0_1_s(seed):
    rng = np.random.default_rng(seed)
    own = np.cumsum(rng.integers(20, 90, size=60))
    # Mostly one strike of the other foot a cycle, some cycles with none or two.
    other = np.sort(np.concatenate([own[:-1] + rng.integers(1, 19, size=59) * (own[1:] - own[:-1]) // 20,
                                    rng.choice(own, size=4) + 3]))
    other = other[rng.random(other.size) > 0.1]
    expected = reference_longest(own, other, max_frames=80)
    found = _longest_boundaries(own, other, max_frames=80)
    np.testing.assert_array_equal(found, expected)
    assert found.dtype == float


def test_no_whole_cycle_gives_no_boundaries():
    assert _longest_boundaries(np.array([0, 50]), np.array([], dtype=int), 100).size == 0
    assert _longest_boundaries(np.array([7]), np.array([20]), 100).size == 0


def test_a_walk_of_many_cycles_finds_every_cycle(tmp_path):
    walk = read_bvh("sample_bvh/walk_b.bvh")  # four cycles of 60 frames, a loop
    repeats = 50
    motion = np.tile(walk.motion, (repeats, 1))
    motion[:, 2] += np.repeat(np.arange(repeats), walk.frame_count) * (walk.motion[-1, 2] - walk.motion[0, 2]
                                                                       + walk.motion[-1, 2] - walk.motion[-2, 2])
    long_walk = walk.with_motion(motion[:-30])  # stops mid-cycle: no loop
    cycles = find_cycles(long_walk)
    assert not cycles.cyclic
    assert cycles.count >= 4 * repeats - 3
    np.testing.assert_allclose(np.diff(cycles.boundaries), 60, atol=2)
