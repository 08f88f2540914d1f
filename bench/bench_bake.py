"""How fast pca_blend bakes clips into Blender, against the naive way, and a batch run by stage.

Run from the repository root with the bpy module (or `blender -b --python` ... `--`):

    python bench/bench_bake.py            # full run: 250 and 1,000 frames, 10,000-frame batch
    python bench/bench_bake.py --quick    # smoke run: 50 and 200 frames, 1,000-frame batch

Part 1 bakes one clip onto a 60-bone armature two ways: pca_blend's bulk way
(`channels.write_clip`: `keyframe_points.add` and `foreach_set`) and the naive way (per frame,
set every pose bone's `rotation_euler`, and the root's `location`, then `keyframe_insert` per
bone). Both key the same values into fresh actions on the same armature; their F-curves are
compared key by key. The naive way is timed only for setting and keying: its pose-space values
are computed before the timer starts, which favours it, so the ratio is a lower bound.

Part 2 runs the batch command (`pca_blend.cli.run`) on two 10,000-frame clips and prints the
time of each stage.

Exit status 0 when the 1,000-frame bake is at least 100x faster than the naive way and both
ways key the same values, else 1 (the quick run checks only the values).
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

# Importing bpy writes into Blender's user folders: keep the user's own config untouched.
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="pca_blend_bench_blender_"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from pca_blend.blender import channels, compat, pipeline  # noqa: E402
from pca_blend.cli import build_parser, run  # noqa: E402
from pca_blend.core.rotations.continuity import make_continuous  # noqa: E402
from pca_blend.core.rotations.euler import euler_to_matrix, matrix_to_euler  # noqa: E402
from pca_blend.core.io.bvh import write_bvh  # noqa: E402
from pca_blend.core.motion.clip import Clip, Joint, Skeleton  # noqa: E402
from pca_blend.core.progress import no_progress  # noqa: E402

REQUIRED_SPEEDUP = 100.0  # at 1,000 frames the bulk bake must be at least this much faster
CHECKED_FRAME_COUNT = 1000
VALUE_TOLERANCE = 1e-6  # both ways store float32; identical inputs should give identical keys
BULK_REPEATS = 5  # the bulk bake is quick and noisy: report the median of several runs
FRAME_TIME = 1.0 / 30.0
LINEAR = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items["LINEAR"].value

ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
JOINT_CHANNELS = ("Zrotation", "Xrotation", "Yrotation")
# (chain name, length, direction of its bones): 1 root + 11 + 4 * 12 = 60 joints.
CHAINS = (
    ("Spine", 11, (0.0, 1.0, 0.0)),
    ("LeftArm", 12, (1.0, 0.3, 0.0)),
    ("RightArm", 12, (-1.0, 0.3, 0.0)),
    ("LeftLeg", 12, (0.3, -1.0, 0.1)),
    ("RightLeg", 12, (-0.3, -1.0, 0.1)),
)
BONE_LENGTH = 5.0
CHEST = 8  # the spine joint the arms hang from


# --- synthetic data ------------------------------------------------------------------------


def build_skeleton() -> Skeleton:
    """60 joints: a root with 6 channels and five chains of joints with 3 rotation channels.

    The arms hang from the spine's ninth joint and the legs from the root, as on a body; every
    bone has length, since Blender drops or nudges zero-length bones.
    """
    joints = [Joint("Hips", -1, np.zeros(3), ROOT_CHANNELS)]
    spine: list[int] = []  # indices of the spine's joints, filled by the first chain
    for chain, length, direction in CHAINS:
        step = BONE_LENGTH * np.array(direction) / np.linalg.norm(direction)
        parent = spine[CHEST] if chain.endswith("Arm") else 0
        for link in range(length):
            end_site = step.copy() if link == length - 1 else None
            joints.append(Joint(f"{chain}{link:02d}", parent, step.copy(), JOINT_CHANNELS, end_site))
            parent = len(joints) - 1
            if chain == "Spine":
                spine.append(parent)
    return _depth_first(joints)


def _depth_first(joints: list[Joint]) -> Skeleton:
    """The joints reordered depth-first (the order a BVH file lists them), parents renumbered."""
    children: list[list[int]] = [[] for _ in joints]
    for index, joint in enumerate(joints[1:], start=1):
        children[joint.parent].append(index)
    order, stack = [], [0]
    while stack:
        index = stack.pop()
        order.append(index)
        stack.extend(reversed(children[index]))
    new_index = {old: new for new, old in enumerate(order)}
    return Skeleton(tuple(
        Joint(joints[old].name, -1 if joints[old].parent < 0 else new_index[joints[old].parent],
              joints[old].offset, joints[old].channels, joints[old].end_site)
        for old in order
    ))


def make_clip(skeleton: Skeleton, frame_count: int, seed: int, name: str) -> Clip:
    """Smooth, seeded motion: each channel a sum of three sines; Euler middle angles stay
    within ±45° so no joint comes near gimbal lock."""
    rng = np.random.default_rng(seed)
    channel_count = skeleton.channel_count
    time_s = np.arange(frame_count)[:, None] * FRAME_TIME
    motion = np.zeros((frame_count, channel_count))
    for _ in range(3):
        frequency = rng.uniform(0.2, 1.5, channel_count)  # Hz
        phase = rng.uniform(0.0, 2.0 * np.pi, channel_count)
        amplitude = rng.uniform(0.05, 0.25, channel_count)  # radians
        motion += amplitude * np.sin(2.0 * np.pi * frequency * time_s + phase)
    positions = skeleton.position_columns()
    motion[:, positions] *= 40.0  # file units, not radians
    motion[:, positions[2]] += 30.0 * time_s[:, 0]  # the root walks along +Z
    return Clip(name, skeleton, FRAME_TIME, motion, source=f"{name}.bvh")


# --- part 1: bulk versus naive bake --------------------------------------------------------


def pose_values(obj: bpy.types.Object, clip: Clip) -> dict[str, dict[str, np.ndarray]]:
    """Per bone, the (F, 3) pose-space values the naive way keys: the same maths as
    `channels.write_clip` (R_pose = M0⁻¹ · R_file · M0, root location M0⁻¹ · (p - offset))."""
    axes_inverse = channels.file_axes().T
    skeleton = clip.skeleton
    values: dict[str, dict[str, np.ndarray]] = {}
    for index, joint in enumerate(skeleton.joints):
        pose_bone = obj.pose.bones[joint.name]
        rest = axes_inverse @ np.array(obj.data.bones[joint.name].matrix_local.to_3x3(), dtype=float)
        u, _, vt = np.linalg.svd(rest)
        rest = u @ vt  # nearest true rotation of the float32 rest matrix
        columns = skeleton.channel_columns(index)
        entry = {}
        rotation_columns = [c for c, ch in zip(columns, joint.channels) if ch.endswith("rotation")]
        mode = pose_bone.rotation_mode
        pose_rotations = rest.T @ euler_to_matrix(clip.motion[:, rotation_columns], joint.rotation_order) @ rest
        ordered = make_continuous(matrix_to_euler(pose_rotations, mode[::-1]), mode[::-1])
        xyz = np.empty_like(ordered)
        xyz[:, ["XYZ".index(axis) for axis in mode[::-1]]] = ordered  # Blender's x, y, z slots
        entry["rotation_euler"] = xyz
        if joint.has_position:
            positions = np.tile(joint.offset, (clip.frame_count, 1))
            for column, channel in zip(columns, joint.channels):
                if channel.endswith("position"):
                    positions[:, "XYZ".index(channel[0])] = clip.motion[:, column]
            entry["location"] = (positions - joint.offset) @ rest
        values[joint.name] = entry
    return values


def bake_naive(obj: bpy.types.Object, values: dict[str, dict[str, np.ndarray]], frame_count: int,
               action_name: str) -> bpy.types.Action:
    """The baseline: per frame, set every pose bone and call keyframe_insert per bone."""
    action = compat.assign_new_action(obj, action_name)
    pose_bones = [(obj.pose.bones[name], name, entry) for name, entry in values.items()]
    for frame_index in range(frame_count):
        frame = frame_index + 1  # file frame 0 is Blender frame 1, as the importer does
        for pose_bone, name, entry in pose_bones:
            for prop, array in entry.items():
                setattr(pose_bone, prop, array[frame_index])
                pose_bone.keyframe_insert(prop, frame=frame, group=name)
    return action


def bake_keys_only(obj: bpy.types.Object, values: dict[str, dict[str, np.ndarray]], frame_count: int,
                   action_name: str) -> bpy.types.Action:
    """write_clip's way of writing F-curves without its Euler conversion: from the same
    precomputed values as the naive way, so the two ways of keying compare directly."""
    action = compat.assign_new_action(obj, action_name)
    frames = np.arange(frame_count, dtype=float) + 1
    co = np.empty(2 * frame_count, dtype=np.float32)
    co[0::2] = frames
    linear = np.full(frame_count, LINEAR, dtype=np.int32)
    for name, entry in values.items():
        for prop, array in entry.items():
            data_path = f'pose.bones["{bpy.utils.escape_identifier(name)}"].{prop}'
            for axis in range(3):
                curve = compat.new_fcurve(obj, data_path, axis, name)
                curve.keyframe_points.add(frame_count)
                co[1::2] = array[:, axis]
                curve.keyframe_points.foreach_set("co", co)
                curve.keyframe_points.foreach_set("interpolation", linear)
                curve.update()
    return action


def curve_keys(obj: bpy.types.Object) -> dict[tuple[str, int], np.ndarray]:
    """(data path, index) -> (n, 2) keyframe coordinates of the assigned action's F-curves."""
    keys = {}
    for curve in compat.fcurves_of(obj):
        co = np.empty(2 * len(curve.keyframe_points), dtype=np.float32)
        curve.keyframe_points.foreach_get("co", co)
        keys[(curve.data_path, curve.array_index)] = co.reshape(-1, 2)
    return keys


