"""The foot lock's plan kept per frame: the same weights and eased turns as the runs-by-frames
matrix 0.1 built, in memory that grows with the frames alone."""

import numpy as np
import pytest

from conftest import SAMPLE_DIR, mocap_dir
from pca_blend.core.cleanup.footlock import _eased_turns, _plan, _smoothstep
from pca_blend.core.gait.contacts import detect_contacts, find_feet, true_runs
from pca_blend.core.io.bvh import read_bvh

EASES = (0, 1, 2, 5, 24)


def reference_weights(contact: np.ndarray, ease_frames: int) -> np.ndarray:
    """(R, F) the weights as 0.1 kept them: one row per run, over every frame."""
    runs = true_runs(contact)
    frames = np.arange(contact.shape[0])
    weights = np.zeros((len(runs), contact.shape[0]))
    for r, (start, stop) in enumerate(runs):
        before = min(ease_frames, start - runs[r - 1][1]) if r > 0 else ease_frames
        after = min(ease_frames, runs[r + 1][0] - stop) if r + 1 < len(runs) else ease_frames
        for distance, ease in ((start - frames, before), (frames - (stop - 1), after)):
            side = (distance > 0) & (distance <= ease)
            weights[r, side] = _smoothstep(1.0 - distance[side] / (ease + 1.0))
        weights[r, start:stop] = 1.0
    return weights


def reference_eased_turns(contact, ease_frames, frames, at_edge) -> np.ndarray:
    """0.1's loop over the runs, one edge frame at a time."""
    runs = true_runs(contact)
    weights = reference_weights(contact, ease_frames)
    turns = np.zeros((len(frames), 3))
    for r, (start, stop) in enumerate(runs):
        weight = weights[r, frames]
        for edge, side in ((start, frames < start), (stop - 1, frames >= stop)):
            near = side & (weight > 0.0)
            if np.any(near):
                turns[near] += weight[near, None] * at_edge(edge, frames[near])
    return turns


def dense(plan, frame_count: int) -> np.ndarray:
    """(R, F) the per-frame plan written out as runs by frames."""
    weights = np.zeros((len(plan.runs), frame_count))
    for r, (start, stop) in enumerate(plan.runs):
        weights[r, start:stop] = 1.0
    for run, weight in ((plan.after, plan.after_weight), (plan.before, plan.before_weight)):
        frames = np.flatnonzero(run >= 0)
        weights[run[frames], frames] += weight[frames]
    return weights


def random_contacts(seed: int, frame_count: int = 400) -> np.ndarray:
    """Runs and gaps of 1 to 30 frames, some shorter than the eases, some at the clip's ends."""
    rng = np.random.default_rng(seed)
    contact, value, frame = np.zeros(frame_count, dtype=bool), bool(seed % 2), 0
    while frame < frame_count:
        length = int(rng.integers(1, 31))
        contact[frame:frame + length] = value
        frame, value = frame + length, not value
    return contact


def real_contacts():
    """Each foot's contacts in the samples and (with $PCA_BLEND_MOCAP_DIR) the real clips."""
    paths = [SAMPLE_DIR / "walk_a.bvh", SAMPLE_DIR / "walk_b.bvh"]
    folder = mocap_dir()
    if folder is not None:
        paths += sorted(folder.glob("*.bvh"))
    for path in paths:
        clip = read_bvh(path)
        contacts = detect_contacts(clip, find_feet(clip.skeleton))
        for k in range(contacts.shape[1]):
            yield f"{path.name}[{k}]", contacts[:, k]


@pytest.mark.parametrize("ease_frames", EASES)
@pytest.mark.parametrize("seed", range(6))
def test_the_per_frame_plan_holds_the_weights_of_the_runs_by_frames_matrix(seed, ease_frames):
    contact = random_contacts(seed)
    plan = _plan(contact, ease_frames)
    assert np.array_equal(dense(plan, contact.size), reference_weights(contact, ease_frames))
    assert np.array_equal(plan.covered, reference_weights(contact, ease_frames).sum(axis=0) > 0.0)


@pytest.mark.parametrize("ease_frames", (2, 10, 24))
def test_the_plan_of_real_contacts_is_the_matrix_s_exactly(ease_frames):
    for name, contact in real_contacts():
        plan = _plan(contact, ease_frames)
        assert np.array_equal(dense(plan, contact.size), reference_weights(contact, ease_frames)), name


@pytest.mark.parametrize("contact", [np.zeros(50, dtype=bool), np.ones(50, dtype=bool)], ids=["none", "all"])
def test_a_foot_that_never_or_always_stands_has_no_ease(contact):
    plan = _plan(contact, 5)
    assert not (plan.after_weight.any() or plan.before_weight.any())
    assert np.array_equal(plan.covered, contact)


@pytest.mark.parametrize("seed", range(4))
def test_the_eased_turns_are_0_1_s_to_rounding(seed):
    contact = random_contacts(seed)
    rng = np.random.default_rng(seed)
    per_frame = rng.normal(size=(contact.size, 3))
    edge_turns = rng.normal(size=(contact.size, 3))
    plan = _plan(contact, 6)
    off = np.flatnonzero(plan.covered & ~contact)
    new = _eased_turns(plan, off, lambda edges, near: edge_turns[edges] + per_frame[near])
    old = reference_eased_turns(contact, 6, off, lambda edge, near: edge_turns[edge] + per_frame[near])
    assert np.allclose(new, old, rtol=0, atol=1e-15)
    assert np.any(new != 0.0)


def test_the_plan_of_a_long_walk_grows_with_its_frames_not_its_runs():
    frame_count = 1_000_000
    contact = (np.arange(frame_count) % 60) < 35  # 16,667 steps of one foot
    plan = _plan(contact, 24)
    held = sum(getattr(plan, name).nbytes for name in ("after", "after_weight", "before", "before_weight", "on_run"))
    assert len(plan.runs) == 16_667
    assert held <= 40 * frame_count  # the matrix would hold 8 * 16,667 bytes a frame
