"""The figures' rotation work: each set of rows decoded once, and few clip-long arrays at a time."""

import gc
import weakref

import numpy as np
import pytest

from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.method.blend import BlendSettings, blend_clips
from pca_blend.core.method.figures import blend_figures


@pytest.fixture(scope="module")
def walks():
    return read_bvh("sample_bvh/walk_a.bvh"), read_bvh("sample_bvh/walk_b.bvh")


def _watched_decodes(monkeypatch, space):
    """Wrap the space's decode_rotations: the rows it was given, and at each call how many of
    its earlier results were still held (the new one counted)."""
    decode = space.decode_rotations
    given, results, held = [], [], []

    def watched(rows):
        gc.collect()
        held.append(1 + sum(ref() is not None for ref in results))
        given.append(id(rows))
        rotations = decode(rows)
        results.append(weakref.ref(rotations))
        return rotations

    monkeypatch.setattr(space, "decode_rotations", watched)
    return given, held


@pytest.mark.parametrize("space", ["tangent", "euler"])
def test_figures_decode_each_set_of_rows_once_and_hold_at_most_three(monkeypatch, walks, space):
    result = blend_clips(*walks, BlendSettings(space=space))
    expected = blend_figures(result)
    given, held = _watched_decodes(monkeypatch, result.pair.space)
    figures = blend_figures(result)
    assert len(given) == len(set(given))  # A's and B's every frame, on the base's frames, the raw rows
    assert max(held) <= 3
    assert figures == expected


def test_figures_of_a_result_without_clean_up_reuse_the_raw_rotations(walks):
    result = blend_clips(*walks, BlendSettings(foot_lock=False, clamp_deg=None))
    assert result.clip is result.raw_clip
    figures = blend_figures(result)
    assert figures["pops"] == figures["raw_pops"] and figures["hinges"] == figures["raw_hinges"]
    assert figures["geodesic_to_a_deg"] == figures["raw"]["geodesic_to_a_deg"]
    assert np.isfinite(figures["geodesic_a_to_b_deg"])


def test_space_rms_squares_in_place_with_the_same_bits_as_the_formula():
    from pca_blend.core.method.figures import _rms_deg

    rng = np.random.default_rng(3)
    rows, other = rng.normal(size=(500, 12)), rng.normal(size=(500, 12))
    kept = rows.copy(), other.copy()
    expected = float(np.degrees(np.sqrt(np.mean((rows - other) ** 2))))
    assert _rms_deg(rows, other) == expected
    assert np.array_equal(rows, kept[0]) and np.array_equal(other, kept[1])  # the inputs are left as they were
