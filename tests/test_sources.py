"""Sources: an armature and one of its actions; two actions of one armature make a pair."""

import numpy as np
import pytest

from pca_blend.core.errors import PcaBlendError

pytestmark = pytest.mark.blender


@pytest.fixture
def imported(scene, samples, bpy_module):
    from pca_blend.blender import pipeline

    return pipeline.import_bvh_pair(bpy_module.context, str(samples[0]), str(samples[1]))


def test_bvh_imports_read_as_their_files(imported, samples):
    from pca_blend.blender.sources import Source, read_sources
    from pca_blend.core.io.bvh import read_bvh
    from helpers import max_rotation_difference_deg

    read = read_sources(Source(imported[0]), Source(imported[1]))
    for clip, path in ((read.clip_a, samples[0]), (read.clip_b, samples[1])):
        own = read_bvh(path)
        assert clip.name == own.name and clip.frame_count == own.frame_count
        assert max_rotation_difference_deg(clip, own) < 0.05
    assert read.unanimated_a == () and read.notes == ()


def test_the_same_action_of_one_armature_twice_is_refused(imported):
    from pca_blend.blender.sources import Source, read_sources

    with pytest.raises(PcaBlendError, match="same action"):
        read_sources(Source(imported[0]), Source(imported[0]))


def test_two_actions_of_one_armature_make_a_pair(imported, bpy_module):
    from pca_blend.blender import compat
    from pca_blend.blender.sources import Source, read_sources

    obj = imported[0]
    own = compat.assigned_action(obj)
    other = own.copy()
    other.name = "walk_a_copy"
    read = read_sources(Source(obj, own), Source(obj, other))
    np.testing.assert_array_equal(read.clip_a.motion, read.clip_b.motion)
    assert read.clip_b.name == "walk_a_copy"
