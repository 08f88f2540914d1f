"""The Blender steps of a blend as plain functions: import, extract, bake, export.

The operators and the batch command both call these. Each step either completes or leaves
the file as it found it: data-blocks it created are removed again when it fails.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import sys
from typing import Iterator

import bpy
import numpy as np

from ..core.io import temporaries
from ..core.io.atomic import write_new_file
from ..core.io.bvh import format_bvh, read_bvh, write_bvh
from ..core.io.inputs import check_input_file
from ..core.io.messages import QuotedPath, blender_text, quote
from ..core.motion.clip import Clip, check_frame_time
from ..core.errors import PcaBlendError
from ..core.motion.axes import find_up_axis
from ..core.motion.skeletons import check_same_layout
from . import channels, rigs
from .modal import run_to_end

MAX_NAME_BYTES = 63  # Blender truncates longer data-block and bone names
_MAX_FILE_NAME_BYTES = 255  # of the importer's copy, whose name Blender gives the armature

# The data-block collections an import or bake can add to.
_GUARDED = ("objects", "armatures", "actions")


@contextlib.contextmanager
def nothing_left_on_failure() -> Iterator[None]:
    """Remove every object, armature and action created inside the block if it raises."""
    before = {kind: {id_.as_pointer() for id_ in getattr(bpy.data, kind)} for kind in _GUARDED}
    try:
        yield
    except BaseException:
        for kind in _GUARDED:  # objects first: they use the armatures and actions
            collection = getattr(bpy.data, kind)
            for id_ in [i for i in collection if i.as_pointer() not in before[kind]]:
                collection.remove(id_)
        raise


def _flush_streams() -> None:
    """Flush Python's and the C library's buffered output, so it lands where it was meant to."""
    for stream in (sys.stdout, sys.stderr):
        if stream is not None:
            with contextlib.suppress(OSError, ValueError):  # a closed or broken stream
                stream.flush()
    with contextlib.suppress(OSError, AttributeError, TypeError):  # no C library to ask (Windows)
        ctypes.CDLL(None).fflush(None)


@contextlib.contextmanager
def blender_output_silenced() -> Iterator[None]:
    """Send whatever is written to stdout and stderr inside the block to the null device.

    Blender and its bundled importer print ("parsing bvh", "zero length node found",
    "Info: Saved ...") both through Python's streams and straight to file descriptors 1 and 2;
    a batch run's output should be pca_blend's own lines. So both levels are redirected, and
    restored however the block ends. What a silenced call reports on failure reaches the user
    through the exception it raises (see `blender_error_text`).
    """
    _flush_streams()
    with open(os.devnull, "w", encoding="utf-8") as null, \
            contextlib.redirect_stdout(null), contextlib.redirect_stderr(null):
        try:
            saved = (os.dup(1), os.dup(2))
        except OSError:  # no descriptors 1 and 2 to silence
            yield
            return
        try:
            os.dup2(null.fileno(), 1)
            os.dup2(null.fileno(), 2)
            yield
        finally:
            _flush_streams()  # what was written inside goes to the null device, not after the block
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])


def blender_error_text(error: BaseException) -> str:
    """The line that says what went wrong in the error a Blender operator raised.

    `bpy.ops` raises RuntimeError("Error: ...") for a failed operator; for a Python operator
    that crashed, the text is the whole traceback and the exception's own line is the one to show.
    """
    lines = [line.rstrip() for line in str(error).splitlines() if line.strip()]
    if any("Traceback (most recent call last)" in line for line in lines):
        own = [line for line in lines if not line[:1].isspace()
               and "Traceback (most recent call last)" not in line and not line.startswith("Location:")]
        lines = own[-1:] or lines
    text = lines[0] if lines else type(error).__name__
    return text.removeprefix("Error: ")


def reset_to_empty_file() -> None:
    """Start from Blender's factory settings with an empty scene (invalidates references to old data)."""
    with blender_output_silenced():
        try:
            bpy.ops.wm.read_factory_settings(use_empty=True)
        except RuntimeError as error:
            raise PcaBlendError(f"cannot reset Blender to an empty file: {blender_error_text(error)}") from error


def save_blend_copy(filepath: str, *, named: str | None = None) -> None:
    """Save the current file as a copy at `filepath` (the session keeps no file path).

    A fresh name, as the staged outputs use, means Blender writes no `.blend1` backup. An
    error names `named` (the final output a staged file stands for), else `filepath`.
    """
    with blender_output_silenced():
        try:
            bpy.ops.wm.save_as_mainfile(filepath=filepath, copy=True)
        except RuntimeError as error:  # Blender's own report of a failed save
            raise PcaBlendError(f"{quote(named or filepath)}: cannot save: {blender_error_text(error)}") from None


