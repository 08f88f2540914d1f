"""Facing: the blend takes the base clip's heading, whatever way the other clip walks."""

import numpy as np
import pytest

from conftest import mocap_files
from helpers import max_rotation_difference_deg
from pca_blend.core.rotations.euler import euler_to_matrix, matrix_to_euler
from pca_blend.core.method.blend import BlendSettings, blend_clips
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.rotations.facing import heading_matrices

RECIPES = ("eq9", "eq10", "eq11", "eq12", "eq13")


def turned(clip, degrees):
    """The clip turned about the vertical (file Y) axis: root orientation and root path."""
    skeleton = clip.skeleton
    root = skeleton.joints[0]
    columns = skeleton.channel_columns(0)
    rotation = [c for c, ch in zip(columns, root.channels) if ch.endswith("rotation")]
    position = {ch[0]: c for c, ch in zip(columns, root.channels) if ch.endswith("position")}
    turn = heading_matrices(np.full(clip.frame_count, np.radians(degrees)))
    motion = clip.motion.copy()
    motion[:, rotation] = matrix_to_euler(turn @ euler_to_matrix(motion[:, rotation], root.rotation_order),
                                          root.rotation_order)
    xyz = np.stack([motion[:, position[a]] for a in "XYZ"], axis=1)
    xyz = np.einsum("fij,fj->fi", turn, xyz)
    for index, axis in enumerate("XYZ"):
        motion[:, position[axis]] = xyz[:, index]
    return clip.with_motion(motion)


def pairs():
    files = {p.name: p for p in mocap_files()}
    chosen = [("walk_a", "sample_bvh/walk_a.bvh", "sample_bvh/walk_b.bvh")]
    for a, b in (("131_01.bvh", "131_02.bvh"), ("142_05_EDIT_LOOP.bvh", "142_08_EDIT_LOOP.bvh")):
        if a in files and b in files:
            chosen.append((a, str(files[a]), str(files[b])))
    return [pytest.param(a, b, id=name) for name, a, b in chosen]


@pytest.mark.parametrize("recipe", RECIPES)
@pytest.mark.parametrize("path_a, path_b", pairs())
def test_turning_the_other_clip_90_degrees_changes_the_result_by_at_most_a_hundredth_degree(path_a, path_b,
                                                                                            recipe):
    a, b = read_bvh(path_a), read_bvh(path_b)
    settings = BlendSettings(recipe=recipe, n_components=3)
    straight = blend_clips(a, b, settings).clip
    across = blend_clips(turned(a, 90.0), b, settings).clip
    assert max_rotation_difference_deg(straight, across) <= 0.01
    np.testing.assert_allclose(straight.motion[:, :3], across.motion[:, :3], atol=1e-9)


@pytest.mark.parametrize("path_a, path_b", pairs())
def test_turning_the_base_clip_turns_the_result_with_it(path_a, path_b):
    a, b = read_bvh(path_a), read_bvh(path_b)
    settings = BlendSettings(recipe="eq11", n_components=3)
    straight = blend_clips(a, b, settings).clip
    base_turned = blend_clips(a, turned(b, 90.0), settings).clip
    assert max_rotation_difference_deg(turned(straight, 90.0), base_turned) <= 0.01


def test_without_facing_alignment_eq9_in_euler_channels_adds_the_shared_heading_twice_and_in_the_tangent_space_once():
    a, b = read_bvh("sample_bvh/walk_a.bvh"), read_bvh("sample_bvh/walk_b.bvh")
    a, b = turned(a, 40.0), turned(b, 40.0)
    literal = blend_clips(a, b, BlendSettings(recipe="eq9", n_components=0, align_facing=False, space="euler",
                                              clamp_deg=None)).clip
    aligned = blend_clips(a, b, BlendSettings(recipe="eq9", n_components=0, space="euler", clamp_deg=None)).clip
    # Rows of the tangent space are rotations relative to the shared mean: A + B adds both
    # clips' departures from it, so the mean pose (and the heading it holds) counts once.
    tangent = blend_clips(a, b, BlendSettings(recipe="eq9", n_components=0, align_facing=False, clamp_deg=None)).clip
    from pca_blend.core.rotations.facing import heading_angles

    def heading(clip):
        root = clip.skeleton.joints[0]
        columns = [c for c, ch in zip(clip.skeleton.channel_columns(0), root.channels) if ch.endswith("rotation")]
        return np.degrees(heading_angles(euler_to_matrix(clip.motion[:, columns], root.rotation_order)))

    assert np.median(heading(aligned)) == pytest.approx(np.median(heading(b)), abs=1.0)
    assert np.median(heading(literal)) == pytest.approx(2 * np.median(heading(b)), abs=5.0)
    assert np.median(heading(tangent)) == pytest.approx(np.median(heading(b)), abs=5.0)
