"""The batch command against Blender's own BVH importer, side by side in one run.

Run from the repository root with the bpy module's Python:

    python bench/bench_batch.py                 # CMU 131_01 + 131_02 and a 10,000-frame pair
    python bench/bench_batch.py --repeats 1     # one run of each process, about a minute
    python bench/bench_batch.py --mocap DIR     # the real clips' folder (default $PCA_BLEND_MOCAP_DIR)

For each pair it starts, alternately and each time in a fresh process:
(a) a process that only imports A and B with Blender's BVH importer
    (``bpy.ops.import_anim.bvh``, as a user would), and
(b) ``python -m pca_blend A B -o OUT`` with the defaults,
and prints the medians of their wall times and their ratio b / a (goal: below 1.0; aim 0.8).
The 10,000-frame pair is made here from the CMU pair: each clip tiled to 10,000 frames, its
root advancing by one take's displacement each time round. Then, on the same files:
the time of each stage of a batch run (its report), the importer against pca_blend's import on
one 10,000-frame clip (in one fresh process), and pca_blend's BVH reader in MB/s against numpy's
own text readers on the file's MOTION block (goal: at least 60 MB/s).

Exit status 0 when every goal is met, 1 otherwise, 2 without the real clips.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from pca_blend.core.io.bvh import read_bvh, write_bvh  # noqa: E402
from pca_blend.core.motion.clip import Clip  # noqa: E402

RATIO_GOAL = 1.0  # the batch must take less time than importing the two files
RATIO_AIM = 0.8
READER_GOAL_MB_S = 60.0
LONG_FRAMES = 10_000
READ_REPEATS = 5
PAIR = ("131_01.bvh", "131_02.bvh")

# The baseline: what a user's import of the two files costs, in a fresh process.
IMPORT_ONLY = """
import sys
import bpy
for path in sys.argv[1:]:
    bpy.ops.import_anim.bvh(filepath=path)
"""

# One 10,000-frame clip imported both ways in one process, each into an empty file.
IMPORT_BOTH_WAYS = """
import json, sys, time
import bpy
from pca_blend.blender import pipeline
path = sys.argv[1]
times = {}
for way in ("importer", "pca_blend", "importer", "pca_blend"):
    pipeline.reset_to_empty_file()
    start = time.perf_counter()
    if way == "importer":
        with pipeline.blender_output_silenced():
            bpy.ops.import_anim.bvh(filepath=path)
    else:
        pipeline.import_bvh(bpy.context, path)
    times.setdefault(way, []).append(time.perf_counter() - start)
print(json.dumps({way: min(values) for way, values in times.items()}))
"""


def tiled(clip: Clip, frame_count: int, name: str) -> Clip:
    """The clip repeated to `frame_count` frames, its root's horizontal position advancing by
    the clip's own displacement each time round (so the walker walks on, not back)."""
    root = clip.skeleton.joints[0]
    columns = [column for column, channel in zip(clip.skeleton.channel_columns(0), root.channels)
               if channel in ("Xposition", "Zposition")]
    step = clip.motion[-1, columns] - clip.motion[0, columns]
    rounds = -(-frame_count // clip.frame_count)
    parts = []
    for index in range(rounds):
        part = clip.motion.copy()
        part[:, columns] += index * step
        parts.append(part)
    return clip.with_motion(np.concatenate(parts)[:frame_count], name=name)


def environment() -> dict:
    env = dict(os.environ)
    env.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="pca_blend_bench_blender_"))
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def timed(command: list[str], env: dict) -> float:
    """Wall time of one fresh process (its output kept off the terminal); it must succeed."""
    start = time.perf_counter()
    done = subprocess.run(command, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"bench: {' '.join(command[:3])} ... failed: {done.stderr.decode()[-400:]}")
    return wall


def side_by_side(a: Path, b: Path, out: Path, repeats: int, env: dict) -> dict:
    """Median wall times of (a) the import-only process and (b) the batch command, alternating."""
    importer, batch = [], []
    for _ in range(repeats):
        importer.append(timed([sys.executable, "-c", IMPORT_ONLY, str(a), str(b)], env))
        batch.append(timed([sys.executable, "-m", "pca_blend", str(a), str(b), "-o", str(out), "--force"], env))
    return {"importer": statistics.median(importer), "batch": statistics.median(batch),
            "importer_all": importer, "batch_all": batch}


def stage_times(a: Path, b: Path, out: Path, env: dict) -> dict:
    report = out.with_suffix(".json")
    timed([sys.executable, "-m", "pca_blend", str(a), str(b), "-o", str(out), "--force", "--report",
           str(report)], env)
    return json.loads(report.read_text(encoding="utf-8"))["timings"]