def check_importable(clip: Clip) -> None:
    """Reject what Blender's BVH importer would get wrong or crash on, naming the joint."""
    for joint in clip.skeleton.joints:
        if len(joint.rotation_order) not in (0, 3):
            raise PcaBlendError(
                f"{clip.source}: joint {quote(joint.name)} has {len(joint.rotation_order)} rotation channels; "
                "Blender's BVH importer needs 0 or 3"
            )
        if len(joint.name.encode("utf-8")) > MAX_NAME_BYTES:
            raise PcaBlendError(
                f"{clip.source}: joint name {quote(joint.name)} is longer than Blender's {MAX_NAME_BYTES} bytes"
            )


def read_checked(filepath: str) -> Clip:
    """Read a BVH file with the strict core reader (Blender's importer would only raise tracebacks).

    Only a regular file of at most 2 GiB is read (`check_input_file`). The clip's ``source`` is
    the path as messages show it (quoted, one line), its ``name`` the file's stem as valid UTF-8.
    """
    check_input_file(filepath)
    clip = read_bvh(QuotedPath(filepath))  # the reader's messages name the file quoted
    clip = clip.with_motion(clip.motion, name=blender_text(clip.name), source=quote(filepath))
    check_frame_time(clip)
    check_importable(clip)
    if clip.frame_count == 0:
        raise PcaBlendError(f"{quote(filepath)}: the MOTION section has no frames")
    return clip


def _copy_name(filepath: str) -> str:
    """The file's own name as valid UTF-8 (Blender's strings are), short enough for any file system."""
    name = blender_text(os.path.basename(filepath))
    if len(name.encode("utf-8")) <= _MAX_FILE_NAME_BYTES:
        return name
    stem, extension = os.path.splitext(name)
    room = _MAX_FILE_NAME_BYTES - len(extension.encode("utf-8"))
    return stem.encode("utf-8")[:room].decode("utf-8", "ignore") + extension


@contextlib.contextmanager
def _importable_copy(filepath: str, clip: Clip) -> Iterator[str]:
    """The clip written out plainly, under the file's own name, in a temporary folder.

    Blender's importer reads line by line and stumbles (with a traceback, or a bone-less
    armature) on layouts the strict reader accepts: a byte order mark, values on the next line,
    '{' on the JOINT line, a hierarchy on one line. It gets this canonical copy instead; the
    name is kept because the importer names the armature and action after the file.
    """
    text = format_bvh(clip)
    # A private folder named with this process's id: a signal or the next run removes it.
    folder = temporaries.make_import_folder()
    try:
        copy = os.path.join(folder, _copy_name(filepath))
        write_new_file(copy, text.encode("utf-8"), name=filepath)
        yield copy
    finally:
        temporaries.remove(folder)


def import_axes(clip: Clip) -> tuple[str, str]:
    """The importer's (axis_forward, axis_up) for the clip: a skeleton that stands along Z (as
    Blender's BVH exporter writes) is taken as it is, so it stands up in Blender too; any
    other gets the importer's default (Y up)."""
    return rigs.Z_UP_AXES if find_up_axis(clip.skeleton) == "z" else rigs.DEFAULT_AXES


