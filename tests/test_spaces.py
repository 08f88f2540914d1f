"""Rotation spaces: the tangent space (the default) and the Euler channels, their identities, an
independent implementation of the tangent rule, and a skeleton near gimbal lock."""

import numpy as np
import pytest

from conftest import SAMPLE_DIR
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.method.blend import BlendSettings, analyze_pair, blend_clips
from pca_blend.core.method.figures import blend_figures
from pca_blend.core.method.pair import prepare_pair
from helpers import joint_positions
from pca_blend.core.rotations.euler import axis_rotation, euler_to_matrix
from pca_blend.core.rotations.so3 import geodesic_angle
from variants import gimbal_frame, gimbal_walk, turned, with_joint_frame, with_orders

SPACES = ("tangent", "euler")
RECIPES = ("eq10", "eq11", "eq12", "eq13")


@pytest.fixture(scope="module")
def samples():
    return read_bvh(SAMPLE_DIR / "walk_a.bvh"), read_bvh(SAMPLE_DIR / "walk_b.bvh")


@pytest.fixture(scope="module")
def gimbal(samples):
    frame = gimbal_frame(samples[0])  # one bone frame: the skeleton is the same for both clips
    return tuple(gimbal_walk(clip, frame) for clip in samples)


@pytest.fixture(scope="module", params=["samples", "gimbal"])
def pair(request, samples, gimbal):
    return samples if request.param == "samples" else gimbal


def local_rotations(clip):
    """(F, J, 3, 3) local rotations of the joints with three rotation channels, by name order."""
    names = sorted(j.name for j in clip.skeleton.joints if len(j.rotation_order) == 3)
    out = []
    for name in names:
        index = clip.skeleton.joint_index(name)
        joint = clip.skeleton.joints[index]
        out.append(euler_to_matrix(clip.motion[:, clip.skeleton.joint_rotation_columns(index)], joint.rotation_order))
    return np.stack(out, axis=1)


def largest_angle(clip_x, clip_y) -> float:
    return float(geodesic_angle(local_rotations(clip_x), local_rotations(clip_y)).max())


# --- the awkward skeleton -----------------------------------------------------------------


def test_the_variants_keep_every_joints_world_position(samples):
    walk = samples[0]
    expected = joint_positions(walk)
    np.testing.assert_allclose(joint_positions(with_orders(walk, {"Hips": "ZYX", "Spine": "XYZ"})), expected,
                               atol=1e-9)
    np.testing.assert_allclose(joint_positions(with_joint_frame(walk, "Spine", axis_rotation(1.5, "X"))),
                               expected, atol=1e-9)
    np.testing.assert_allclose(joint_positions(gimbal_walk(walk, gimbal_frame(walk))), joint_positions(turned(walk, 90.0)),
                               atol=1e-9)


def test_the_gimbal_walk_sits_near_gimbal_lock_at_the_root_and_the_spine(gimbal):
    walk = gimbal[0]
    labels = walk.skeleton.channel_labels()
    root_middle = np.degrees(np.abs(walk.motion[:, labels.index("Hips.Yrotation")]))  # ZYX: Y in the middle
    spine_middle = np.degrees(np.abs(walk.motion[:, labels.index("Spine.Xrotation")]))  # ZXY: X in the middle
    assert np.median(root_middle) > 85.0 and np.median(spine_middle) > 80.0


# --- identities, in both spaces ------------------------------------------------------------


@pytest.mark.parametrize("space", SPACES)
@pytest.mark.parametrize("recipe, base, clip", [("eq10", "a", 0), ("eq11", "a", 0), ("eq12", "b", 1),
                                                ("eq13", "b", 1)])
def test_all_k_components_give_the_clip_back(pair, space, recipe, base, clip):
    k = pair[0].skeleton.rotation_columns().size
    result = blend_clips(*pair, BlendSettings(recipe=recipe, n_components=k, base=base, space=space,
                                              foot_lock=False))
    assert largest_angle(result.clip, pair[clip]) < 1e-9


@pytest.mark.parametrize("space", SPACES)
@pytest.mark.parametrize("recipe, base, clip", [("eq11", "b", 1), ("eq13", "a", 0)])
def test_no_components_slide_eq11_to_b_and_eq13_to_a(pair, space, recipe, base, clip):
    result = blend_clips(*pair, BlendSettings(recipe=recipe, n_components=0, base=base, space=space,
                                              foot_lock=False))
    assert largest_angle(result.clip, pair[clip]) < 1e-9


