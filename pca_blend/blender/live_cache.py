"""What a blend of the scene's sources keeps between bakes: the sources read, the pair, its
analysis and what clean-up needs of it, so that a change of n, σ, the recipe or a clean-up
setting (Live) recomputes only the blend, its clean-up and the keys.

Each stage is kept under a key of everything it depends on. The sources' key is a
fingerprint of what reading them sees: the armatures and actions picked (by identity and
name), every F-curve of each action's slot (path, index, mute and its keys' frames and
values), the bones' rest matrices, names and rotation modes, the layout pca_blend
stored on an import, and the scene's frame rate. Any edit of a source action, a new action
or armature, a new base or frame rate changes it; then everything is read and paired again.
The pair's key adds the pairing settings (base, frames, alignment and a time warp's band, facing, space, up, feet).
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from ..core.method.analysis import Analysis
from ..core.method.blend import PairConstants, analyze_pair, pair_constants
from ..core.method.pair import PreparedPair, prepare_pair
from . import compat, rigs
from .sources import Source, SourceClips


def _curves_print(action: bpy.types.Action, slot) -> tuple:
    """Per F-curve its path, index, mute and every key's frame and value, as bytes (a tuple
    of bytes compares with memcmp: several times faster than a checksum of them)."""
    prints = []
    for curve in compat.action_fcurves(action, slot):
        points = curve.keyframe_points
        co = np.empty(2 * len(points), dtype=np.float32)
        points.foreach_get("co", co)
        prints.append((curve.data_path, curve.array_index, curve.mute, co.tobytes()))
    return tuple(prints)


def _armature_print(obj: bpy.types.Object) -> tuple:
    bones = obj.data.bones
    matrices = np.empty(16 * len(bones), dtype=np.float32)
    bones.foreach_get("matrix_local", matrices)
    pose = obj.pose.bones if obj.pose is not None else ()
    return (tuple(bone.name for bone in bones), matrices.tobytes(),
            tuple(pose_bone.rotation_mode for pose_bone in pose),
            str(obj.get(rigs.SKELETON_PROPERTY, "")), str(obj.get(rigs.SOURCE_PROPERTY, "")),
            str(obj.get(rigs.FRAME_TIME_PROPERTY, "")), str(rigs.stored_axes(obj)))


def source_fingerprint(source: Source) -> tuple:
    """What reading the source sees (see the module note); equal prints read equal clips."""
    obj = source.obj
    action = source.resolved_action()
    slot = compat.slot_for(obj, action) if compat.is_slotted() else None
    return (obj.as_pointer(), obj.name, action.as_pointer(), action.name, source.action is None,
            getattr(slot, "identifier", None), _curves_print(action, slot), _armature_print(obj))


def sources_key(sources: tuple[Source, Source], base: str, scene: bpy.types.Scene) -> tuple:
    return (base, scene.as_pointer(), scene.render.fps, scene.render.fps_base,
            *(source_fingerprint(source) for source in sources))


@dataclass
class _Kept:
    sources_key: tuple | None = None
    read: SourceClips | None = None
    pair_key: tuple | None = None
    pair: PreparedPair | None = None
    analysis: Analysis | None = None
    constants: PairConstants | None = None


_kept = _Kept()


def clear() -> None:
    """Forget everything (a new file, the add-on unregistered)."""
    global _kept
    _kept = _Kept()


def read(key: tuple, read_sources) -> SourceClips:
    """The sources read, kept under `key` (`sources_key`); `read_sources()` reads them anew."""
    global _kept
    if _kept.sources_key != key or _kept.read is None:
        _kept = _Kept(key, read_sources())
    return _kept.read


def prepared(key: tuple, read_clips: SourceClips, chosen) -> PreparedPair:
    """The pair for the settings `chosen` (BlendSettings) of the sources `read` kept under
    `key`; paired anew if the pairing settings differ from the kept pair's."""
    if _kept.sources_key != key or _kept.read is not read_clips:
        raise ValueError("pair the sources `read` gave for this key")
    pair_key = _pair_key(chosen)
    if _kept.pair_key != pair_key or _kept.pair is None:
        _kept.pair = _kept.analysis = _kept.constants = None
        _kept.pair = prepare_pair(read_clips.clip_a, read_clips.clip_b, base=chosen.base,
                                  frame_count=chosen.frame_count, align=chosen.align,
                                  align_facing=chosen.align_facing, space=chosen.space, up=chosen.up,
                                  feet=chosen.feet, still_a=read_clips.still_a, still_b=read_clips.still_b,
                                  dtw_band=chosen.dtw_band)
        _kept.pair_key = pair_key
    return _kept.pair


def fitted(pair: PreparedPair) -> tuple[Analysis, PairConstants]:
    """The kept pair's analysis and the constants its clean-up needs (made once)."""
    if _kept.pair is not pair:
        raise ValueError("fit the pair `prepared` gave")
    if _kept.analysis is None:
        _kept.analysis = analyze_pair(pair)
    if _kept.constants is None:
        _kept.constants = pair_constants(pair)
    return _kept.analysis, _kept.constants


def has_read(key: tuple) -> bool:
    if _kept.sources_key == key and _kept.read is not None:
        # The same prints: keep this very key, so that the comparisons that follow with it
        # (`read`, `prepared`, `has_pair`) find it identical at once instead of going
        # through every key's bytes again.
        _kept.sources_key = key
        return True
    return False


def has_pair(key: tuple, chosen) -> bool:
    return has_read(key) and _kept.pair is not None and _kept.pair_key == _pair_key(chosen)


def _pair_key(chosen) -> tuple:
    """The settings (BlendSettings) a pairing depends on."""
    band = chosen.dtw_band if chosen.align == "dtw" else None
    return (chosen.base, chosen.frame_count, chosen.align, band, chosen.align_facing, chosen.space, chosen.up,
            chosen.feet)
