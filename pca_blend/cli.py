"""The batch command: the panel's pipeline from a shell, under the bpy module or Blender.

    python -m pca_blend A.bvh B.bvh -o OUT.bvh [options]
    python -m pca_blend walk.glb walk.glb --action-a Walk --action-b Run -o OUT.fbx [options]
    blender -b --python pca_blend/batch.py -- A.bvh B.bvh -o OUT.bvh [options]

A and B may be .bvh, .fbx, .glb/.gltf or .blend files (`blender.files`: the armature and the
action of each chosen with --armature-a/-b and --action-a/-b where a file has several); the
output's extension picks the writer: .bvh, .glb, .gltf, .fbx or .blend (`blender.writers`).

Exit status 0 on success, 2 on bad input (one line on stderr, no traceback), 128 + the signal
for SIGINT, SIGTERM and SIGHUP (130, 143, 129: one line, every temporary file removed). Every
output is checked before any work starts (never an input, a regular file, room on its disk)
and written to a temporary file first; they replace their targets together at the end, so a
failure leaves none behind. See README, "Safety".
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import time
import warnings
from typing import NoReturn

import numpy as np

from . import __version__
from .core.blas import single_blas_thread
from .core.io import interrupts, temporaries
from .core.io.atomic import check_free_space, check_writable, staged_outputs
from .core.io.inputs import check_frames
from .core.io.messages import cut_message, json_text, quote
from .core.io.paths import check_outputs_apart
from .core.align.modes import ALIGN_MODES, DTW_BAND_SECONDS
from .core.cleanup.steps import DEFAULT_CLAMP_DEG, CleanupSettings
from .core.method.blend import DEFAULT_RECIPE, DEFAULT_SIGMA, analyze_pair, choose_n_components, finish_blend
from .core.method.pair import DEFAULT_ALIGN, DEFAULT_BASE, check_request, prepare_pair
from .core.method.spaces import DEFAULT_SPACE, SPACES
from .core.motion.axes import UP_AXES
from .core.errors import PcaBlendError
from .core.progress import StderrProgress
from .core.method.recipes import PRESETS, parse_recipe
from .core.method.figures import blend_figures
from .core.io.report import build_report, report_json
from .core.io.formats import check_input, input_kind, output_kind

EXIT_OK = 0
EXIT_BAD_INPUT = 2

# Generous sizes of the outputs, for the free-space check before any work: a BVH value takes
# at most about 20 characters (measured: 15.6 on the CMU pair); a .blend keeps three actions
# of keys (measured: 9 bytes a key on the CMU pair); the report and the picture stay small.
_BVH_BYTES_PER_VALUE = 26
_BLEND_BYTES_PER_KEY = 150
_FIXED_BYTES = {"bvh": 1 << 20, "blend": 8 << 20, "report": 4 << 20, "preview": 8 << 20}
# glTF keeps per joint and frame 10 floats (translation, rotation, scale) and the times; FBX 9
# curves of 8-byte times and values; a .gltf holds its buffers in base64 (4/3); the base rig's
# meshes and images come along, so the inputs' sizes are added to these.
_GLTF_BYTES_PER_JOINT_FRAME = 48
_FBX_BYTES_PER_JOINT_FRAME = 160


class _ArgumentParser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as for every other bad input
        raise PcaBlendError(message)


def build_parser() -> argparse.ArgumentParser:
    parser = _ArgumentParser(
        prog="pca_blend",
        description="Blend two motions with PCA (Jung & Lee) and write the result. A and B may be BVH, FBX, "
                    "glTF (.glb, .gltf) or .blend files; the output's extension picks its kind.",
    )
    parser.add_argument("clip_a", metavar="A", help="clip A: a .bvh, .fbx, .glb, .gltf or .blend file")
    parser.add_argument("clip_b", metavar="B", help="clip B (may be A's file, with another --action-b)")
    parser.add_argument("-o", "--output", required=True, metavar="OUT",
                        help="the blended clip: .bvh, .glb, .gltf, .fbx (the base rig with the result action "
                             "only) or .blend (the whole Blender file)")
    for letter in ("a", "b"):
        parser.add_argument(f"--action-{letter}", metavar="NAME",
                            help=f"the action of {letter.upper()}'s file to blend (default: the file's only one)")
        parser.add_argument(f"--armature-{letter}", metavar="NAME",
                            help=f"the armature of {letter.upper()}'s file (default: its only one, or the only "
                                 "one its actions animate)")
    parser.add_argument("--onto-base", action="store_true",
                        help="bake the result onto the base rig itself, as a new action on a new NLA track "
                             "(default: onto a new armature copied from it)")
    parser.add_argument("--recipe", default=DEFAULT_RECIPE,
                        help=f"{'|'.join(PRESETS)} or an expression such as \"A.top + B.rest - mean\" "
                             f"(default {DEFAULT_RECIPE})")
    choice = parser.add_mutually_exclusive_group()
    choice.add_argument("--n", type=int, dest="n_components", metavar="N", help="components in 'top' (0..K)")
    choice.add_argument("--sigma", type=float, metavar="S",
                        help=f"σ target in (0, 1]: the smallest n reaching it (default {DEFAULT_SIGMA})")
    parser.add_argument("--base", choices=("a", "b"), default=DEFAULT_BASE,
                        help="the clip whose timeline, root path and hierarchy the result keeps (default b)")
    parser.add_argument("--frames", type=int, metavar="N", help="frame count of the analysis (default: the base's)")
    parser.add_argument("--align", choices=ALIGN_MODES, default=DEFAULT_ALIGN,
                        help=f"time alignment (default {DEFAULT_ALIGN}; see README)")
    parser.add_argument("--dtw-band", type=float, metavar="S", default=DTW_BAND_SECONDS,
                        help="with --align dtw, how far (seconds) the time warp may stray from the two clips' "
                             f"timelines stretched onto each other (default {DTW_BAND_SECONDS:g})")
    parser.add_argument("--space", choices=SPACES, default=DEFAULT_SPACE,
                        help="the coordinates the PCA sees: each joint's tangent space at its mean rotation "
                             f"(tangent), or the Euler channels as the paper does (euler; default {DEFAULT_SPACE})")
    parser.add_argument("--up", choices=UP_AXES,
                        help="the skeleton's up axis (default: found from its shape; BVH files are Y-up, "
                             "Blender's BVH exporter writes Z-up)")
    parser.add_argument("--feet", metavar="NAME,NAME[,...]",
                        help="the ankle joints of the feet, e.g. LeftFoot,RightFoot (default: found from the "
                             "skeleton's shape, any number of feet)")
    parser.add_argument("--no-align-facing", dest="align_facing", action="store_false",
                        help="blend the root's heading too, as the paper does (default: the result takes the "
                             "base clip's heading)")
    parser.add_argument("--no-foot-lock", dest="foot_lock", action="store_false",
                        help="leave the feet as the blend puts them (default: keep the base clip's planted feet "
                             "planted with two-bone IK)")
    parser.add_argument("--smooth", type=float, metavar="HZ",
                        help="zero-phase low-pass filter of the result's rotations, cut-off in Hz (default off)")
    limits = parser.add_mutually_exclusive_group()
    limits.add_argument("--clamp", type=float, metavar="DEG", default=DEFAULT_CLAMP_DEG,
                        help="hold each joint within the range the inputs span, widened by DEG degrees "
                             f"(default {DEFAULT_CLAMP_DEG:g}; in the tangent space along each joint's main axes)")
    limits.add_argument("--no-clamp", dest="clamp", action="store_const", const=None,
                        help="no joint limits: the recipe's sum as it is (eq9 then shows what the paper warns of)")
    parser.add_argument("--report", metavar="REPORT.json", help="write a JSON report")
    parser.add_argument("--preview", metavar="OUT.svg",
                        help="write a picture: the σ(k) curve and stick figures of A, B and the result")
    parser.add_argument("--save-blend", metavar="OUT.blend", help="save the Blender file with inputs and result")
    parser.add_argument("--force", action="store_true", help="replace outputs that exist already")
    return parser


def script_arguments(argv: list[str]) -> list[str]:
    """The command's own arguments: after '--' under Blender, else everything after the program."""
    if "--" in argv:
        return argv[argv.index("--") + 1:]
    return argv[1:]


