"""Measures the tests share: keys of an armature's action, rotation differences of two clips."""

import numpy as np

from pca_blend.core.rotations.euler import euler_to_matrix
from pca_blend.core.rotations.so3 import geodesic_angle


def fcurve_keys(obj) -> dict:
    """(data path, index) -> the keys' (frame, value) pairs of the object's action, as Blender stores them."""
    from pca_blend.blender import compat

    keys = {}
    for curve in compat.fcurves_of(obj):
        co = np.empty(2 * len(curve.keyframe_points), dtype=np.float32)
        curve.keyframe_points.foreach_get("co", co)
        keys[(curve.data_path, curve.array_index)] = co
    return keys


def same_keys(before: dict, after: dict) -> bool:
    return before.keys() == after.keys() and all(np.array_equal(before[k], after[k]) for k in before)


def max_rotation_difference_deg(clip_x, clip_y) -> float:
    """Largest angle (degrees) between the clips' local joint rotations, over joints and frames."""
    worst = 0.0
    for index, joint in enumerate(clip_x.skeleton.joints):
        if len(joint.rotation_order) != 3:
            continue
        columns = [c for c, ch in zip(clip_x.skeleton.channel_columns(index), joint.channels)
                   if ch.endswith("rotation")]
        rx = euler_to_matrix(clip_x.motion[:, columns], joint.rotation_order)
        ry = euler_to_matrix(clip_y.motion[:, columns], joint.rotation_order)
        worst = max(worst, float(np.degrees(geodesic_angle(rx, ry)).max()))
    return worst


def joint_positions(clip):
    """(F, J, 3) global position of every joint, joints in skeleton order."""
    from pca_blend.core.motion.kinematics import joint_transforms

    return joint_transforms(clip)[0]


def end_site_positions(clip):
    """Global End Site positions (F, 3), keyed by the index of the joint that carries each."""
    from pca_blend.core.motion.kinematics import joint_transforms

    positions, orientations = joint_transforms(clip)
    return {
        index: positions[:, index]
        + np.einsum("fij,j->fi", orientations[:, index], np.asarray(joint.end_site, dtype=float))
        for index, joint in enumerate(clip.skeleton.joints)
        if joint.end_site is not None
    }


def joint_rotations(clip, index):
    """(F, 3, 3) one joint's local rotations from its Euler channels (its own file order)."""
    return euler_to_matrix(clip.motion[:, clip.skeleton.joint_rotation_columns(index)],
                           clip.skeleton.joints[index].rotation_order)


def max_rotation_difference_by_name_deg(clip_x, clip_y) -> float:
    """Largest angle (degrees) between the local rotations of the joints the clips share by
    name (each read in its own Euler order), over joints and frames; the frame counts must agree."""
    assert clip_x.frame_count == clip_y.frame_count, (clip_x.frame_count, clip_y.frame_count)
    names_y = clip_y.skeleton.joint_names
    shared = [name for name in clip_x.skeleton.joint_names if name in names_y]
    assert shared, "the clips share no joint"
    worst = 0.0
    for name in shared:
        ix, iy = clip_x.skeleton.joint_index(name), clip_y.skeleton.joint_index(name)
        if len(clip_x.skeleton.joints[ix].rotation_order) != 3 or len(clip_y.skeleton.joints[iy].rotation_order) != 3:
            continue
        angles = geodesic_angle(joint_rotations(clip_x, ix), joint_rotations(clip_y, iy))
        worst = max(worst, float(np.degrees(angles).max()))
    return worst
