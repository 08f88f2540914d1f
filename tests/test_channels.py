"""Blender's importer in, the file's own Euler channels out, and back again by baking."""

import numpy as np
import pytest

from conftest import mocap_files, sample_files
from helpers import fcurve_keys
from pca_blend.core.rotations.euler import euler_to_matrix
from pca_blend.core.rotations.so3 import geodesic_angle
from pca_blend.core.io.bvh import read_bvh

pytestmark = pytest.mark.blender

EXTRACTION_TOLERANCE_DEG = 0.05  # Blender keeps keys in float32 and nudges zero-length bones
# Blender 4.2's importer decomposes each bone-space rotation into Euler angles in single
# precision. Within a tenth of a degree of gimbal lock (its middle angle at ±90°) that alone
# loses up to about 0.1° (0.103° on a CMU 131_02 thumb); 4.5 and newer stay within 0.043° on
# the same keys. So on 4.2 only, such keys are held to this instead:
GIMBAL_KEY_TOLERANCE_DEG = 0.25
GIMBAL_KEY_COS = 2e-3  # |cos(middle angle)| below this: within 0.11° of gimbal lock
BAKE_TOLERANCE_DEG = 0.001


def _files():
    return [pytest.param(p, id=p.name) for p in sample_files() + mocap_files()]


def _rotation_errors_deg(clip_a, clip_b):
    """Per joint with rotations: (F,) geodesic angle in degrees between the clips' local rotations."""
    errors = {}
    for index, joint in enumerate(clip_a.skeleton.joints):
        if not joint.rotation_order:
            continue
        columns = [c for c, ch in zip(clip_a.skeleton.channel_columns(index), joint.channels)
                   if ch.endswith("rotation")]
        ra = euler_to_matrix(clip_a.motion[:, columns], joint.rotation_order)
        rb = euler_to_matrix(clip_b.motion[:, columns], joint.rotation_order)
        errors[joint.name] = np.degrees(geodesic_angle(ra, rb))
    return errors


def _euler_errors_deg(expected, actual, middle_limit_deg, skip=None):
    """Worst wrapped Euler difference (degrees) where the expected middle angle is within the
    limit, and how many frames were compared; `skip(joint_name)` may give frames to leave out."""
    worst = 0.0
    checked = 0
    for index, joint in enumerate(expected.skeleton.joints):
        if not joint.rotation_order:
            continue
        columns = [c for c, ch in zip(expected.skeleton.channel_columns(index), joint.channels)
                   if ch.endswith("rotation")]
        want = np.degrees(expected.motion[:, columns])
        got = np.degrees(actual.motion[:, columns])
        middle = (want[:, 1] + 180.0) % 360.0 - 180.0
        inside = np.abs(middle) < middle_limit_deg
        if skip is not None:
            inside &= ~skip(joint.name)
        difference = (got - want + 180.0) % 360.0 - 180.0
        if inside.any():
            worst = max(worst, float(np.abs(difference[inside]).max()))
            checked += int(inside.sum())
    return worst, checked


def _import(context, path):
    from pca_blend.blender import pipeline

    obj = pipeline.import_bvh(context, str(path))
    return obj, pipeline.extract_clip(obj)


def _gimbal_allowance(bpy) -> bool:
    """Does this Blender's importer get the gimbal-lock allowance? Only 4.2's (see above)."""
    return bpy.app.version < (4, 3)


def _gimbal_keys(obj, joint_name, frame_count):
    """(F,) True where the importer's own Euler key for the bone sits at gimbal lock, on
    Blender 4.2; all False on newer versions, which hold every key to the full tolerance."""
    import bpy

    from pca_blend.blender import compat

    if not _gimbal_allowance(bpy):
        return np.zeros(frame_count, dtype=bool)
    pose_bone = obj.pose.bones[joint_name]
    values = np.zeros((frame_count, 3))
    for curve in compat.fcurves_of(obj):
        if curve.data_path == f'pose.bones["{joint_name}"].rotation_euler':
            co = np.empty(2 * len(curve.keyframe_points), dtype=np.float32)
            curve.keyframe_points.foreach_get("co", co)
            values[:, curve.array_index] = co[1::2]
    middle_axis = "XYZ".index(pose_bone.rotation_mode[1])
    return np.abs(np.cos(values[:, middle_axis])) < GIMBAL_KEY_COS