def import_both_ways(path: Path, env: dict) -> dict:
    done = subprocess.run([sys.executable, "-c", IMPORT_BOTH_WAYS, str(path)], cwd=ROOT, env=env,
                          capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _best(function, repeats: int = READ_REPEATS) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return best


def reader_speeds(path: Path) -> dict:
    """MB/s of pca_blend's reader on the whole file, and of numpy's own readers on its MOTION
    block's frame lines (the part that is numbers; the hierarchy is a few kB)."""
    text = path.read_text(encoding="utf-8")
    frames_text = text[text.index("Frame Time"):].split("\n", 1)[1]
    lines = frames_text.split("\n")
    megabytes, frame_megabytes = path.stat().st_size / 1e6, len(frames_text) / 1e6
    return {
        "reader": megabytes / _best(lambda: read_bvh(path)),
        "loadtxt": frame_megabytes / _best(lambda: np.loadtxt(lines, comments=None, ndmin=2)),
        "fromstring": frame_megabytes / _best(lambda: np.fromstring(frames_text, sep=" ")),
        "megabytes": megabytes,
    }


def machine_facts() -> list[str]:
    import bpy  # only for its version

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return [
        f"- python {platform.python_version()} ({platform.machine()}, {platform.system()})",
        f"- bpy {bpy.app.version_string}",
        f"- numpy {np.__version__}",
        f"- cpu count {os.cpu_count()} (usable {cores}); load average {load:.1f} at the start",
    ]


def verdict(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mocap", default=os.environ.get("PCA_BLEND_MOCAP_DIR"), help="folder of the CMU clips")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each process per pair (median)")
    args = parser.parse_args(argv)
    if not args.mocap or not all((Path(args.mocap) / name).is_file() for name in PAIR):
        sys.stderr.write("bench: needs the CMU clips 131_01.bvh and 131_02.bvh (--mocap or $PCA_BLEND_MOCAP_DIR)\n")
        return 2
    env = environment()
    lines = ["# Batch speed: `python -m pca_blend A B -o OUT` against Blender's BVH importer", ""]
    lines += machine_facts()
    with tempfile.TemporaryDirectory(prefix="pca_blend_bench_batch_") as folder:
        folder = Path(folder)
        cmu = tuple(Path(args.mocap) / name for name in PAIR)
        long = tuple(folder / f"long_{name}" for name in PAIR)
        for source, target in zip(cmu, long):
            write_bvh(tiled(read_bvh(source), LONG_FRAMES, target.stem), target)
        pairs = {"CMU 131_01 + 131_02": cmu, f"{LONG_FRAMES:,}-frame pair (131_01, 131_02 tiled)": long}
        measured = {label: side_by_side(*paths, folder / "out.bvh", args.repeats, env)
                    for label, paths in pairs.items()}
        stages = {label: stage_times(*paths, folder / "stages.bvh", env) for label, paths in pairs.items()}
        imports = import_both_ways(long[1], env)
        speeds = {path.name: reader_speeds(path) for path in (cmu[1], long[1])}

    ok = True
    lines += ["", f"## 1. Wall time of fresh processes (median of {args.repeats}, alternating)", "",
              "| pair | (a) import A and B with Blender's importer (s) | (b) `python -m pca_blend A B -o OUT` (s) "
              "| b / a | goal |",
              "|---|---:|---:|---:|---|"]
    for label, times in measured.items():
        ratio = times["batch"] / times["importer"]
        ok &= ratio < RATIO_GOAL
        lines.append(f"| {label} | {times['importer']:.2f} | {times['batch']:.2f} | {ratio:.2f} | "
                     f"below {RATIO_GOAL:.1f} (aim {RATIO_AIM:.1f}): {verdict(ratio < RATIO_GOAL)} |")
    lines += ["", "Every run: " + "; ".join(
        f"{label}: a " + ", ".join(f"{t:.2f}" for t in times["importer_all"]) + " / b "
        + ", ".join(f"{t:.2f}" for t in times["batch_all"]) for label, times in measured.items())]

    lines += ["", "## 2. Stages of one batch run (its report's timings, seconds)", "",
              "| stage | " + " | ".join(stages) + " |", "|---|" + "---:|" * len(stages)]
    names = list(next(iter(stages.values())))
    for name in names:
        lines.append(f"| {name} | " + " | ".join(f"{timings.get(name, 0.0):.2f}" for timings in stages.values())
                     + " |")
    lines.append("| **sum of stages** | " + " | ".join(f"**{sum(t.values()):.2f}**" for t in stages.values())
                 + " |")

    lines += ["", f"## 3. One {LONG_FRAMES:,}-frame clip imported, in one process (best of 2)", "",
              "| way | seconds |", "|---|---:|",
              f"| Blender's importer (`bpy.ops.import_anim.bvh`) | {imports['importer']:.2f} |",
              f"| `pipeline.import_bvh` (importer on a one-frame copy, keys in bulk) | {imports['pca_blend']:.2f} |",
              f"| importer / pca_blend | {imports['importer'] / imports['pca_blend']:.1f}x |"]

    lines += ["", f"## 4. Reading BVH (best of {READ_REPEATS})", "",
              "| file | MB | pca_blend reader, whole file (MB/s) | np.loadtxt, frame lines (MB/s) "
              "| np.fromstring, frame lines (MB/s) | goal |",
              "|---|---:|---:|---:|---:|---|"]
    for name, speed in speeds.items():
        ok &= speed["reader"] >= READER_GOAL_MB_S
        lines.append(f"| {name} | {speed['megabytes']:.2f} | {speed['reader']:.0f} | {speed['loadtxt']:.0f} | "
                     f"{speed['fromstring']:.0f} | at least {READER_GOAL_MB_S:.0f} MB/s: "
                     f"{verdict(speed['reader'] >= READER_GOAL_MB_S)} |")
    lines += ["", f"All goals: {verdict(ok)}"]
    print("\n".join(lines))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
