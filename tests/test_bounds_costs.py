"""The searches that were quadratic in the joints, and the K x K products, give what they gave.

Rigs of 2,000 joints made pairwise searches (helper bones, low feet) and dense K x K products
(joint limits in each joint's principal axes) take minutes; their replacements must find
the same answers. Here each is checked against the plain pairwise definition on random
skeletons, the sample walk with extra joints, and the real clips.
"""

from __future__ import annotations

import numpy as np
import pytest

from bounds_rigs import big_rig, many_legs
from conftest import SAMPLE_DIR, mocap_files
from fuzz_generated import random_skeleton
from pca_blend.core.cleanup.limits import BlockBasis, clamp_to_inputs
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.motion import limbs
from pca_blend.core.motion.rest import distance_to_segment


def _pairwise_helpers(shape) -> set[int]:
    """The definition, pair by pair: a side branch all of whose points lie within
    HELPER_TOLERANCE of a sibling's bone, with everything below it."""
    skeleton = shape.skeleton
    helpers = set()
    for parent in range(len(skeleton.joints)):
        siblings = [i for i, joint in enumerate(skeleton.joints) if joint.parent == parent]
        for child in siblings:
            inside = {child} | {j for j in range(len(skeleton.joints)) if child in shape.above[j]}
            points = [point.position for point in shape.points if point.joint in inside]
            for sibling in siblings:
                start, end = shape.positions[parent], shape.positions[sibling]
                length = float(np.linalg.norm(end - start))
                if sibling == child or length == 0.0:
                    continue
                if all(distance_to_segment(p, start, end) <= limbs.HELPER_TOLERANCE * length for p in points):
                    helpers.add(child)
                    break
    return helpers | {j for j in range(len(skeleton.joints)) if helpers & set(shape.above[j])}


def _pairwise_feet(shape, helpers: set[int]) -> list[set[int]]:
    """The definition, pair by pair: low ends grouped when their common ancestor is low (as
    sets of point indices among the low ends)."""
    skeleton = shape.skeleton
    low_share = limbs.LOW_SHARE * shape.height
    ends = [p for p in shape.points if p.end_site or not skeleton.children_of(p.joint)]
    low = [p for p in ends if p.joint not in helpers and shape.level(p.position) <= low_share]
    groups = [{k} for k in range(len(low))]
    for a in range(len(low)):
        for b in range(a + 1, len(low)):
            joint = shape.lca(low[a].joint, low[b].joint)
            if joint >= 0 and shape.level(shape.positions[joint]) <= low_share:
                merged = next(g for g in groups if a in g) | next(g for g in groups if b in g)
                groups = [g for g in groups if not g & merged] + [merged]
    return sorted(groups, key=min), low


def _skeletons():
    rng = np.random.default_rng(12)
    walk = read_bvh(SAMPLE_DIR / "walk_a.bvh")
    found = [random_skeleton(rng, max_joints=60) for _ in range(60)]
    found += [big_rig(walk, 30 + 7 * k, None if k % 2 else 8 + k).skeleton for k in range(8)]
    found += [many_legs(4).skeleton, walk.skeleton]
    found += [read_bvh(path).skeleton for path in mocap_files()]
    return found


@pytest.mark.parametrize("up", [np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])], ids=["y up", "z up"])
def test_helper_bones_and_low_feet_are_those_of_the_pairwise_definition(up):
    for skeleton in _skeletons():
        shape = limbs._Shape(skeleton, up)
        if not shape.height > 0.0:
            continue
        helpers = limbs._helper_joints(shape)
        assert helpers == _pairwise_helpers(shape)
        groups, low = _pairwise_feet(shape, helpers)
        expected = [limbs._lowest(shape, [low[k] for k in sorted(group)]) for group in groups]
        feet = limbs._low_feet(shape, helpers)
        assert [(p.joint, p.end_site) for p in feet] == [(p.joint, p.end_site) for p in expected]


def test_a_block_basis_acts_as_its_dense_matrix():
    rng = np.random.default_rng(1)
    count = 20
    blocks = []
    for columns in (np.array([0, 1, 2]), np.array([7, 4, 9]), np.array([12, 13, 14])):
        axes, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        blocks.append((columns, axes))
    basis = BlockBasis(tuple(blocks))
    dense = basis.dense(count)
    values = rng.normal(size=(30, count))
    np.testing.assert_allclose(basis.coordinates(values), values @ dense, rtol=0, atol=1e-14)
    np.testing.assert_allclose(basis.values(values), values @ dense.T, rtol=0, atol=1e-14)
    a, b = rng.normal(size=(25, count)), rng.normal(size=(20, count))
    by_blocks = clamp_to_inputs(3 * values, a, b, 2.0, basis)
    by_matrix = clamp_to_inputs(3 * values, a, b, 2.0, dense)
    np.testing.assert_allclose(by_blocks.values, by_matrix.values, rtol=0, atol=1e-12)
    assert by_blocks.held == by_matrix.held > 0


def test_forward_kinematics_of_some_joints_is_that_of_all_on_them_and_their_ancestors():
    from pca_blend.core.motion.kinematics import joint_transforms
    from pca_blend.core.motion.roots import ancestors

    walk = big_rig(read_bvh(SAMPLE_DIR / "walk_a.bvh"), 80, 30)
    wanted = [walk.skeleton.joint_index("LeftFoot"), walk.skeleton.joint_index("Extra0020"), None]
    positions, orientations = joint_transforms(walk)
    some_positions, some_orientations = joint_transforms(walk, wanted)
    done = {j for j in wanted if j is not None}
    done |= {a for j in list(done) for a in ancestors(walk.skeleton, j)}
    assert len(done) == 21 + 4 + 3  # Extra0020 and the 20 links above it, Head to Hips, LeftUpLeg to LeftFoot
    for index in range(len(walk.skeleton.joints)):
        if index in done:
            np.testing.assert_array_equal(some_positions[:, index], positions[:, index])
            np.testing.assert_array_equal(some_orientations[:, index], orientations[:, index])
        else:
            assert np.isnan(some_positions[:, index]).all() and np.isnan(some_orientations[:, index]).all()