def _check_request(args) -> None:
    """Everything that can be checked before any work starts."""
    if args.sigma is not None and not 0.0 < args.sigma <= 1.0:
        raise PcaBlendError(f"--sigma must be in (0, 1], got {args.sigma:g}")
    if args.n_components is not None and args.n_components < 0:
        raise PcaBlendError(f"--n must be between 0 and K, got {args.n_components}")
    check_frames(args.frames)
    if args.smooth is not None and not (args.smooth > 0 and math.isfinite(args.smooth)):
        raise PcaBlendError(f"--smooth must be a finite cut-off above 0 Hz, got {args.smooth:g}")
    if args.clamp is not None and not (args.clamp >= 0 and math.isfinite(args.clamp)):
        raise PcaBlendError(f"--clamp must be a finite 0 degrees or more, got {args.clamp:g}")
    if not (args.dtw_band > 0 and math.isfinite(args.dtw_band)):
        raise PcaBlendError(f"--dtw-band must be a finite number of seconds above 0, got {args.dtw_band:g}")
    parse_recipe(args.recipe)
    check_request(args.base, args.align, args.space, args.frames)
    if args.feet is not None and not all(name.strip() for name in args.feet.split(",")):
        raise PcaBlendError(f"--feet needs ankle joint names separated by commas, got {args.feet!r}")
    outputs = _outputs(args)
    if any(not path.strip() for path in outputs.values()):
        raise PcaBlendError("an output path is empty")
    output_kind(args.output)
    for flag, name in (("--action-a", args.action_a), ("--action-b", args.action_b),
                       ("--armature-a", args.armature_a), ("--armature-b", args.armature_b)):
        if name is not None and not name.strip():
            raise PcaBlendError(f"{flag} needs a name")
    for path in (args.clip_a, args.clip_b):
        check_input(path)
    check_outputs_apart({"A": args.clip_a, "B": args.clip_b}, outputs)
    for flag, path in outputs.items():
        # Blender saves through "NAME@" beside its target: that name must fit the file system too.
        saved_by_blender = flag == "--save-blend" or (flag == "-o" and output_kind(path) == ".blend")
        check_writable(path, force=args.force, side_names=("@",) if saved_by_blender else ())