def key_difference(bulk: dict, naive: dict) -> float:
    """Largest absolute difference between the two ways' keys (inf if the curves or frames differ)."""
    if bulk.keys() != naive.keys():
        return float("inf")
    worst = 0.0
    for key, co in bulk.items():
        other = naive[key]
        if co.shape != other.shape or not np.array_equal(co[:, 0], other[:, 0]):
            return float("inf")
        worst = max(worst, float(np.abs(co[:, 1].astype(float) - other[:, 1]).max()))
    return worst


def _median_time(obj: bpy.types.Object, repeats: int, bake) -> tuple[float, dict]:
    """Median seconds of `repeats` calls of bake(name) -> action, and the last run's keys;
    every action but the last is removed again."""
    times = []
    for repeat in range(repeats):
        start = time.perf_counter()
        action = bake(f"bench_{repeat}")
        times.append(time.perf_counter() - start)
        keys = curve_keys(obj)
        bpy.data.actions.remove(action)
    return statistics.median(times), keys


def measure_bake(obj: bpy.types.Object, clip: Clip) -> dict:
    """Bulk and naive bakes of `clip` onto fresh actions of `obj`, their keys compared."""
    frame_count = clip.frame_count
    bulk, bulk_keys = _median_time(obj, BULK_REPEATS, lambda name: channels.write_clip(obj, clip, name))

    # Not part of the naive way's time (which favours it); timed alone for the breakdown.
    conversion_times = []
    for _ in range(BULK_REPEATS):
        start = time.perf_counter()
        values = pose_values(obj, clip)
        conversion_times.append(time.perf_counter() - start)
    conversion = statistics.median(conversion_times)
    keys_only, keys_only_keys = _median_time(
        obj, BULK_REPEATS, lambda name: bake_keys_only(obj, values, frame_count, name))
    naive, naive_keys = _median_time(obj, 1, lambda name: bake_naive(obj, values, frame_count, name))
    return {
        "frames": frame_count,
        "bones": len(clip.skeleton.joints),
        "curves": len(bulk_keys),
        "keys": sum(len(co) for co in bulk_keys.values()),
        "bulk": bulk,
        "naive": naive,
        "calls": frame_count * sum(len(entry) for entry in values.values()),
        "ratio": naive / bulk,
        "difference": max(key_difference(bulk_keys, naive_keys), key_difference(bulk_keys, keys_only_keys)),
        "conversion": conversion,
        "keys_only": keys_only,
        "keys_only_ratio": naive / keys_only,
    }


