"""Actions across Blender versions: the one module that knows about slotted actions.

4.2 has legacy actions (``Action.fcurves``); 4.4 and 4.5 have slots, layers, strips and
channelbags; 5.0 removed ``Action.fcurves``. Everything else in pca_blend reads and writes
F-curves through the functions here.

bpy 4.5 and 5.0 (not 4.2, not 5.3) crash (segmentation fault) when an armature object has no
pose yet (made with ``bpy.data.objects.new`` and never evaluated: ``obj.pose`` is None) and
its slot users are looked up: ``ActionSlot.users()``, or changing its assigned action or
slot once it has one. The functions here find an object's slot without ``users()`` and give
such an armature its pose (a view layer update) before changing what it plays.
"""

from __future__ import annotations

import re
from typing import Callable, Iterable

import bpy
from bpy_extras import anim_utils

SLOT_NAME = "Slot"  # the name Blender's BVH importer gives its slot, so actions can be swapped
_OBJECT_TARGETS = ("OBJECT", "UNSPECIFIED")  # slots an object may use
_BONE_PATH = re.compile(r'pose\.bones\["((?:[^"\\]|\\.)*)"\]')  # the name, escaped as Blender writes it

FCurveMaker = Callable[[str, int, str], bpy.types.FCurve]


def is_slotted() -> bool:
    """True where actions have slots (Blender 4.4 and newer)."""
    return "slots" in bpy.types.Action.bl_rna.properties


def assigned_action(obj: bpy.types.Object) -> bpy.types.Action | None:
    anim = obj.animation_data
    return anim.action if anim is not None else None


def assigned_slot(obj: bpy.types.Object):
    """The slot the object plays its assigned action with (None on 4.2 or without one)."""
    anim = obj.animation_data
    return anim.action_slot if anim is not None and is_slotted() else None


def _channelbag_for(action: bpy.types.Action, slot, ensure: bool):
    """The channelbag of (action, slot) on slotted Blender, made if `ensure`."""
    if slot is None:
        return None
    if not ensure:
        return anim_utils.action_get_channelbag_for_slot(action, slot)
    if hasattr(anim_utils, "action_ensure_channelbag_for_slot"):  # 5.0
        return anim_utils.action_ensure_channelbag_for_slot(action, slot)
    layer = action.layers[0] if action.layers else action.layers.new("Layer")
    strip = layer.strips[0] if layer.strips else layer.strips.new(type='KEYFRAME')
    return strip.channelbag(slot, ensure=True)


def _channelbag(obj: bpy.types.Object, ensure: bool):
    """The channelbag of the object's assigned action and slot (slotted Blender only)."""
    return _channelbag_for(obj.animation_data.action, obj.animation_data.action_slot, ensure)


def action_fcurves(action: bpy.types.Action, slot=None) -> list[bpy.types.FCurve]:
    """The action's F-curves for one slot (every curve on 4.2, where there are no slots)."""
    if not is_slotted():
        return list(action.fcurves)
    channelbag = _channelbag_for(action, slot, ensure=False)
    return list(channelbag.fcurves) if channelbag is not None else []


def fcurves_of(obj: bpy.types.Object) -> list[bpy.types.FCurve]:
    """F-curves that animate the object: its action's curves for its slot (or all, on 4.2)."""
    action = assigned_action(obj)
    return [] if action is None else action_fcurves(action, assigned_slot(obj))


def bone_names_keyed(curves: Iterable[bpy.types.FCurve]) -> set[str]:
    """Names of the pose bones the curves animate (``pose.bones["name"]...`` data paths)."""
    names = set()
    for curve in curves:
        found = _BONE_PATH.match(curve.data_path)
        if found:
            names.add(re.sub(r"\\(.)", r"\1", found.group(1)))
    return names


def _fits_bones(curves: list[bpy.types.FCurve], obj: bpy.types.Object) -> int:
    """How many bones of the armature the curves key, or 0 if they key a bone it lacks."""
    keyed = bone_names_keyed(curves)
    return len(keyed) if keyed and keyed <= set(obj.data.bones.keys()) else 0


def slot_for(obj: bpy.types.Object, action: bpy.types.Action):
    """The slot of `action` that animates `obj`, or None (always None on 4.2).

    In order: the slot the object plays the action with (assigned, or in an NLA strip); the
    slot named for the object; else the object slot whose curves key the most of the
    armature's bones and no bone it lacks.
    """
    if not is_slotted():
        return None
    anim = obj.animation_data
    if anim is not None:
        if anim.action == action and anim.action_slot is not None:
            return anim.action_slot
        for track in anim.nla_tracks:
            for strip in track.strips:
                if strip.action == action and strip.action_slot is not None:
                    return strip.action_slot
    candidates = [slot for slot in action.slots if slot.target_id_type in _OBJECT_TARGETS]
    for slot in candidates:
        if slot.identifier == "OB" + obj.name:
            return slot
    if obj.type != 'ARMATURE':
        return None
    scored = [(_fits_bones(action_fcurves(action, slot), obj), index) for index, slot in enumerate(candidates)]
    best = max(scored, default=(0, -1))
    return candidates[best[1]] if best[0] > 0 else None


