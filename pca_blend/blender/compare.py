"""Compare: A, B and the result shown together in their own bone colours, and put back.

Before Compare changes an armature it keeps what it changes (each pose bone's colour set and
custom colours, drawing in front, the delta location) in the scene's settings, never on the
armature itself; Reset gives every armature it changed all of that back and forgets it.
"""

from __future__ import annotations

import json

import bpy

# Bone colours of the comparison, as in the paper's figures 8 and 11 (and the SVG preview):
# Blender's theme colour sets 04 (blue), 02 (orange) and 03 (green).
PALETTES = {"A": 'THEME04', "B": 'THEME02', "result": 'THEME03'}
SIDE_BY_SIDE_GAP = 1.5  # figures this many armature widths apart
_CUSTOM = ("normal", "select", "active")


def _look(obj: bpy.types.Object) -> dict:
    """What Compare changes of an armature, as plain data."""
    bones = {}
    for pose_bone in obj.pose.bones:
        color = pose_bone.color
        bones[pose_bone.name] = [color.palette, *(list(getattr(color.custom, part)) for part in _CUSTOM)]
    return {"show_in_front": obj.show_in_front, "delta_location": list(obj.delta_location), "bones": bones}


def _put_back(obj: bpy.types.Object, look: dict) -> None:
    obj.show_in_front = look["show_in_front"]
    obj.delta_location = look["delta_location"]
    for name, (palette, *custom) in look["bones"].items():
        pose_bone = obj.pose.bones.get(name)
        if pose_bone is None:
            continue
        for part, value in zip(_CUSTOM, custom):
            setattr(pose_bone.color.custom, part, value)
        pose_bone.color.palette = palette


def saved_look(settings, obj: bpy.types.Object) -> dict | None:
    """The armature's own look kept while it is compared (None if it is not)."""
    for item in settings.compared:
        if item.obj == obj:
            return json.loads(item.saved)
    return None


def is_comparing(settings) -> bool:
    return any(item.obj is not None for item in settings.compared)


def show(settings, objects: dict[str, bpy.types.Object], side_by_side: bool) -> None:
    """Colour each armature ({"A": ..., "B": ..., "result": ...}) and draw it in front,
    overlaid or side by side (A, the result, B), keeping its own look first."""
    width = max(_armature_width(obj) for obj in objects.values())
    for slot, (label, obj) in enumerate(objects.items()):
        look = saved_look(settings, obj)
        if look is None:
            look = _look(obj)
            item = settings.compared.add()
            item.obj, item.saved = obj, json.dumps(look)
        for pose_bone in obj.pose.bones:  # per object: the armatures' own data stay as they are
            pose_bone.color.palette = PALETTES[label]
        obj.show_in_front = True
        original = look["delta_location"]
        shift = (slot - 1) * SIDE_BY_SIDE_GAP * width if side_by_side else 0.0
        obj.delta_location = (original[0] + shift, original[1], original[2])


def reset(settings) -> int:
    """Every compared armature gets its own look back; how many did."""
    count = 0
    for item in settings.compared:
        if item.obj is not None:
            _put_back(item.obj, json.loads(item.saved))
            count += 1
    settings.compared.clear()
    return count


def take_own_look(settings, obj: bpy.types.Object, like: bpy.types.Object) -> None:
    """A new armature copied from `like` while `like` is compared gets `like`'s own look."""
    look = saved_look(settings, like)
    if look is not None:
        _put_back(obj, look)


def _armature_width(obj) -> float:
    """The armature's rest extent across (Blender X), at least one unit."""
    xs = [bone.head_local[0] for bone in obj.data.bones] + [bone.tail_local[0] for bone in obj.data.bones]
    return max(1.0, (max(xs) - min(xs)) if xs else 1.0)
