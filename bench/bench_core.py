"""The numpy core at scale: a 100k-frame blend, the PCA on a million frames, the time warp.

Run from the repository root (numpy only; bpy is not needed):

    python bench/bench_core.py            # full run, a few minutes on 2 cores
    python bench/bench_core.py --quick    # smoke run: a tenth of the sizes

Every figure is measured in a fresh subprocess, so its peak memory (the child's
``ru_maxrss``: everything it held at once, the inputs included) is its own, and printed
next to its goal (README, "Core at scale"):

1. **The core on a pair of 100k-frame clips**: `blend_clips` (pairing, PCA, recipe,
   clean-up with the foot lock) and `blend_figures`, default settings. Two pairs: the
   samples tiled to 100,000 frames with the root walking on (gait cycles, so the `cycle`
   alignment runs and the feet lock), and a seeded motion on the samples' skeleton with no
   gait cycles (the alignment falls back to `resample`).
2. **The PCA on 1M frames x K = 180** (`fit_pca` of two seeded 1,000,000 x 180 clips, 2.9 GB
   of input): seconds, and peak memory against the input's size. Beside it 0.1's PCA
   (stacked and centred copies) at 100,000 frames, where it still fits.
3. **The time warp at 10k, 20k and 40k frames** (`warp_times`, 60 Hz, the samples' rotation
   features, the other clip a smoothly warped copy): seconds and the ratio to 10k. Beside
   it 0.1's full time warp at 10k frames (read from git history, when there is one).

Exit status 0 when every figure meets its goal, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

CORE_SECONDS, CORE_BYTES = 15.0, 2e9  # the goal for a 100k-frame pair
PCA_SECONDS, PCA_MEMORY_RATIO = 5.0, 2.0  # 1M x 180: seconds, peak memory / input
DTW_LINEAR_SLACK = 1.5  # 40k may take at most this times 4x the 10k time and still count as linear
OLD_COMMIT = "f47a173"  # the last commit before the core was made linear (issue 10)


# --- the measurements, each run in its own process ------------------------------------------


def _tiled(clip, frame_count: int):
    """The clip repeated to ``frame_count`` frames, its root walking on by one loop's advance
    each time (up stays), so a long walk keeps its gait cycles and its feet their steps."""
    skeleton = clip.skeleton
    root_positions = [c for c, channel in zip(skeleton.channel_columns(0), skeleton.joints[0].channels)
                      if channel.endswith("position")]
    motion = clip.motion
    advance = motion[-1, root_positions] - motion[0, root_positions] + (motion[-1, root_positions]
                                                                        - motion[-2, root_positions])
    advance[1] = 0.0  # the samples stand Y up
    repeats = -(-frame_count // clip.frame_count)
    tiles = np.tile(motion, (repeats, 1))
    tiles[:, root_positions] += np.repeat(np.arange(repeats), clip.frame_count)[:, None] * advance
    return clip.with_motion(tiles[:frame_count], source=f"{clip.name}_x{repeats}.bvh")


def _seeded(clip, frame_count: int, seed: int):
    """Smooth seeded motion on the clip's skeleton: sums of sines in the upper body, the root
    and legs held still while the root glides on, so the feet take no step: no gait cycle."""
    rng = np.random.default_rng(seed)
    time_s = np.arange(frame_count)[:, None] * clip.frame_time
    motion = np.zeros((frame_count, clip.skeleton.channel_count))
    for _ in range(3):
        frequency = rng.uniform(0.2, 1.5, motion.shape[1])
        phase = rng.uniform(0.0, 2.0 * np.pi, motion.shape[1])
        motion += rng.uniform(0.05, 0.25, motion.shape[1]) * np.sin(2 * np.pi * frequency * time_s + phase)  # radians
    skeleton = clip.skeleton
    for index, joint in enumerate(skeleton.joints):  # the root and the legs hold the first pose: no steps
        if joint.parent < 0 or any(part in joint.name for part in ("Leg", "Foot", "Toe")):
            motion[:, skeleton.channel_columns(index)] = clip.motion[0, skeleton.channel_columns(index)]
    positions = skeleton.position_columns()
    motion[:, positions[2]] += 100.0 * time_s[:, 0]  # the root glides along +Z, too fast to stand
    return clip.with_motion(motion, source=f"seeded_{seed}.bvh")


def _samples():
    from pca_blend.core.io.bvh import read_bvh

    return read_bvh(ROOT / "sample_bvh" / "walk_a.bvh"), read_bvh(ROOT / "sample_bvh" / "walk_b.bvh")


def measure_core(frame_count: int, kind: str) -> dict:
    from pca_blend.core.method.blend import BlendSettings, blend_clips
    from pca_blend.core.method.figures import blend_figures

    a, b = _samples()
    if kind == "walk":
        a, b = _tiled(a, frame_count), _tiled(b, frame_count)
    else:
        a, b = _seeded(a, frame_count, 1), _seeded(b, frame_count, 2)
    start = time.perf_counter()
    result = blend_clips(a, b, BlendSettings())
    blended = time.perf_counter()
    blend_figures(result)
    done = time.perf_counter()
    return {"seconds": done - start, "blend_seconds": blended - start, "figures_seconds": done - blended,
            "mode": result.pair.pairing.mode, "analysis_frames": result.pair.frame_count,
            "K": result.analysis.channel_count, "locked_frames": result.cleanup.foot_lock.locked_frames
            if result.cleanup.foot_lock is not None else 0}


def measure_pca(frame_count: int, channels: int, old: bool) -> dict:
    from pca_blend.core.method.analysis import fit_pca

    rng = np.random.default_rng(0)
    a = rng.standard_normal((frame_count, channels))
    b = rng.standard_normal((frame_count, channels))
    b += 0.1
    fit = _old_fit_pca if old else fit_pca
    start = time.perf_counter()
    fit(a, b)
    return {"seconds": time.perf_counter() - start, "input_bytes": a.nbytes + b.nbytes}


def _old_fit_pca(a: np.ndarray, b: np.ndarray):
    """0.1's analysis, as it stood: X stacked, then centred whole, then its covariance."""
    stacked = np.vstack([a, b])
    mean = stacked.mean(axis=0)
    constant = np.all(stacked == stacked[0], axis=0)
    mean[constant] = stacked[0, constant]
    centered = stacked - mean
    return np.linalg.eigh(centered.T @ centered / (stacked.shape[0] - 1))


