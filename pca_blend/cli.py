"""The batch command: the panel's pipeline from a shell, under the bpy module or Blender.

    python -m pca_blend A.bvh B.bvh -o OUT.bvh [options]
    blender -b --python pca_blend/batch.py -- A.bvh B.bvh -o OUT.bvh [options]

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

import numpy as np

from . import __version__
from .core.io import interrupts, temporaries
from .core.io.atomic import check_free_space, check_writable, staged_outputs
from .core.io.inputs import check_frames, check_input_file
from .core.io.messages import cut_message, json_text, quote
from .core.io.paths import check_outputs_apart
from .core.align.modes import ALIGN_MODES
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

EXIT_OK = 0
EXIT_BAD_INPUT = 2

# Generous sizes of the outputs, for the free-space check before any work: a BVH value takes
# at most about 20 characters (measured: 15.6 on the CMU pair); a .blend keeps three actions
# of keys (measured: 9 bytes a key on the CMU pair); the report and the picture stay small.
_BVH_BYTES_PER_VALUE = 26
_BLEND_BYTES_PER_KEY = 150
_FIXED_BYTES = {"bvh": 1 << 20, "blend": 8 << 20, "report": 4 << 20, "preview": 8 << 20}


class _ArgumentParser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as for every other bad input
        raise PcaBlendError(message)


def build_parser() -> argparse.ArgumentParser:
    parser = _ArgumentParser(
        prog="pca_blend",
        description="Blend two BVH clips with PCA (Jung & Lee) and write the result.",
    )
    parser.add_argument("clip_a", metavar="A.bvh", help="clip A")
    parser.add_argument("clip_b", metavar="B.bvh", help="clip B")
    parser.add_argument("-o", "--output", required=True, metavar="OUT.bvh", help="the blended clip")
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
    parse_recipe(args.recipe)
    check_request(args.base, args.align, args.space, args.frames)
    if args.feet is not None and not all(name.strip() for name in args.feet.split(",")):
        raise PcaBlendError(f"--feet needs ankle joint names separated by commas, got {args.feet!r}")
    outputs = _outputs(args)
    if any(not path.strip() for path in outputs.values()):
        raise PcaBlendError("an output path is empty")
    for path in (args.clip_a, args.clip_b):
        check_input_file(path)
    check_outputs_apart({"A": args.clip_a, "B": args.clip_b}, outputs)
    for flag, path in outputs.items():
        # Blender saves through "NAME@" beside its target: that name must fit the file system too.
        check_writable(path, force=args.force, side_names=("@",) if flag == "--save-blend" else ())


def _outputs(args) -> dict[str, str]:
    """Each output the command was asked for, by its flag."""
    flags = {"-o": args.output, "--report": args.report, "--save-blend": args.save_blend, "--preview": args.preview}
    return {flag: path for flag, path in flags.items() if path is not None}


def _check_room(args, clip_a, clip_b) -> None:
    """Enough free space for every output, from generous estimates of their sizes."""
    base = clip_a if args.base == "a" else clip_b
    values = base.frame_count * base.motion.shape[1]
    keys = (clip_a.frame_count + clip_b.frame_count + base.frame_count) * base.motion.shape[1]
    estimates = {
        "-o": _FIXED_BYTES["bvh"] + _BVH_BYTES_PER_VALUE * values,
        "--save-blend": _FIXED_BYTES["blend"] + _BLEND_BYTES_PER_KEY * keys,
        "--report": _FIXED_BYTES["report"],
        "--preview": _FIXED_BYTES["preview"],
    }
    check_free_space({path: estimates[flag] for flag, path in _outputs(args).items()})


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

    from .blender import pipeline

    stage("read", 0.0)
    clip_a = pipeline.read_checked(args.clip_a)
    clip_b = pipeline.read_checked(args.clip_b)
    # Fail on a skeleton mismatch or an impossible n before Blender does any work.
    from .core.motion.skeletons import check_same_layout

    check_same_layout(clip_a, clip_b)
    _check_room(args, clip_a, clip_b)
    if args.feet is not None:
        from .core.gait.feet import find_feet
        from .core.motion.axes import find_up_axis

        base_skeleton = (clip_a if args.base == "a" else clip_b).skeleton
        find_feet(base_skeleton, args.up or find_up_axis(base_skeleton), [n.strip() for n in args.feet.split(",")])
    K = clip_a.skeleton.rotation_columns().size
    if args.n_components is not None and args.n_components > K:
        raise PcaBlendError(f"--n must be between 0 and K={K}, got {args.n_components}")
    base_clip = clip_a if args.base == "a" else clip_b
    nyquist = 0.5 / base_clip.frame_time
    if args.smooth is not None and args.smooth >= nyquist:
        raise PcaBlendError(f"--smooth {args.smooth:g} Hz must be below half the base clip's frame rate "
                            f"({nyquist:g} Hz for {base_clip.source})")
    done("read")

    stage("import", 0.1)
    pipeline.reset_to_empty_file()
    context = bpy.context
    obj_a, obj_b = pipeline.import_bvh_pair(context, args.clip_a, args.clip_b, args.base)
    done("import")

    stage("extract", 0.4)
    source_a, source_b = pipeline.extract_clip(obj_a), pipeline.extract_clip(obj_b)
    done("extract")

    stage("analyze", 0.5)
    feet = None if args.feet is None else tuple(name.strip() for name in args.feet.split(","))
    pair = prepare_pair(source_a, source_b, base=args.base, frame_count=args.frames, align=args.align,
                        align_facing=args.align_facing, space=args.space, up=args.up, feet=feet)
    analysis = analyze_pair(pair)
    n = choose_n_components(analysis, args.n_components, args.sigma)
    done("analyze")

    stage("clean-up", 0.52)
    result = finish_blend(pair, analysis, recipe, n, CleanupSettings(
        foot_lock=args.foot_lock, smooth_hz=args.smooth, clamp_deg=args.clamp))
    pipeline.check_bakeable(result.clip)
    for note in result.notes:
        sys.stderr.write(f"pca_blend: warning: {note}\n")
    done("clean-up")

    stage("figures", 0.55)
    figures = blend_figures(result)
    done("figures")

    stage("bake", 0.6)
    base_obj = obj_a if args.base == "a" else obj_b
    result_obj = pipeline.bake_result(context, base_obj, result.clip)
    done("bake")

    stage("write", 0.8)
    outputs = {"bvh": os.path.abspath(args.output)}
    if args.save_blend:
        outputs["blend"] = os.path.abspath(args.save_blend)
    if args.report:
        outputs["report"] = os.path.abspath(args.report)
    if args.preview:
        outputs["preview"] = os.path.abspath(args.preview)
    with staged_outputs() as staged:
        staged.write_text(outputs["bvh"], pipeline.bvh_text(result_obj))
        if args.save_blend:
            pipeline.save_blend_copy(staged.fresh_path(outputs["blend"]), named=outputs["blend"])
        done("write")
        report = build_report(result, timings, {kind: json_text(path) for kind, path in outputs.items()}, {
            "figures": figures,
            "pca_blend_version": __version__,
            "blender_version": ".".join(str(v) for v in bpy.app.version),
            "result_object": result_obj.name,
        }, input_paths=(json_text(os.path.abspath(args.clip_a)), json_text(os.path.abspath(args.clip_b))))
        if args.preview:
            from .core.io.svg import preview_svg

            staged.write_text(outputs["preview"], preview_svg(result))
        if args.report:
            staged.write_text(outputs["report"], report_json(report))
    progress(1.0, f"wrote {', '.join(quote(path) for path in outputs.values())}")
    return report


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
    with interrupts.ending_cleanly(), temporaries.recording_written(), _quiet_numerics(), \
            temporaries.blender_temporary_folder():
        try:
            args = build_parser().parse_args(argv)
            run(args)
        except (OSError, PcaBlendError) as error:
            sys.stderr.write(f"pca_blend: error: {error_line(error)}\n")
            return EXIT_BAD_INPUT
    return EXIT_OK
