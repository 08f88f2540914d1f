"""Actions across Blender versions: the one module that knows about slotted actions.

4.2 has legacy actions (``Action.fcurves``); 4.4 and 4.5 have slots, layers, strips and
channelbags; 5.0 removed ``Action.fcurves``. Everything else in pca_blend reads and writes
F-curves through the functions here.
"""

from __future__ import annotations

from typing import Callable

import bpy
from bpy_extras import anim_utils

SLOT_NAME = "Slot"  # the name Blender's BVH importer gives its slot, so actions can be swapped


def is_slotted() -> bool:
    """True where actions have slots (Blender 4.4 and newer)."""
    return "slots" in bpy.types.Action.bl_rna.properties


def assigned_action(obj: bpy.types.Object) -> bpy.types.Action | None:
    anim = obj.animation_data
    return anim.action if anim is not None else None


def _channelbag(obj: bpy.types.Object, ensure: bool):
    """The channelbag of the object's assigned action and slot (slotted Blender only)."""
    anim = obj.animation_data
    action, slot = anim.action, anim.action_slot
    if slot is None:
        return None
    if ensure:
        if hasattr(anim_utils, "action_ensure_channelbag_for_slot"):  # 5.0
            return anim_utils.action_ensure_channelbag_for_slot(action, slot)
        layer = action.layers[0] if action.layers else action.layers.new("Layer")
        strip = layer.strips[0] if layer.strips else layer.strips.new(type='KEYFRAME')
        return strip.channelbag(slot, ensure=True)
    return anim_utils.action_get_channelbag_for_slot(action, slot)


def fcurves_of(obj: bpy.types.Object) -> list[bpy.types.FCurve]:
    """F-curves that animate the object: its action's curves for its slot (or all, on 4.2)."""
    action = assigned_action(obj)
    if action is None:
        return []
    if not is_slotted():
        return list(action.fcurves)
    channelbag = _channelbag(obj, ensure=False)
    return list(channelbag.fcurves) if channelbag is not None else []


def assign_new_action(obj: bpy.types.Object, name: str) -> bpy.types.Action:
    """Create an empty action named `name` and assign it (and a slot for it) to the object."""
    anim = obj.animation_data or obj.animation_data_create()
    action = bpy.data.actions.new(name)
    anim.action = action
    if is_slotted():
        slot = action.slots.new(id_type='OBJECT', name=SLOT_NAME)
        anim.action_slot = slot  # a new slot is not picked up by itself
        _channelbag(obj, ensure=True)
    return action


def clear_fcurves(obj: bpy.types.Object) -> None:
    """Remove every F-curve of the object's assigned action (for its slot), keeping the action."""
    action = assigned_action(obj)
    if action is None:
        return
    curves = action.fcurves if not is_slotted() else getattr(_channelbag(obj, ensure=False), "fcurves", None)
    if curves is None:
        return
    for curve in list(curves):
        curves.remove(curve)


def fcurve_maker(obj: bpy.types.Object) -> Callable[[str, int, str], bpy.types.FCurve]:
    """A function making new F-curves on the object's assigned action, each in a named group.

    The channelbag (or the legacy action) is looked up once, so baking many curves stays cheap.
    """
    action = assigned_action(obj)
    if not is_slotted():
        def make_legacy(data_path: str, index: int, group_name: str) -> bpy.types.FCurve:
            return action.fcurves.new(data_path, index=index, action_group=group_name)
        return make_legacy

    channelbag = _channelbag(obj, ensure=True)
    takes_group = "group_name" in channelbag.fcurves.bl_rna.functions["new"].parameters

    def make(data_path: str, index: int, group_name: str) -> bpy.types.FCurve:
        if takes_group:
            return channelbag.fcurves.new(data_path, index=index, group_name=group_name)
        # 4.4/4.5: no group_name; make the group and set it
        fcurve = channelbag.fcurves.new(data_path, index=index)
        fcurve.group = channelbag.groups.get(group_name) or channelbag.groups.new(group_name)
        return fcurve
    return make


def new_fcurve(obj: bpy.types.Object, data_path: str, index: int, group_name: str) -> bpy.types.FCurve:
    """A new F-curve on the object's assigned action, in the group `group_name`."""
    return fcurve_maker(obj)(data_path, index, group_name)