def import_bvh(context: bpy.types.Context, filepath: str, clip: Clip | None = None,
               frame_seconds: float | None = None) -> bpy.types.Object:
    """Import one BVH file with Blender's importer (rotate mode Native, axes by `import_axes`)
    and remember its layout and axes.

    The importer makes the armature (bone names, rolls, axes, rotation modes) and its action
    from a one-frame copy of the file; every frame is then keyed in bulk into the curves it
    made (`channels.fill_imported_action`): the same action the importer makes of the whole
    file, about ten times sooner. Keys go one a frame from frame 1, or, with `frame_seconds`
    (what a frame of the scene lasts), at frame ``1 + t / frame_seconds`` for a frame at time
    t, so that a clip of another rate plays at its own speed in the scene.
    """
    clip = clip or read_checked(filepath)
    axis_forward, axis_up = import_axes(clip)
    with nothing_left_on_failure(), _importable_copy(filepath, clip.with_motion(clip.motion[:1])) as path:
        before = set(bpy.data.objects)
        try:
            with blender_output_silenced():  # it prints "parsing bvh", timings, "zero length node found"
                result = bpy.ops.import_anim.bvh(filepath=path, rotate_mode='NATIVE', axis_forward=axis_forward,
                                                 axis_up=axis_up)
        except Exception as error:  # the importer has no errors of its own, only tracebacks
            raise PcaBlendError(
                f"{quote(filepath)}: Blender's BVH importer failed: {blender_error_text(error)}") from error
        created = [o for o in bpy.data.objects if o not in before and o.type == 'ARMATURE']
        if 'FINISHED' not in result or len(created) != 1:
            raise PcaBlendError(f"{quote(filepath)}: Blender's BVH importer did not create an armature")
        obj = created[0]
        if len(obj.data.bones) != len(clip.skeleton.joints):
            raise PcaBlendError(
                f"{quote(filepath)}: Blender's BVH importer made {len(obj.data.bones)} bones "
                f"for {len(clip.skeleton.joints)} joints"
            )
        rigs.store_axes(obj, (axis_forward, axis_up))  # before the keys: they are in these axes
        step = key_step(clip, frame_seconds)
        channels.fill_imported_action(obj, clip, 1.0 + step * np.arange(clip.frame_count))
        # Blender keeps the path (as valid UTF-8) to name the clip when it is extracted again,
        # and what a frame of its action lasts, so that it is read back at its own times.
        channels.store_skeleton(obj, clip.with_motion(clip.motion, source=blender_text(filepath)),
                                None if step == 1.0 else frame_seconds)
        return obj


# Frame times closer than this (relative) are one rate written with other digits (.0083333
# and 0.008333333): one key a frame, as the importer keys it.
SAME_RATE = 1e-4


def key_step(clip: Clip, frame_seconds: float | None) -> float:
    """Scene frames between the clip's keys when a frame of the scene lasts `frame_seconds`
    (1 without it, or for the same rate)."""
    if frame_seconds is None:
        return 1.0
    step = clip.frame_time / frame_seconds
    return 1.0 if abs(step - 1.0) <= SAME_RATE else step


def last_key_frame(clip: Clip, frame_seconds: float | None) -> float:
    """The frame of the clip's last key when a frame of the scene lasts `frame_seconds`."""
    return 1.0 + (clip.frame_count - 1) * key_step(clip, frame_seconds)


def import_pair_steps(context: bpy.types.Context, path_a: str, path_b: str, base: str = "b"):
    """Import clips A and B in steps (yields ``(fraction, stage)``, `modal`): read and check
    both files, import each keyed at its own times on the base clip's rate (`import_bvh`);
    the scene takes that rate and a range holding both clips. Returns (A's armature, B's);
    stopped at a stage, it removes what it had imported."""
    names = [quote(os.path.basename(path)) for path in (path_a, path_b)]
    yield 0.0, f"read {names[0]}"
    clip_a = read_checked(path_a)
    yield 0.1, f"read {names[1]}"
    clip_b = read_checked(path_b)
    check_same_layout(clip_a, clip_b)
    base_clip = clip_a if base.lower() == "a" else clip_b
    with nothing_left_on_failure():
        yield 0.2, f"import {names[0]}"
        obj_a = import_bvh(context, path_a, clip_a, base_clip.frame_time)
        yield 0.6, f"import {names[1]}"
        obj_b = import_bvh(context, path_b, clip_b, base_clip.frame_time)
    set_scene_timing(context.scene, base_clip, scene_frame_count(base_clip, (clip_a, clip_b)))
    return obj_a, obj_b


def import_bvh_pair(
    context: bpy.types.Context, path_a: str, path_b: str, base: str = "b", progress=None
) -> tuple[bpy.types.Object, bpy.types.Object]:
    """`import_pair_steps` run to the end at once."""
    return run_to_end(import_pair_steps(context, path_a, path_b, base), progress)


def scene_frame_count(base_clip: Clip, clips) -> int:
    """The scene's last frame for `clips` keyed on the base clip's rate: the last key of the
    longest (a clip of the base's rate ends on its frame count)."""
    return max(int(math.ceil(last_key_frame(clip, base_clip.frame_time) - 1e-6)) for clip in clips)


def set_scene_timing(scene: bpy.types.Scene, clip: Clip, frame_count: int) -> None:
    """Scene frame rate from the clip's frame time (as the importer does), range 1..frame_count."""
    rigs.set_scene_seconds(scene, clip.frame_time)
    scene.frame_start = 1
    scene.frame_end = max(1, frame_count)