def _outputs(args) -> dict[str, str]:
    """Each output the command was asked for, by its flag."""
    flags = {"-o": args.output, "--report": args.report, "--save-blend": args.save_blend, "--preview": args.preview}
    return {flag: path for flag, path in flags.items() if path is not None}


def _check_room(args, clip_a, clip_b) -> None:
    """Enough free space for every output, from generous estimates of their sizes."""
    base = clip_a if args.base == "a" else clip_b
    values = base.frame_count * base.motion.shape[1]
    keys = (clip_a.frame_count + clip_b.frame_count + base.frame_count) * base.motion.shape[1]
    joint_frames = base.frame_count * len(base.skeleton.joints)
    inputs = sum(_size(path) for path in {args.clip_a, args.clip_b})
    blend = _FIXED_BYTES["blend"] + _BLEND_BYTES_PER_KEY * keys + inputs
    by_kind = {
        "BVH": _FIXED_BYTES["bvh"] + _BVH_BYTES_PER_VALUE * values,
        "glTF binary": _FIXED_BYTES["bvh"] + _GLTF_BYTES_PER_JOINT_FRAME * joint_frames + inputs,
        "glTF": (_FIXED_BYTES["bvh"] + _GLTF_BYTES_PER_JOINT_FRAME * joint_frames + inputs) * 4 // 3,
        "FBX": _FIXED_BYTES["bvh"] + _FBX_BYTES_PER_JOINT_FRAME * joint_frames + inputs,
        ".blend": blend,
    }
    estimates = {
        "-o": by_kind[output_kind(args.output)],
        "--save-blend": blend,
        "--report": _FIXED_BYTES["report"],
        "--preview": _FIXED_BYTES["preview"],
    }
    check_free_space({path: estimates[flag] for flag, path in _outputs(args).items()})


def _size(path: str) -> int:
    try:
        return os.stat(path).st_size
    except OSError:
        return 0


