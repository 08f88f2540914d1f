"""Euler safety: near gimbal lock, the twin triples that stay continuous and near the other clip."""

import itertools

import numpy as np
import pytest

from pca_blend.core.rotations.euler import TAU, euler_to_matrix, matrix_to_euler, unwrap
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.motion.clip import Joint, Skeleton
from pca_blend.core.errors import PcaBlendError
from pca_blend.core.rotations.continuity import EulerRepair, stabilise_pair, twin_triples

ORDERS = ["".join(p) for p in itertools.permutations("XYZ")]
ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation")
SPINE = [("Spine", "ZXY", [0, 1, 2])]
SPINE_LABELS = ["Spine.Zrotation", "Spine.Xrotation", "Spine.Yrotation"]
REAL_PAIRS = [
    ("131_01.bvh", "131_02.bvh"),
    ("142_05_EDIT_LOOP.bvh", "142_08_EDIT_LOOP.bvh"),
    ("137_33_EDIT_LOOP.bvh", "137_38_EDIT_LOOP.bvh"),
]


def principal(triples: np.ndarray, order: str = "ZXY") -> np.ndarray:
    """What a BVH exporter that writes the principal solution would store."""
    return matrix_to_euler(euler_to_matrix(triples, order), order)


def smooth_triples(frame_count: int, seed: int, middle_peak: float) -> np.ndarray:
    """(F, 3) smooth angles; the middle one rises from 0 to ``middle_peak`` and back."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, frame_count)
    first = rng.uniform(-1, 1) + 0.3 * np.sin(2 * np.pi * t + rng.uniform(0, 6))
    last = rng.uniform(-1, 1) + 0.3 * np.cos(4 * np.pi * t + rng.uniform(0, 6))
    return np.stack([first, middle_peak * np.sin(np.pi * t), last], axis=1)


def same_up_to_whole_turns(values: np.ndarray, expected: np.ndarray) -> float:
    difference = values - expected
    return float(np.abs(difference - TAU * np.round(difference / TAU)).max())


def squared_steps(triples: np.ndarray) -> np.ndarray:
    return np.sum(np.diff(triples, axis=0) ** 2, axis=1)


# --- the column layout ------------------------------------------------------------------


def test_rotation_triples_index_the_rotation_columns_joint_by_joint():
    skeleton = Skeleton(
        (
            Joint("Hips", -1, np.zeros(3), ROOT_CHANNELS),
            Joint("Slide", 0, np.zeros(3), ("Xposition",)),
            # Rotation channels need not be next to each other in the file.
            Joint("Spine", 0, np.zeros(3), ("Xposition", "Zrotation", "Yposition", "Xrotation",
                                             "Yrotation")),
            Joint("Hinge", 2, np.zeros(3), ("Xrotation",)),
        )
    )
    triples = skeleton.rotation_triples()
    assert triples == [("Hips", "ZYX", [0, 1, 2]), ("Spine", "ZXY", [3, 4, 5]), ("Hinge", "X", [6])]
    labels = [skeleton.channel_labels()[i] for i in skeleton.rotation_columns()]
    for name, order, columns in triples:
        assert [labels[c] for c in columns] == [f"{name}.{axis}rotation" for axis in order]


@pytest.mark.parametrize("order", ORDERS)
def test_twin_triples_are_the_same_rotations(order):
    triples = np.random.default_rng(3).uniform(-4, 4, (200, 3))
    twins = euler_to_matrix(twin_triples(triples), order)
    assert np.abs(twins - euler_to_matrix(triples, order)).max() < 1e-12


# --- one clip passing through gimbal lock -----------------------------------------------


def test_a_sweep_through_gimbal_lock_comes_out_continuous():
    truth = smooth_triples(201, seed=4, middle_peak=np.radians(110.0))
    a = principal(truth)
    assert np.abs(np.diff(a, axis=0)).max() > 2.0  # the principal solution jumps by ~pi
    b = principal(smooth_triples(150, seed=5, middle_peak=np.radians(40.0)))
    a_new, _, _ = stabilise_pair(a, b, SPINE)
    assert same_up_to_whole_turns(a_new, truth) < 1e-9
    assert np.abs(np.diff(a_new, axis=0)).max() <= np.abs(np.diff(truth, axis=0)).max() + 1e-9


def test_a_sweep_through_gimbal_lock_is_reported_with_its_twin_frames():
    truth = smooth_triples(201, seed=4, middle_peak=np.radians(110.0))
    b = principal(smooth_triples(150, seed=5, middle_peak=np.radians(40.0)))
    _, _, repair = stabilise_pair(principal(truth), b, SPINE)
    assert repair.labels == SPINE_LABELS
    assert repair.frames == {"Spine": int(np.sum(truth[:, 1] > np.pi / 2))}


def test_a_clip_far_from_gimbal_lock_is_only_unwrapped_and_reports_nothing():
    a = principal(smooth_triples(120, seed=6, middle_peak=0.6) + [3.0, 0.0, -3.0])  # wraps at pi
    b = principal(smooth_triples(90, seed=7, middle_peak=0.5) + [3.0, 0.0, -3.0])
    a_new, b_new, repair = stabilise_pair(a, b, SPINE)
    assert np.array_equal(a_new, unwrap(a))
    turns = (b_new - unwrap(b)) / TAU  # B only moves onto A's branch, channel by channel
    assert np.abs(turns - np.round(turns[0])).max() < 1e-12
    assert repair == EulerRepair() and not repair


# --- B against A ------------------------------------------------------------------------


def test_b_on_the_twin_branch_is_flipped_onto_as():
    a = principal(smooth_triples(120, seed=8, middle_peak=0.8))
    near_a = principal(smooth_triples(90, seed=8, middle_peak=0.8) + 0.05)
    b = np.angle(np.exp(1j * twin_triples(near_a)))  # the twins, wrapped into (-pi, pi]
    assert same_up_to_whole_turns(b, near_a) > 3.0
    _, b_new, repair = stabilise_pair(a, b, SPINE)
    assert np.abs(b_new - near_a).max() < 1e-9
    assert repair.labels == SPINE_LABELS and repair.frames == {"Spine": 90}


def test_b_whole_turns_away_is_shifted_onto_as_branch_without_a_report():
    a = principal(smooth_triples(120, seed=9, middle_peak=0.8))
    b = a[:100] + TAU * np.array([1.0, -1.0, 2.0])
    _, b_new, repair = stabilise_pair(a, b, SPINE)
    assert np.abs(b_new - a[:100]).max() < 1e-12 and not repair


# --- what never changes -----------------------------------------------------------------


@pytest.mark.parametrize("order", ORDERS)
def test_every_frames_rotation_is_unchanged(order):
    rng = np.random.default_rng(10)
    near_lock = principal(smooth_triples(300, seed=11, middle_peak=np.radians(130.0)), order)
    a = np.concatenate([near_lock, rng.uniform(-np.pi, np.pi, (300, 3))], axis=1)
    b = np.concatenate([rng.uniform(-np.pi, np.pi, (250, 3)), near_lock[:250]], axis=1)
    triples = [("One", order, [0, 1, 2]), ("Two", order, [3, 4, 5])]
    a_new, b_new, _ = stabilise_pair(a, b, triples)
    for _, _, columns in triples:
        for new, old in ((a_new, a), (b_new, b)):
            before, after = (euler_to_matrix(v[:, columns], order) for v in (old, new))
            assert np.abs(after - before).max() < 1e-9


def test_a_joint_with_fewer_than_three_rotation_channels_is_only_unwrapped():
    t = np.linspace(0.0, 1.0, 80)[:, None]
    a = np.angle(np.exp(1j * (3.0 + np.hstack([np.sin(6 * t), 2 * t]))))  # wrapped at pi
    b = a[:60] - TAU
    a_new, b_new, repair = stabilise_pair(a, b, [("Knee", "XZ", [0, 1])])
    assert np.array_equal(a_new, unwrap(a)) and np.abs(b_new - unwrap(a)[:60]).max() < 1e-12
    assert not repair


def test_rotations_of_different_channel_counts_are_refused():
    with pytest.raises(PcaBlendError, match="lined up"):
        stabilise_pair(np.zeros((5, 6)), np.zeros((5, 3)), SPINE)


def test_a_triple_outside_the_columns_is_refused_naming_the_joint():
    with pytest.raises(PcaBlendError, match="'Spine'"):
        stabilise_pair(np.zeros((5, 2)), np.zeros((5, 2)), SPINE)


# --- real clips -------------------------------------------------------------------------


@pytest.mark.mocap
@pytest.mark.parametrize("names", REAL_PAIRS, ids=lambda names: "+".join(names))
def test_real_pairs_keep_every_rotation_and_never_take_a_longer_step(names, mocap):
    clip_a, clip_b = (read_bvh(mocap / name) for name in names)
    triples = clip_a.skeleton.rotation_triples()
    a_new, b_new, repair = stabilise_pair(clip_a.rotations, clip_b.rotations, triples)
    print(f"{names}: repaired {repair.frames}")
    for name, order, columns in triples:
        for new, old in ((a_new, clip_a.rotations), (b_new, clip_b.rotations)):
            given, chosen = old[:, columns], new[:, columns]
            change = euler_to_matrix(chosen, order) - euler_to_matrix(given, order)
            assert np.abs(change).max() < 1e-9, name
            # Each frame is the own or the twin triple, whichever continues the one before.
            assert np.all(squared_steps(chosen) <= squared_steps(unwrap(given)) + 1e-9), name


def test_match_branch_of_many_joints_at_once_matches_each_joint_on_its_own():
    from pca_blend.core.rotations.continuity import match_branch, twin_triples

    rng = np.random.default_rng(7)
    reference = rng.normal(0.0, 1.0, (40, 5, 3)) + rng.integers(-2, 3, (1, 5, 3)) * 2 * np.pi
    other = rng.normal(0.0, 1.0, (30, 5, 3))
    other[:, ::2] = twin_triples(other[:, ::2]) + 4 * np.pi  # some joints on the twin, turns away
    batched, flipped = match_branch(reference, other)
    for joint in range(5):
        alone, taken = match_branch(reference[:, joint], other[:, joint])
        np.testing.assert_allclose(batched[:, joint], alone, rtol=0, atol=1e-12)
        assert bool(flipped[joint]) == taken
    assert flipped.any() and not flipped.all()
