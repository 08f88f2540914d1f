"""How fast Live re-bakes after a change of n, σ, the recipe or a clean-up setting, against
the full re-bake, at 1,247 frames (CMU 131) and about 10,000.

Run from the repository root with the bpy module (or `blender -b --python` ... `--`):

    PCA_BLEND_MOCAP_DIR=/work/shared/mocap python bench/bench_live.py [--quick] [--repeats N]

Both pairs are imported with the panel's operator and baked onto a new armature, then Live
is switched on. Each change sets the property as the panel does, then runs what Blender runs
for it in the UI: the message bus' `live.notify` (marks the result dirty, starts the timer)
and the timer's `live.run_pending` (the one re-bake); the time is from the notification to
the timer's end. In background mode timers never fire, so the bench calls the timer itself.
The full re-bake is the same path with the cache cleared first (`live_cache.clear`): the
sources read again, paired, fitted, blended, cleaned up, keyed. Both are timed alternately
in one run; the table gives the median of the repeats.

Pairs: 131_01 + 131_02, base B (1,247 frames at 120 fps); for 10k, each clip played forwards
and backwards until it has about 10,000 frames (131_02: 9,976), which keeps it continuous.
`--quick` skips the 10k pair. Exit status 0 when every goal is met, else 1.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="pca_blend_bench_blender_"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from pca_blend.core.io.bvh import read_bvh, write_bvh  # noqa: E402

PAIR = ("131_01.bvh", "131_02.bvh")
LONG_FRAMES = 10_000
# (change, goal at 1,247 frames in ms, goal at 10k in ms)
GOALS = {"n": (50, 500), "σ": (50, 500), "recipe": (50, 500), "smoothing": (100, 500)}
# What each change sets, two values alternated so every re-bake has something to do.
CHANGES = {
    "n": [{"pick_n_by_sigma": False, "n_components": 9}, {"pick_n_by_sigma": False, "n_components": 12}],
    "σ": [{"pick_n_by_sigma": True, "sigma_target": 0.9}, {"pick_n_by_sigma": True, "sigma_target": 0.95}],
    "recipe": [{"recipe": "eq11"}, {"recipe": "eq13"}],
    "smoothing": [{"use_smooth": True, "smooth_hz": 6.0}, {"use_smooth": True, "smooth_hz": 8.0}],
}
RESET = {"pick_n_by_sigma": True, "sigma_target": 0.9, "recipe": "eq11", "use_smooth": False}


def ping_pong(path: Path, frames: int, folder: Path) -> Path:
    """The clip played forwards, backwards, forwards ... to at most `frames` frames, written out."""
    clip = read_bvh(path)
    there_and_back = np.concatenate([clip.motion, clip.motion[-2:0:-1]])
    repeats = int(np.ceil(frames / len(there_and_back)))
    motion = np.concatenate([there_and_back] * repeats)
    whole = (frames // clip.frame_count) * clip.frame_count  # whole passes, so it ends at a clip end
    out = folder / f"{clip.name}_long.bvh"
    write_bvh(clip.with_motion(motion[:whole], name=f"{clip.name}_long"), out, force=True)
    return out


def set_up(path_a: Path, path_b: Path):
    """The pair imported, analysed and baked with the panel's operators, Live on; what the
    operators report ("Info: ...") is hidden, so the output stays a Markdown document."""
    from pca_blend.blender import live

    bpy.ops.wm.read_factory_settings(use_empty=True)
    settings = bpy.context.scene.pca_blend
    with contextlib.redirect_stdout(io.StringIO()):
        assert bpy.ops.pca_blend.import_pair(filepath_a=str(path_a), filepath_b=str(path_b)) == {'FINISHED'}
        assert bpy.ops.pca_blend.analyze() == {'FINISHED'}
        assert bpy.ops.pca_blend.bake() == {'FINISHED'}
    settings.live = True
    live.run_pending()
    return settings


def rebake_time(settings, values: dict, full: bool) -> float:
    """Set the values, then the message bus' notification and the timer's re-bake, timed."""
    from pca_blend.blender import live, live_cache

    for name, value in values.items():
        setattr(settings, name, value)
    if full:
        live_cache.clear()
    start = time.perf_counter()
    live.notify()
    live.run_pending()
    elapsed = time.perf_counter() - start
    if not settings.live_status.startswith("Live: '"):
        raise SystemExit(f"the re-bake failed: {settings.live_status}")
    return elapsed


def measure(settings, repeats: int) -> dict[str, tuple[float, float]]:
    """Per change, the median (cached, full) re-bake times in seconds."""
    times = {}
    for change, values in CHANGES.items():
        for name, value in RESET.items():
            setattr(settings, name, value)
        rebake_time(settings, values[0], full=True)  # settle: the change's own state baked once
        cached, full = [], []
        for repeat in range(repeats):
            cached.append(rebake_time(settings, values[(repeat + 1) % 2], full=False))
            full.append(rebake_time(settings, values[repeat % 2], full=True))
        times[change] = (statistics.median(cached), statistics.median(full))
    return times


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="only the 1,247-frame pair")
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args(argv)
    folder = os.environ.get("PCA_BLEND_MOCAP_DIR")
    if not folder or not all((Path(folder) / name).is_file() for name in PAIR):
        print("set PCA_BLEND_MOCAP_DIR to the folder with 131_01.bvh and 131_02.bvh", file=sys.stderr)
        return 2
    mocap = Path(folder)

    import pca_blend.blender as layer
    from pca_blend.blender import live

    layer.register()
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print("# pca_blend Live benchmark")
    print("")
    print(f"- python {platform.python_version()}, bpy {bpy.app.version_string}, numpy {np.__version__}, "
          f"{cores} usable cores; load average {os.getloadavg()[0]:.2f}")
    print(f"- median of {args.repeats} re-bakes each, through `live.notify` and the timer's `live.run_pending`")
    print("")
    print("| base | change | Live (ms) | goal (ms) | full re-bake (ms) | full / Live | goal |")
    print("|---|---|---:|---:|---:|---:|---|")
    ok = True
    with tempfile.TemporaryDirectory(prefix="pca_blend_bench_live_") as temporary:
        pairs = [(mocap / PAIR[0], mocap / PAIR[1], 0)]
        if not args.quick:
            pairs.append((ping_pong(mocap / PAIR[0], LONG_FRAMES, Path(temporary)),
                          ping_pong(mocap / PAIR[1], LONG_FRAMES, Path(temporary)), 1))
        for path_a, path_b, goal_index in pairs:
            settings = set_up(path_a, path_b)
            frames = read_bvh(path_b).frame_count
            for change, (cached, full) in measure(settings, args.repeats).items():
                goal = GOALS[change][goal_index]
                met = 1000 * cached <= goal
                ok &= met
                print(f"| {frames:,} frames | {change} | {1000 * cached:.0f} | ≤ {goal} | {1000 * full:.0f} | "
                      f"{full / cached:.1f}x | {'met' if met else 'NOT met'} |")
    live.unregister()  # the timer the notifications registered (it never fires in background mode)
    layer.unregister()
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