def _warp_features(frame_count: int):
    """60 Hz rotation features of the tiled sample walk B, and of a copy warped smoothly in time
    (up to 0.4 s off, ends kept)."""
    from pca_blend.core.align.dtw import rotation_features
    from pca_blend.core.align.modes import sample_frames
    from pca_blend.core.method.spaces import layout_of, poses_from_angles
    from pca_blend.core.rotations.euler import unwrap

    _, b = _samples()
    clip = _tiled(b, frame_count)
    layout = layout_of(clip.skeleton)
    angles = unwrap(clip.rotations)
    frames = np.arange(frame_count, dtype=float)
    warp = frames + 24.0 * np.sin(2 * np.pi * frames / 3000.0) * np.sin(np.pi * frames / (frame_count - 1))
    features = []
    for values in (angles, sample_frames(angles, warp)):
        poses = poses_from_angles(layout, values)
        features.append(rotation_features(poses.rotations, poses.angles[:, layout.single_columns]))
    return np.arange(frame_count) * clip.frame_time, features


def measure_dtw(frame_count: int, old: bool) -> dict:
    times, (reference, other) = _warp_features(frame_count)
    if old:
        module = _old_dtw()
        if module is None:
            return {"seconds": None}
        warp = module.warp_times
        start = time.perf_counter()
        warp(times, reference, times, other)
    else:
        from pca_blend.core.align.dtw import warp_times

        start = time.perf_counter()
        warp_times(times, reference, times, other)
    return {"seconds": time.perf_counter() - start}