@pytest.mark.parametrize("space", SPACES)
@pytest.mark.parametrize("n", [0, 2, 7])
def test_top_rest_and_mean_rebuild_each_clip_in_rows_and_rotations(pair, space, n):
    prepared = prepare_pair(*pair, space=space)
    analysis = analyze_pair(prepared)
    k = analysis.channel_count
    for rows in (prepared.fit_a, prepared.fit_b):
        assert np.abs(analysis.top(rows, k) - rows).max() < 1e-9
        assert np.abs(analysis.top(rows, 0) - analysis.mean).max() < 1e-12
        rebuilt = analysis.top(rows, n) + analysis.rest(rows, n) - analysis.mean
        assert np.abs(rebuilt - rows).max() < 1e-9
        rotations = prepared.space.decode(rebuilt).rotations
        assert geodesic_angle(rotations, prepared.space.decode(rows).rotations).max() < 1e-9


# --- the tangent rule, implemented again with quaternions ----------------------------------


def _quaternion_multiply(p, q):
    w1, x1, y1, z1 = np.moveaxis(p, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(q, -1, 0)
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], axis=-1)


def _conjugate(q):
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _axis_quaternion(angles, axis):
    q = np.zeros(np.shape(angles) + (4,))
    q[..., 0] = np.cos(np.asarray(angles) / 2)
    q[..., 1 + "XYZ".index(axis)] = np.sin(np.asarray(angles) / 2)
    return q


def _euler_quaternion(angles, order):
    """R = R_order[0] R_order[1] R_order[2], as a quaternion product."""
    q = _axis_quaternion(angles[..., 0], order[0])
    for i in (1, 2):
        q = _quaternion_multiply(q, _axis_quaternion(angles[..., i], order[i]))
    return q


def _quaternion_log(q):
    """Rotation vectors (angle in [0, pi]) of unit quaternions."""
    q = q * np.where(q[..., :1] < 0, -1.0, 1.0)
    vector = q[..., 1:]
    norm = np.linalg.norm(vector, axis=-1, keepdims=True)
    angle = 2 * np.arctan2(norm, q[..., :1])
    return np.where(norm > 1e-15, vector / np.maximum(norm, 1e-300) * angle, 2 * vector)


def _quaternion_exp(v):
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    axis = np.where(angle > 1e-15, v / np.maximum(angle, 1e-300), 0.0)
    return np.concatenate([np.cos(angle / 2), axis * np.sin(angle / 2)], axis=-1)


def _karcher(quaternions):
    """Karcher mean of unit quaternions (N, 4): the largest eigenvector of sum q q^T to start."""
    _, vectors = np.linalg.eigh(np.einsum("ni,nj->ij", quaternions, quaternions))
    mean = vectors[:, -1]
    for _ in range(500):
        step = _quaternion_log(_quaternion_multiply(_conjugate(mean), quaternions)).mean(axis=0)
        mean = _quaternion_multiply(mean, _quaternion_exp(step))
        mean /= np.linalg.norm(mean)
        if np.linalg.norm(step) < 1e-13:
            break
    return mean


def independent_tangent_eq11(clip_a, clip_b, n):
    """eq11 in the tangent space of each joint's Karcher mean, facing aligned by the root's
    twist about +Y, on clips of one frame count and rate (so frames pair one to one)."""
    names = sorted(j.name for j in clip_a.skeleton.joints if len(j.rotation_order) == 3)
    root = clip_a.skeleton.joints[0].name
    quaternions, headings = [], []
    for clip in (clip_a, clip_b):
        per_joint = []
        for name in names:
            index = clip.skeleton.joint_index(name)
            values = clip.motion[:, clip.skeleton.joint_rotation_columns(index)]
            q = _euler_quaternion(values, clip.skeleton.joints[index].rotation_order)
            if name == root:
                heading = 2 * np.arctan2(q[:, 2], q[:, 0])  # twist about +Y
                headings.append(heading)
                q = _quaternion_multiply(_axis_quaternion(-heading, "Y"), q)
            per_joint.append(q)
        quaternions.append(np.stack(per_joint, axis=1))  # (F, J, 4)
    means = [_karcher(np.concatenate([quaternions[0][:, j], quaternions[1][:, j]])) for j in range(len(names))]
    rows = []
    for q in quaternions:
        rows.append(np.concatenate([_quaternion_log(_quaternion_multiply(_conjugate(means[j]), q[:, j]))
                                    for j in range(len(names))], axis=1))
    stacked = np.vstack(rows)
    mean = stacked.mean(axis=0)
    _, _, vt = np.linalg.svd(stacked - mean, full_matrices=False)
    top = vt[:n].T @ vt[:n]
    blended = mean + (rows[0] - mean) @ top + (rows[1] - mean) @ (np.eye(top.shape[0]) - top)
    result = np.stack([_quaternion_multiply(means[j], _quaternion_exp(blended[:, 3 * j:3 * j + 3]))
                       for j in range(len(names))], axis=1)
    root_index = names.index(root)
    result[:, root_index] = _quaternion_multiply(_axis_quaternion(headings[1], "Y"), result[:, root_index])
    return names, result