def _check_clips(args, clip_a, clip_b) -> None:
    """What the two clips allow of the request, before the analysis: one layout, room for
    the outputs, the named feet, n at most K, a smoothing cut-off below Nyquist."""
    from .core.motion.skeletons import check_same_layout

    check_same_layout(clip_a, clip_b)
    _check_room(args, clip_a, clip_b)
    base_clip = clip_a if args.base == "a" else clip_b
    if args.feet is not None:
        from .core.gait.feet import find_feet
        from .core.motion.axes import find_up_axis

        find_feet(base_clip.skeleton, args.up or find_up_axis(base_clip.skeleton),
                  [n.strip() for n in args.feet.split(",")])
    K = clip_a.skeleton.rotation_columns().size
    if args.n_components is not None and args.n_components > K:
        raise PcaBlendError(f"--n must be between 0 and K={K}, got {args.n_components}")
    nyquist = 0.5 / base_clip.frame_time
    if args.smooth is not None and args.smooth >= nyquist:
        raise PcaBlendError(f"--smooth {args.smooth:g} Hz must be below half the base clip's frame rate "
                            f"({nyquist:g} Hz for {base_clip.source})")


def run(args, progress=None) -> dict:
    """The pipeline: read, import, extract, analyze, bake, write. Returns the report."""
    progress = progress or StderrProgress()
    timings: dict[str, float] = {}
    clock = time.perf_counter()

    def stage(name: str, fraction: float) -> None:
        nonlocal clock
        now = time.perf_counter()
        progress(fraction, name)
        clock = now

    def done(name: str) -> None:
        nonlocal clock
        now = time.perf_counter()
        timings[name] = timings.get(name, 0.0) + now - clock
        clock = now

    _check_request(args)  # before Blender loads: a refusal takes a moment, not seconds
    recipe = parse_recipe(args.recipe)

    import bpy  # the batch command drives Blender itself

    from .blender import compat, files, pipeline, targets, writers
    from .blender.sources import check_distinct

    stage("read", 0.0)
    # BVH files are read with the strict reader first: its messages name the file and line, and
    # a pair of them is checked before Blender does any work, as 0.1 did.
    clips = {path: pipeline.read_checked(path) for path in (args.clip_a, args.clip_b)
             if input_kind(path) == "BVH"}
    if len(clips) == 2 or (args.clip_a == args.clip_b and clips):
        _check_clips(args, clips[args.clip_a], clips[args.clip_b])
    done("read")

    stage("import", 0.1)
    context = bpy.context
    base_clip = clips.get(args.clip_a if args.base == "a" else args.clip_b)  # a BVH base: its rate is the scene's
    loaded_a, loaded_b = files.load_inputs(context, args.clip_a, args.clip_b, clips,
                                           base_clip.frame_time if base_clip else None)
    source_a = files.pick_source(loaded_a, "A", args.armature_a, args.action_a)
    source_b = files.pick_source(loaded_b, "B", args.armature_b, args.action_b)
    check_distinct(source_a, source_b)
    base_source, base_loaded = (source_a, loaded_a) if args.base == "a" else (source_b, loaded_b)
    if base_loaded.clip is not None:  # a BVH base: the scene takes its rate, and both clips' range
        loaded_clips = [loaded.clip for loaded in (loaded_a, loaded_b) if loaded.clip is not None]
        pipeline.set_scene_timing(context.scene, base_loaded.clip,
                                  pipeline.scene_frame_count(base_loaded.clip, loaded_clips))
    done("import")

    stage("extract", 0.4)
    read = files.read_pair(context, loaded_a, loaded_b, source_a, source_b, args.base)
    clip_a, clip_b = read.clip_a, read.clip_b
    for note in read.notes:
        sys.stderr.write(f"pca_blend: note: {note}\n")
    _check_clips(args, clip_a, clip_b)
    done("extract")

    stage("analyze", 0.5)
    feet = None if args.feet is None else tuple(name.strip() for name in args.feet.split(","))
    pair = prepare_pair(clip_a, clip_b, base=args.base, frame_count=args.frames, align=args.align,
                        align_facing=args.align_facing, space=args.space, up=args.up, feet=feet,
                        still_a=read.still_a, still_b=read.still_b, dtw_band=args.dtw_band)
    analysis = analyze_pair(pair)
    n = choose_n_components(analysis, args.n_components, args.sigma)
    done("analyze")

    stage("clean-up", 0.52)
    result = finish_blend(pair, analysis, recipe, n, CleanupSettings(
        foot_lock=args.foot_lock, smooth_hz=args.smooth, clamp_deg=args.clamp), carry_rotations=True)
    pipeline.check_bakeable(result.clip)
    for note in result.notes:
        sys.stderr.write(f"pca_blend: warning: {note}\n")
    done("clean-up")

    figures = None  # what the blend's figures say is written only to the report
    if args.report:
        stage("figures", 0.55)
        figures = blend_figures(result)
        done("figures")

    stage("bake", 0.6)
    base_obj = base_source.obj
    if args.onto_base:
        action = targets.bake_onto_base(context, base_source, result.clip, result.clip.name)
        baked = writers.Result(base_obj, action, result.clip)
    else:  # a BVH: one key a frame from 1, as its import keys it; a rig: on its action's timeline
        result_obj = targets.bake_new_armature(context, base_source, result.clip)
        baked = writers.Result(result_obj, compat.assigned_action(result_obj), result.clip)
    done("bake")

    stage("write", 0.8)
    output_key = "bvh" if output_kind(args.output) == "BVH" else "result"
    outputs = {output_key: os.path.abspath(args.output)}
    if args.save_blend:
        outputs["blend"] = os.path.abspath(args.save_blend)
    if args.report:
        outputs["report"] = os.path.abspath(args.report)
    if args.preview:
        outputs["preview"] = os.path.abspath(args.preview)
    with staged_outputs() as staged:
        writers.write_output(context, staged, outputs[output_key], baked)
        if args.save_blend:
            pipeline.save_blend_copy(staged.fresh_path(outputs["blend"]), named=outputs["blend"])
        done("write")
        report = build_report(result, timings, {kind: json_text(path) for kind, path in outputs.items()}, {
            "figures": figures,
            "pca_blend_version": __version__,
            "blender_version": ".".join(str(v) for v in bpy.app.version),
            "result_object": baked.obj.name,
            "result_action": baked.action.name,
            "sources": {"a": _source_entry(source_a), "b": _source_entry(source_b)},
            "source_notes": list(read.notes),
        }, input_paths=(json_text(os.path.abspath(args.clip_a)), json_text(os.path.abspath(args.clip_b))))
        if args.preview:
            from .core.io.svg import preview_svg

            staged.write_text(outputs["preview"], preview_svg(result))
        if args.report:
            staged.write_text(outputs["report"], report_json(report))
    progress(1.0, f"wrote {', '.join(quote(path) for path in outputs.values())}")
    return report