def extract_clip(obj: bpy.types.Object) -> Clip:
    """The armature's action as a core clip, named after the file it came from; its source is
    that file as messages show it (quoted)."""
    source = obj.get(channels.SOURCE_PROPERTY, "")
    name = os.path.splitext(os.path.basename(source))[0] if source else obj.name
    clip = channels.read_clip(obj, name=blender_text(name))
    return clip.with_motion(clip.motion, source=quote(source or obj.name))


RESULT_PROPERTY = "pca_blend_result_of"  # on a baked result: the name of the base armature it copies
COMPARE_DELTA_PROPERTY = "pca_blend_delta_location"  # the user's own delta, kept while comparing


def check_bakeable(clip: Clip) -> None:
    """Refuse a clip with values that are not finite numbers (a recipe such as "1e300*A"
    overflows): Blender would key them and every later step would see NaN."""
    finite = np.isfinite(clip.motion)
    if finite.all():
        return
    frame, column = (int(i) for i in np.argwhere(~finite)[0])
    raise PcaBlendError(
        f"the blend {quote(clip.name)} is not a motion: {clip.skeleton.channel_labels()[column]} at frame "
        f"{frame} (counting from 0) is not a finite number; the recipe's weights are too large")


def result_armature(context: bpy.types.Context, base_obj: bpy.types.Object, name: str) -> bpy.types.Object:
    """A new armature object copied from the base's (its rest pose and bone names; the armature
    data copied too), linked to the context's collection and named `name`, playing nothing yet.

    What a comparison did to the base (bone colours, drawing in front, a side-by-side offset)
    is not copied along, nor the base's NLA tracks (the result plays only its own action).
    """
    obj = base_obj.copy()  # shares the base's action until a new one is assigned
    obj.data = base_obj.data.copy()
    obj.name = name
    obj.data.name = name
    if channels.SOURCE_PROPERTY in obj:
        del obj[channels.SOURCE_PROPERTY]
    if COMPARE_DELTA_PROPERTY in obj:
        obj.delta_location = obj[COMPARE_DELTA_PROPERTY]
        del obj[COMPARE_DELTA_PROPERTY]
    obj.show_in_front = False
    for pose_bone in obj.pose.bones:
        pose_bone.color.palette = 'DEFAULT'
    if obj.animation_data is not None:
        obj.animation_data.use_tweak_mode = False  # a base in NLA tweak mode: the copy is not
        for track in list(obj.animation_data.nla_tracks):
            obj.animation_data.nla_tracks.remove(track)
    obj[RESULT_PROPERTY] = base_obj.name
    context.collection.objects.link(obj)
    return obj


def bake_result(context: bpy.types.Context, base_obj: bpy.types.Object, clip: Clip) -> bpy.types.Object:
    """A new armature copied from the base clip's (`result_armature`), carrying the clip in a
    new action, one key per clip frame from frame 1; the clip's layout is stored on it.

    The source armatures and their actions are left untouched.
    """
    check_bakeable(clip)
    with nothing_left_on_failure():
        name = blender_text(clip.name)  # Blender's names are UTF-8
        obj = result_armature(context, base_obj, name)
        channels.write_clip(obj, clip, name)
        return obj


def is_result_of(obj: bpy.types.Object | None, base_obj: bpy.types.Object, scene: bpy.types.Scene) -> bool:
    """Is `obj` a result baked from `base_obj`, still in the scene, whose action only it uses?

    Only such an armature may be keyed again in place: never a source, a deleted result, or a
    result of another base (its bones would not fit).
    """
    from . import compat

    if obj is None or obj.type != 'ARMATURE' or obj.name not in scene.objects:
        return False
    action = compat.assigned_action(obj)
    return obj.get(RESULT_PROPERTY) == base_obj.name and action is not None and action.users == 1


def rebake_in_place(obj: bpy.types.Object, clip: Clip) -> None:
    """Key the clip again into the result armature's own action (Live): no new data-blocks."""
    check_bakeable(clip)
    channels.write_clip(obj, clip, blender_text(clip.name), in_place=True)
    obj.name = blender_text(clip.name)


def bvh_text(obj: bpy.types.Object) -> str:
    """The armature's action as BVH text, re-extracted (so later edits count), in the layout
    and axes of the file it came from."""
    return format_bvh(channels.read_clip(obj, name=obj.name))


def export_bvh(obj: bpy.types.Object, filepath: str, *, force: bool = False) -> Clip:
    """Re-extract the armature's action (so later edits count) and write it with the core writer."""
    clip = channels.read_clip(obj, name=obj.name)
    write_bvh(clip, filepath, force=force)
    return clip