# --- part 2: the batch command -------------------------------------------------------------


def measure_batch(folder: Path, skeleton: Skeleton, frame_count: int) -> tuple[dict, float]:
    """Run the batch command on two generated clips; its report and the wall time of run()."""
    paths = []
    for label, seed in (("a", 11), ("b", 12)):
        path = folder / f"batch_{label}.bvh"
        write_bvh(make_clip(skeleton, frame_count, seed, f"batch_{label}"), path, force=True)
        paths.append(str(path))
    args = build_parser().parse_args(
        [*paths, "-o", str(folder / "batch_out.bvh"), "--report", str(folder / "batch_report.json"), "--force"])
    start = time.perf_counter()
    report = run(args, progress=no_progress)
    return report, time.perf_counter() - start


# --- printing ------------------------------------------------------------------------------


@contextlib.contextmanager
def quiet():
    """Hide what Blender's BVH importer prints, so the output stays a Markdown document."""
    with contextlib.redirect_stdout(io.StringIO()):
        yield


def machine_facts() -> list[str]:
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return [
        f"- python {platform.python_version()} ({platform.machine()}, {platform.system()})",
        f"- bpy {bpy.app.version_string}",
        f"- numpy {np.__version__}",
        f"- cpu count {os.cpu_count()} (usable {cores}); {platform.processor() or 'processor unknown'}",
    ]