def _source_entry(source) -> dict:
    """A source as the report names it: the armature and the action read."""
    return {"armature": source.obj.name, "action": source.resolved_action().name}


def error_line(error: BaseException) -> str:
    """The one line a failed run ends with (without the 'pca_blend: error: ' in front)."""
    if isinstance(error, OSError):  # what no check turned into a message of ours
        reason = error.strerror or str(error) or type(error).__name__
        return cut_message(f"{quote(error.filename)}: {reason}" if error.filename else reason)
    # A recipe error's caret drawing stays for the panel; its column is in line one.
    text = str(error) or type(error).__name__
    return cut_message(text).splitlines()[0]


@contextlib.contextmanager
def _quiet_numerics():
    """numpy's floating-point warnings never reach the terminal: a value that overflows is
    caught where it matters (a result that is not finite is an error; the report writes null)."""
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        yield


def main(argv: list[str] | None = None) -> int:
    """Entry point; `argv` excludes the program name."""
    argv = sys.argv[1:] if argv is None else argv
    # One BLAS thread also where numpy loaded before the entry point could ask (threads.py).
    with interrupts.ending_cleanly(), temporaries.recording_written(), _quiet_numerics(), \
            temporaries.blender_temporary_folder(), single_blas_thread():
        try:
            args = build_parser().parse_args(argv)
            run(args)
        except (OSError, PcaBlendError) as error:
            sys.stderr.write(f"pca_blend: error: {error_line(error)}\n")
            return EXIT_BAD_INPUT
    return EXIT_OK


def leave(code: int) -> NoReturn:
    """End the process at once with `code`, the run's work done and its files in place.

    bpy 4.2 crashes (segmentation fault) in its own exit handlers once the modules of its
    glTF exporter are loaded (a region type is freed after Python has gone), which would
    turn a finished run into exit status 139; so the batch command under the bpy module
    flushes its streams and leaves without them.
    """
    import logging

    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError, AttributeError):
            stream.flush()
    os._exit(code)
