"""Baking a result onto the base rig itself (the batch command's ``--onto-base``).

A minimal stand-in for ``targets.bake_onto_base`` of the panel's side, with the same
signature: the blend becomes a new action of the base armature (its own slot on 4.4+), keyed
on the base action's timeline (its first frame, at the clip's rate), and is pushed onto a new
NLA track named after the blend. The armature's assigned action and its other tracks are
left as they were.
"""

from __future__ import annotations

import bpy
import numpy as np

from ..core.io.messages import blender_text
from ..core.motion.clip import Clip
from . import channels, compat, pipeline, rigs
from .keytimes import key_times
from .sources import Source


def bake_onto_base(context: bpy.types.Context, base_source: Source, clip: Clip, name: str) -> bpy.types.Action:
    """The clip as a new action of the base armature on a new NLA track named `name`."""
    pipeline.check_bakeable(clip)
    obj = base_source.obj
    base_action = base_source.resolved_action()
    times = key_times(compat.action_fcurves(base_action, compat.slot_for(obj, base_action)))
    first_frame = float(times[0]) if times.size else 1.0
    step = clip.frame_time / rigs.seconds_per_frame(obj, context.scene)
    frames = first_frame + step * np.arange(clip.frame_count)
    with pipeline.nothing_left_on_failure():
        action = bpy.data.actions.new(blender_text(name))
        slot = channels.write_action(obj, clip, action, frames=frames, scene=context.scene)
        compat.push_to_nla(obj, action, slot, blender_text(name), first_frame)
    return action