def animates(obj: bpy.types.Object, action: bpy.types.Action) -> bool:
    """Does the action animate the armature? Slot-aware on 4.4+ (`slot_for`); on 4.2 the object
    plays it (assigned or in an NLA strip), or its curves key the armature's bones and no other."""
    if is_slotted():
        return slot_for(obj, action) is not None
    anim = obj.animation_data
    if anim is not None and (anim.action == action
                             or any(s.action == action for t in anim.nla_tracks for s in t.strips)):
        return True
    return obj.type == 'ARMATURE' and _fits_bones(list(action.fcurves), obj) > 0


def actions_of(obj: bpy.types.Object) -> list[bpy.types.Action]:
    """Every action in the file that animates the armature (`animates`), by name."""
    return sorted((action for action in bpy.data.actions if animates(obj, action)), key=lambda a: a.name)


def ensure_slot(obj: bpy.types.Object, action: bpy.types.Action):
    """The action's slot for the object (`slot_for`), made (named after it) if it has none;
    None on 4.2. The object's assigned action and slot are left as they are."""
    if not is_slotted():
        return None
    return slot_for(obj, action) or action.slots.new(id_type='OBJECT', name=obj.name)


def _ensure_pose(obj: bpy.types.Object) -> None:
    """Give an armature that was never evaluated its pose (see the module note)."""
    if obj.type == 'ARMATURE' and obj.pose is None:
        bpy.context.view_layer.update()


def assign(obj: bpy.types.Object, action: bpy.types.Action, slot=None) -> None:
    """Make the object play `action` (with `slot` on 4.4+: default its `ensure_slot`)."""
    _ensure_pose(obj)
    anim = obj.animation_data or obj.animation_data_create()
    if anim.action != action:
        anim.action = action
    if is_slotted():
        slot = slot or ensure_slot(obj, action)
        if anim.action_slot is None or anim.action_slot.handle != slot.handle:
            anim.action_slot = slot


def assign_new_action(obj: bpy.types.Object, name: str) -> bpy.types.Action:
    """Create an empty action named `name` and assign it (and a slot for it) to the object."""
    _ensure_pose(obj)
    anim = obj.animation_data or obj.animation_data_create()
    action = bpy.data.actions.new(name)
    anim.action = action
    if is_slotted():
        slot = action.slots.new(id_type='OBJECT', name=SLOT_NAME)
        anim.action_slot = slot  # a new slot is not picked up by itself
        _channelbag(obj, ensure=True)
    return action


def push_to_nla(obj: bpy.types.Object, action: bpy.types.Action, slot, track_name: str,
                start_frame: float) -> bpy.types.NlaStrip:
    """A new NLA track on top of the object's, holding one strip that plays (action, slot)
    from `start_frame`; the object's assigned action and other tracks are left as they are."""
    _ensure_pose(obj)
    anim = obj.animation_data or obj.animation_data_create()
    track = anim.nla_tracks.new()
    track.name = track_name
    strip = track.strips.new(track_name, int(round(start_frame)), action)
    if is_slotted() and slot is not None and (strip.action_slot is None or strip.action_slot.handle != slot.handle):
        strip.action_slot = slot
    return strip


def clear_fcurves(obj: bpy.types.Object) -> None:
    """Remove every F-curve of the object's assigned action (for its slot), keeping the action."""
    action = assigned_action(obj)
    if action is not None:
        remove_fcurves(action, assigned_slot(obj))


def remove_fcurves(action: bpy.types.Action, slot=None, data_paths: set[str] | None = None) -> None:
    """Remove the action's F-curves for the slot (all of them, or those on `data_paths`)."""
    if is_slotted():
        channelbag = _channelbag_for(action, slot, ensure=False)
        curves = channelbag.fcurves if channelbag is not None else None
    else:
        curves = action.fcurves
    if curves is None:
        return
    for curve in list(curves):
        if data_paths is None or curve.data_path in data_paths:
            curves.remove(curve)


def curve_maker(action: bpy.types.Action, slot=None) -> FCurveMaker:
    """A function making new F-curves on (action, slot), each in a named group.

    The channelbag (or the legacy action) is looked up once, so baking many curves stays cheap.
    """
    if not is_slotted():
        def make_legacy(data_path: str, index: int, group_name: str) -> bpy.types.FCurve:
            return action.fcurves.new(data_path, index=index, action_group=group_name)
        return make_legacy

    channelbag = _channelbag_for(action, slot, ensure=True)
    takes_group = "group_name" in channelbag.fcurves.bl_rna.functions["new"].parameters

    def make(data_path: str, index: int, group_name: str) -> bpy.types.FCurve:
        if takes_group:
            return channelbag.fcurves.new(data_path, index=index, group_name=group_name)
        # 4.4/4.5: no group_name; make the group and set it
        fcurve = channelbag.fcurves.new(data_path, index=index)
        fcurve.group = channelbag.groups.get(group_name) or channelbag.groups.new(group_name)
        return fcurve
    return make


def fcurve_maker(obj: bpy.types.Object) -> FCurveMaker:
    """A function making new F-curves on the object's assigned action (and slot)."""
    return curve_maker(assigned_action(obj), assigned_slot(obj) if is_slotted() else None)


def new_fcurve(obj: bpy.types.Object, data_path: str, index: int, group_name: str) -> bpy.types.FCurve:
    """A new F-curve on the object's assigned action, in the group `group_name`."""
    return fcurve_maker(obj)(data_path, index, group_name)