def _same_frames(clip, frame_count, frame_time):
    """The clip on ``frame_count`` frames at ``frame_time`` (its first frames, the same motion)."""
    return clip.with_motion(clip.motion[:frame_count], frame_time=frame_time)


@pytest.mark.parametrize("n", [2, 5])
def test_the_tangent_blend_matches_an_independent_implementation_to_five_hundredths_of_a_degree(pair, n):
    a, b = pair
    count = min(a.frame_count, b.frame_count)
    a, b = _same_frames(a, count, b.frame_time), _same_frames(b, count, b.frame_time)
    result = blend_clips(a, b, BlendSettings(recipe="eq11", n_components=n, align="resample", foot_lock=False,
                                             clamp_deg=None))
    names, expected = independent_tangent_eq11(a, b, n)
    got = []
    for name in names:
        index = result.clip.skeleton.joint_index(name)
        values = result.clip.motion[:, result.clip.skeleton.joint_rotation_columns(index)]
        got.append(_euler_quaternion(values, result.clip.skeleton.joints[index].rotation_order))
    difference = _quaternion_multiply(_conjugate(np.stack(got, axis=1)), expected)
    angles = np.degrees(np.linalg.norm(_quaternion_log(difference), axis=-1))
    assert angles.max() < 0.05


# --- near gimbal lock ------------------------------------------------------------------------


@pytest.mark.parametrize("recipe", RECIPES)
def test_the_gimbal_pair_blends_without_pops_under_the_defaults(gimbal, recipe):
    figures = blend_figures(blend_clips(*gimbal, BlendSettings(recipe=recipe)))
    assert figures["pops"]["count"] == 0


def test_the_gimbal_pair_blends_in_the_tangent_space_as_the_plain_pair_does(samples, gimbal):
    """Euler order and bone frames do not change the tangent space's σ and its result's motion."""
    plain = blend_clips(*samples, BlendSettings(foot_lock=False))
    awkward = blend_clips(*gimbal, BlendSettings(foot_lock=False))
    assert awkward.n_components == plain.n_components
    np.testing.assert_allclose(awkward.analysis.sigma, plain.analysis.sigma, atol=1e-9)
    plain_positions = joint_positions(turned(plain.clip, 90.0))
    np.testing.assert_allclose(joint_positions(awkward.clip), plain_positions, atol=1e-6)


def test_in_euler_channels_the_gimbal_pair_is_warned_about_by_joint(gimbal):
    # Facing aligned, the root's heading (its middle angle here) is not in the channels.
    result = blend_clips(*gimbal, BlendSettings(space="euler"))
    warned = result.pair.euler_warnings
    assert any("'Spine'" in line for line in warned) and not any("'Hips'" in line for line in warned)
    literal = blend_clips(*gimbal, BlendSettings(space="euler", align_facing=False)).pair.euler_warnings
    assert any("'Hips'" in line for line in literal) and any("'Spine'" in line for line in literal)
    assert all("--space tangent" in line for line in warned)
    assert set(warned) <= set(result.notes)


def test_the_tangent_space_gives_no_euler_warnings(gimbal):
    assert blend_clips(*gimbal, BlendSettings()).pair.euler_warnings == ()


def test_the_report_says_which_space(samples):
    for space in SPACES:
        assert blend_clips(*samples, BlendSettings(space=space, foot_lock=False)).pair.space.name == space


def test_an_unknown_space_is_refused(samples):
    from pca_blend.core.errors import PcaBlendError

    with pytest.raises(PcaBlendError, match="rotation space 'quaternion'"):
        blend_clips(*samples, BlendSettings(space="quaternion"))