def _old_dtw():
    """0.1's dtw.py from git history, loaded as a module of its own (None without git)."""
    try:
        text = subprocess.run(["git", "-C", str(ROOT), "show", f"{OLD_COMMIT}:pca_blend/core/align/dtw.py"],
                              capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    folder = Path(tempfile.mkdtemp(prefix="pca_blend_bench_"))
    (folder / "old_dtw.py").write_text(text.replace("from ..errors import", "from pca_blend.core.errors import"))
    sys.path.insert(0, str(folder))
    import old_dtw

    return old_dtw


def child(task: str, arguments: list[str]) -> None:
    """Run one measurement and print it, with this process' peak memory, as JSON."""
    if task == "core":
        figures = measure_core(int(arguments[0]), arguments[1])
    elif task == "pca":
        figures = measure_pca(int(arguments[0]), int(arguments[1]), arguments[2] == "old")
    else:
        figures = measure_dtw(int(arguments[0]), arguments[1] == "old")
    usage = resource.getrusage(resource.RUSAGE_SELF)
    figures["peak_bytes"] = usage.ru_maxrss * 1024  # kB on Linux
    figures["process_cpu_seconds"] = usage.ru_utime + usage.ru_stime  # the whole process, setup included
    print(json.dumps(figures))


def run_child(*arguments, one_thread: bool = False) -> dict:
    """One measurement in a fresh process; ``one_thread`` keeps BLAS to one thread (OpenBLAS
    threads that wait by spinning lose most of their time on a machine busy with other jobs)."""
    environment = dict(os.environ)
    if one_thread:
        environment.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    completed = subprocess.run([sys.executable, __file__, "--child", *map(str, arguments)],
                               capture_output=True, text=True, env=environment)
    if completed.returncode:
        return {"error": completed.stderr.strip().splitlines()[-1] if completed.stderr.strip() else "failed"}
    return json.loads(completed.stdout.strip().splitlines()[-1])


# --- the document ---------------------------------------------------------------------------


def _gb(value: float) -> str:
    return f"{value / 1e9:.2f} GB"


def verdict(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a tenth of the sizes (goals not checked)")
    parser.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        child(args.child[0], args.child[1:])
        return 0

    scale = 10 if args.quick else 1
    core_frames, pca_frames = 100_000 // scale, 1_000_000 // scale
    dtw_frames = [10_000 // scale, 20_000 // scale, 40_000 // scale]
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print("# The core at scale\n")
    print(f"- python {platform.python_version()}, numpy {np.__version__}, {cores} usable cores, "
          f"load average {load:.1f} at the start")
    print("- each figure from a fresh subprocess; peak memory is its ru_maxrss (inputs included); process CPU is its "
          "user + system time, setup (reading, tiling, generating the inputs) included: under load from other "
          "jobs the wall seconds grow, the CPU seconds much less\n")
    passed = []

    print(f"## 1. The core on a pair of {core_frames:,}-frame clips\n")
    print("| pair | alignment | analysis frames | K | blend (s) | figures (s) | total (s) | goal (s) "
          "| process CPU (s) | peak memory | goal |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for kind, label in (("walk", "samples tiled (gait cycles)"), ("seeded", "seeded motion (no gait cycles)")):
        for one_thread in (False, True):
            shown = label + (", 1 BLAS thread" if one_thread else "")
            figures = run_child("core", core_frames, kind, one_thread=one_thread)
            if "error" in figures:
                print(f"| {shown} | error: {figures['error']} |")
                passed.append(False)
                continue
            ok = figures["seconds"] <= CORE_SECONDS and figures["peak_bytes"] <= CORE_BYTES
            if not one_thread:
                passed.append(ok)
            print(f"| {shown} | {figures['mode']} | {figures['analysis_frames']:,} | {figures['K']} "
                  f"| {figures['blend_seconds']:.1f} | {figures['figures_seconds']:.1f} | **{figures['seconds']:.1f}** "
                  f"| {CORE_SECONDS:g} | {figures['process_cpu_seconds']:.1f} | **{_gb(figures['peak_bytes'])}** "
                  f"| {_gb(CORE_BYTES)} |")
    print()

    print(f"## 2. The PCA on {pca_frames:,} frames a clip x K = 180\n")
    print("| code | frames a clip | input | seconds | goal (s) | process CPU (s) | peak memory | peak / input | goal |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    rows = [("now (one pass, blocks)", pca_frames, "new", False), ("now, 1 BLAS thread", pca_frames, "new", True),
            ("now (one pass, blocks)", pca_frames // 10, "new", False),
            ("0.1 (stacked, centred)", pca_frames // 10, "old", False)]
    pca_ok = []
    for label, frames, which, one_thread in rows:
        figures = run_child("pca", frames, 180, which, one_thread=one_thread)
        if "error" in figures:
            print(f"| {label} | {frames:,} | error: {figures['error']} |")
            continue
        ratio = figures["peak_bytes"] / figures["input_bytes"]
        checked = frames == pca_frames and which == "new"
        goal_s, goal_m = (f"{PCA_SECONDS:g}", f"{PCA_MEMORY_RATIO:g}") if checked else ("", "")
        if checked:
            pca_ok.append(figures["seconds"] <= PCA_SECONDS and ratio <= PCA_MEMORY_RATIO)
        print(f"| {label} | {frames:,} | {_gb(figures['input_bytes'])} | {figures['seconds']:.2f} | {goal_s} "
              f"| {figures['process_cpu_seconds']:.1f} | {_gb(figures['peak_bytes'])} | {ratio:.2f} | {goal_m} |")
    passed.append(any(pca_ok))  # met with the BLAS threads as they come, or with one
    print()

    print("## 3. The time warp (60 Hz, band 1 s)\n")
    print("| code | frames | seconds | / 10k time | / 10k frames |")
    print("|---|---:|---:|---:|---:|")
    times = []
    for frames in dtw_frames:
        figures = run_child("dtw", frames, "new")
        seconds = figures.get("seconds")
        times.append(seconds)
        ratio = f"{seconds / times[0]:.2f}" if seconds and times[0] else ""
        shown = f"{seconds:.2f}" if seconds is not None else figures.get("error", "")
        print(f"| now (banded) | {frames:,} | {shown} | {ratio} | {frames / dtw_frames[0]:g} |")
    old = run_child("dtw", dtw_frames[0], "old")
    if old.get("seconds") is not None:
        print(f"| 0.1 (full search) | {dtw_frames[0]:,} | {old['seconds']:.2f} | "
              f"{old['seconds'] / times[0]:.2f} | 1 |")
    linear = all(times) and times[-1] <= DTW_LINEAR_SLACK * 4 * times[0]
    passed.append(linear)
    print()

    print("## Verdicts\n")
    labels = ["core, walk pair", "core, seeded pair", "PCA on 1M x 180 (either thread setting)", "time warp linear in F"]
    for label, ok in zip(labels, passed):
        print(f"- {label}: {verdict(ok)}")
    if args.quick:
        print("\n(quick run: sizes a tenth of the goals', verdicts for information only)")
        return 0
    return 0 if all(passed) else 1


if __name__ == "__main__":
    sys.exit(main())