def bake_table(rows: list[dict]) -> list[str]:
    lines = [
        "| frames | bones | F-curves | keys | bulk: write_clip (s) | naive: keyframe_insert (s) "
        "| naive / bulk | naive µs per call | max abs diff |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for row in rows:
        lines.append(
            f"| {row['frames']:,} | {row['bones']} | {row['curves']} | {row['keys']:,} | {row['bulk']:.3f} "
            f"| {row['naive']:.2f} | {row['ratio']:,.1f}x | {1e6 * row['naive'] / row['calls']:.0f} "
            f"| {row['difference']:.1e} |"
        )
    return lines


def breakdown_table(rows: list[dict]) -> list[str]:
    lines = [
        "| frames | write_clip (s) | its Euler conversion (s) | F-curve writing only (s) "
        "| naive / writing only |",
        "|---:|---:|---:|---:|---:|",
    ]
    for row in rows:
        lines.append(
            f"| {row['frames']:,} | {row['bulk']:.3f} | {row['conversion']:.3f} | {row['keys_only']:.4f} "
            f"| {row['keys_only_ratio']:,.0f}x |"
        )
    return lines


def batch_table(report: dict, wall: float) -> list[str]:
    timings = report["timings"]
    lines = ["| stage | seconds |", "|---|---:|"]
    for stage, seconds in timings.items():  # in the order the batch command ran them
        lines.append(f"| {stage} | {seconds:.2f} |")
    lines.append(f"| **total (sum of stages)** | **{sum(timings.values()):.2f}** |")
    lines.append(f"| run() wall time | {wall:.2f} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes, for a smoke run")
    args = parser.parse_args(argv)
    bake_sizes = (50, 200) if args.quick else (250, CHECKED_FRAME_COUNT)
    batch_frames = 1000 if args.quick else 10_000

    started = time.perf_counter()
    out = print
    out("# pca_blend bake benchmark" + (" (quick run)" if args.quick else ""))
    out("")
    out(*machine_facts(), sep="\n")
    out("")
    skeleton = build_skeleton()
    ok = True
    with tempfile.TemporaryDirectory(prefix="pca_blend_bench_") as folder:
        folder = Path(folder)
        bpy.ops.wm.read_factory_settings(use_empty=True)
        # Make keyframe_insert key LINEAR like write_clip (Bezier measured no slower).
        bpy.context.preferences.edit.keyframe_new_interpolation_type = 'LINEAR'
        largest = make_clip(skeleton, max(bake_sizes), seed=1, name="bench")
        path = folder / "bench.bvh"
        write_bvh(largest, path)
        with quiet():
            obj = pipeline.import_bvh(bpy.context, str(path))
        rows = [measure_bake(obj, largest.with_motion(largest.motion[:frame_count]))
                for frame_count in bake_sizes]

        out(f"## 1. Baking one clip onto a {len(skeleton.joints)}-bone armature")
        out("")
        out(*bake_table(rows), sep="\n")
        out("")
        out(f"Bulk: median of {BULK_REPEATS} runs. Naive: one run, one keyframe_insert call per bone and "
            "property per frame; its pose-space values are computed before its timer starts "
            "(favouring it). Max abs diff: largest difference between the two ways' keyed values "
            "over all F-curves (same curves and frames required).")
        out("")
        out("Where write_clip's time goes (the same Euler conversion timed alone, and write_clip's "
            f"F-curve writing fed the precomputed values; median of {BULK_REPEATS}):")
        out("")
        out(*breakdown_table(rows), sep="\n")
        out("")
        same = all(row["difference"] <= VALUE_TOLERANCE for row in rows)
        ok &= same
        out(f"- same keys both ways (max abs diff <= {VALUE_TOLERANCE:g}): {'PASS' if same else 'FAIL'}")
        checked = [row for row in rows if row["frames"] == CHECKED_FRAME_COUNT]
        requirement = f"bulk at least {REQUIRED_SPEEDUP:.0f}x faster than naive at {CHECKED_FRAME_COUNT:,} frames"
        if checked:
            fast = checked[0]["ratio"] >= REQUIRED_SPEEDUP
            ok &= fast
            out(f"- {requirement}: {'PASS' if fast else 'FAIL'} ({checked[0]['ratio']:,.1f}x)")
        else:
            out(f"- {requirement}: not checked in a quick run")
        out("")

        with quiet():
            report, wall = measure_batch(folder, skeleton, batch_frames)
        out(f"## 2. Batch run: two {batch_frames:,}-frame clips, {len(skeleton.joints)} joints "
            f"(K = {report['K']}, n = {report['n']} at sigma {report['sigma']:.3f})")
        out("")
        out(*batch_table(report, wall), sep="\n")
        out("")
    out(f"Benchmark run time: {time.perf_counter() - started:.0f} s.")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
