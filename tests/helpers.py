"""What the tests share: keys of actions, NLA state, the panel drawn, the Fox, rotation differences of two clips."""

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


def action_keys(actions) -> dict:
    """Every key of the actions, by action, slot and curve, as Blender stores them."""
    from pca_blend.blender import compat

    keys = {}
    for action in actions:
        for slot in (list(action.slots) if compat.is_slotted() else [None]):
            for curve in compat.action_fcurves(action, slot):
                co = np.empty(2 * len(curve.keyframe_points), dtype=np.float32)
                curve.keyframe_points.foreach_get("co", co)
                keys[(action.name, getattr(slot, "identifier", ""), curve.data_path, curve.array_index)] = co
    return keys


def nla_state(obj) -> list:
    """The object's NLA tracks: name, mute, solo and strips (name, action, range)."""
    anim = obj.animation_data
    if anim is None:
        return []
    return [(track.name, track.mute, track.is_solo,
             [(strip.name, strip.action.name, strip.frame_start, strip.frame_end) for strip in track.strips])
            for track in anim.nla_tracks]


class PanelLayout:
    """A stand-in for UILayout that records what the panel draws."""

    def __init__(self, log):
        self.log = log

    def __getattr__(self, name):
        def record(*args, **kwargs):
            self.log.append((name, args, kwargs))
            return PanelLayout(self.log)
        return record


def draw_panel(bpy) -> list:
    """What the sidebar panel draws, as (method, args, kwargs) calls on its layout."""
    import types

    from pca_blend.blender.panel import PCABLEND_PT_main

    log = []
    # draw() only uses self.layout; a real Panel cannot be made outside a region.
    PCABLEND_PT_main.draw(types.SimpleNamespace(layout=PanelLayout(log)), bpy.context)
    return log


def import_fox(bpy, rigs):
    """The Fox (../shared/rigs) imported with Blender's glTF importer; skips where it is missing."""
    import pytest

    path = rigs / "Fox.glb"
    if not path.is_file():
        pytest.skip(f"{path} is missing")
    bpy.ops.import_scene.gltf(filepath=str(path))
    return bpy.data.objects["root"]


def fox_action(bpy, name):
    """The glTF importer names actions after the animation (4.2 adds the object: 'Walk_root')."""
    return next(a for a in bpy.data.actions if a.name in (name, f"{name}_root"))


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