@pytest.mark.parametrize("path", _files())
def test_extracted_rotations_match_the_file_on_every_joint_and_frame(empty_blender, path):
    expected = read_bvh(path)
    obj, extracted = _import(empty_blender.context, path)
    assert extracted.frame_count == expected.frame_count
    errors = _rotation_errors_deg(expected, extracted)
    gimbal_key_count = 0
    for name, error in errors.items():
        at_gimbal = _gimbal_keys(obj, name, expected.frame_count)
        gimbal_key_count += int(at_gimbal.sum())
        assert error[~at_gimbal].max(initial=0.0) < EXTRACTION_TOLERANCE_DEG, name
        assert error[at_gimbal].max(initial=0.0) < GIMBAL_KEY_TOLERANCE_DEG, name
    if _gimbal_allowance(empty_blender):
        assert gimbal_key_count <= 0.005 * expected.frame_count * len(errors)  # rare, not a loophole
        if path in sample_files():
            assert gimbal_key_count == 0  # the samples hold every key to 0.05°, as the issue asks


@pytest.mark.parametrize("path", _files())
def test_extracted_euler_values_match_the_file_modulo_360(empty_blender, path):
    expected = read_bvh(path)
    obj, extracted = _import(empty_blender.context, path)
    # On Blender 4.2, keys at gimbal lock on Blender's side are held to their own tolerance above.
    worst, checked = _euler_errors_deg(expected, extracted, middle_limit_deg=90.0,
                                       skip=lambda name: _gimbal_keys(obj, name, expected.frame_count))
    assert checked > 0
    assert worst < EXTRACTION_TOLERANCE_DEG


@pytest.mark.parametrize("path", _files())
def test_extracted_positions_match_the_file(empty_blender, path):
    expected = read_bvh(path)
    _, extracted = _import(empty_blender.context, path)
    columns = expected.skeleton.position_columns()
    scale = max(1.0, float(np.abs(expected.motion[:, columns]).max()))
    np.testing.assert_allclose(extracted.motion[:, columns], expected.motion[:, columns], atol=1e-5 * scale)


def _perturbed(clip, seed=3):
    """The clip with every rotation channel moved by a smooth, sizeable offset."""
    rng = np.random.default_rng(seed)
    columns = clip.skeleton.rotation_columns()
    phase = np.linspace(0.0, 2.0 * np.pi, clip.frame_count)[:, None]
    offsets = rng.uniform(-0.6, 0.6, columns.size) * np.sin(phase + rng.uniform(0, 6, columns.size))
    return clip.with_rotations(clip.rotations + offsets)


@pytest.mark.parametrize("path", _files())
def test_bake_then_extract_gives_back_the_numpy_clip(empty_blender, path):
    from pca_blend.blender import pipeline

    obj, extracted = _import(empty_blender.context, path)
    wanted = _perturbed(extracted).with_motion(_perturbed(extracted).motion, name="baked")
    baked = pipeline.bake_result(empty_blender.context, obj, wanted)
    again = pipeline.extract_clip(baked)

    errors = _rotation_errors_deg(wanted, again)
    worst_joint = max(errors, key=lambda name: errors[name].max())
    assert errors[worst_joint].max() < BAKE_TOLERANCE_DEG, worst_joint
    worst, checked = _euler_errors_deg(wanted, again, middle_limit_deg=85.0)
    assert checked > 0
    assert worst < BAKE_TOLERANCE_DEG
    columns = wanted.skeleton.position_columns()
    scale = max(1.0, float(np.abs(wanted.motion[:, columns]).max()))
    np.testing.assert_allclose(again.motion[:, columns], wanted.motion[:, columns], atol=1e-5 * scale)


def test_bake_leaves_the_source_action_untouched(empty_blender, samples_or_mocap):
    from pca_blend.blender import compat, pipeline

    obj, extracted = _import(empty_blender.context, samples_or_mocap)
    action = compat.assigned_action(obj)
    before = fcurve_keys(obj)
    pipeline.bake_result(empty_blender.context, obj, _perturbed(extracted).with_motion(
        _perturbed(extracted).motion, name="other"))
    assert compat.assigned_action(obj) == action
    after = fcurve_keys(obj)
    assert before.keys() == after.keys()
    for key in before:
        np.testing.assert_array_equal(before[key], after[key])


@pytest.fixture
def samples_or_mocap():
    files = sample_files() + mocap_files()
    if not files:
        pytest.skip("no BVH files available")
    return files[0]


def test_the_bone_space_rotations_are_the_rest_inverse_times_r_times_the_rest():
    from pca_blend.blender.channels import _in_bone_space
    from pca_blend.core.rotations.so3 import exp

    rng = np.random.default_rng(5)
    rotations = exp(rng.uniform(-3.0, 3.0, (40, 7, 3)))
    rests = exp(rng.uniform(-3.0, 3.0, (7, 3)))
    expected = np.swapaxes(rests, -1, -2) @ rotations @ rests
    per_joint = [rotations[:, g] for g in range(7)]  # strided views, as a clip's carried rotations are
    assert np.abs(_in_bone_space(per_joint, rests) - expected).max() < 1e-15
