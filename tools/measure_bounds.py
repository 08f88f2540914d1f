"""Time and peak memory of pca_blend at and just past its size limits.

    python tools/measure_bounds.py [--batch] [--frames N]

Each case runs in a fresh interpreter that reports its wall time and its peak resident
memory (resource.getrusage), so one case's memory never counts towards another's. The rigs
are the sample walk with joints added under its head (tests/bounds_rigs.py): 1,100 joints
(a full body-and-face game rig), 2,000 (the limit) flat or 256 deep, and one past each
limit. With --batch the batch command (`python -m pca_blend`, the bpy module) blends the
1,100- and 2,000-joint pairs too: Blender's import of the bones and the bake. Prints a
Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "sample_bvh"

PREAMBLE = """
import json, resource, sys, time
sys.path[:0] = [{root!r}, {tests!r}]
import numpy as np
from pathlib import Path
from bounds_rigs import big_rig, big_rig_text, flat_hierarchy, nested_hierarchy
from pca_blend.core.errors import PcaBlendError
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.method.blend import blend_clips
from pca_blend.core.method.recipes import parse_recipe
folder = Path({folder!r})
clock = time.perf_counter()
"""
REPORT = """
print(json.dumps({"outcome": outcome, "seconds": time.perf_counter() - clock,
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def _run(code: str, folder: Path) -> dict:
    script = PREAMBLE.format(root=str(ROOT), tests=str(ROOT / "tests"), folder=str(folder))
    script += code + REPORT
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT)
    if result.returncode != 0:
        return {"outcome": f"failed: {result.stderr.strip().splitlines()[-1]}", "seconds": 0.0, "peak_mb": 0.0}
    return json.loads(result.stdout.strip().splitlines()[-1])


def _refusal(expression: str) -> str:
    return f"""
    try:
        {expression}
        outcome = "accepted"
    except PcaBlendError as error:
        outcome = "refused: " + str(error).split(chr(10))[0][:110]
    """


def _files(folder: Path, joints: int, depth: int | None, frames: int) -> str:
    """Code that writes the pair a.bvh, b.bvh of a rig (run in a process of its own)."""
    return textwrap.dedent(f"""
    walks = [read_bvh(Path({str(SAMPLES)!r}) / name) for name in ("walk_a.bvh", "walk_b.bvh")]
    for seed, (walk, name) in enumerate(zip(walks, ("a.bvh", "b.bvh"))):
        reps = -(-{frames} // walk.frame_count)
        motion = np.concatenate([walk.motion] * reps)[:{frames}]
        step = walk.motion[-1, :3] - walk.motion[0, :3] + (walk.motion[1, :3] - walk.motion[0, :3])
        for r in range(reps):
            motion[r * walk.frame_count:(r + 1) * walk.frame_count, :3] += r * step
        (folder / name).write_text(big_rig_text(walk.with_motion(motion), {joints}, {depth}, seed=seed))
    del walks
    """)


def core_cases(folder: Path, frames: int) -> list[tuple[str, str]]:
    cases = []
    for joints, depth in ((1100, None), (2000, None), (2000, 256)):
        shape = f"{joints:,} joints" + (f", {depth} deep" if depth else "")
        setup = _files(folder, joints, depth, frames) + "\noutcome = 'written'\n"
        cases.append((f"write the pair: {shape}, {frames} frames", setup))
        cases.append((f"read one file: {shape}, {frames} frames", textwrap.dedent("""
        clip = read_bvh(folder / "a.bvh")
        outcome = f"read: K = {clip.skeleton.rotation_columns().size}"
        """)))
        cases.append((f"read both and blend (core): {shape}, {frames} frames", textwrap.dedent("""
        result = blend_clips(read_bvh(folder / "a.bvh"), read_bvh(folder / "b.bvh"))
        outcome = f"blended: n = {result.n_components}, finite = {bool(np.isfinite(result.clip.motion).all())}"
        """)))
    cases += [
        ("read: 2,001 joints", f"(folder / 'x.bvh').write_text(flat_hierarchy(2001))\nclock = time.perf_counter()\n"
         + textwrap.dedent(_refusal("read_bvh(folder / 'x.bvh')"))),
        ("read: 257 deep", f"(folder / 'x.bvh').write_text(nested_hierarchy(257))\nclock = time.perf_counter()\n"
         + textwrap.dedent(_refusal("read_bvh(folder / 'x.bvh')"))),
        ("read: 10,001 joints (the issue's 1.45 MB file)",
         "(folder / 'x.bvh').write_text(flat_hierarchy(10001))\nclock = time.perf_counter()\n"
         + textwrap.dedent(_refusal("read_bvh(folder / 'x.bvh')"))),
        ("read: 2,000 nested joints (the issue's file)",
         "(folder / 'x.bvh').write_text(nested_hierarchy(2000))\nclock = time.perf_counter()\n"
         + textwrap.dedent(_refusal("read_bvh(folder / 'x.bvh')"))),
        ("read: 1 GB of zeros", "open(folder / 'z.bvh', 'wb').truncate(1 << 30)\nclock = time.perf_counter()\n"
         + textwrap.dedent(_refusal("read_bvh(folder / 'z.bvh')"))),
        ("blend (core): clips of 2,001 joints", f"""
walk = read_bvh(Path({str(SAMPLES)!r}) / "walk_a.bvh")
clip = big_rig(walk, 2001)
clock = time.perf_counter()
""" + textwrap.dedent(_refusal("blend_clips(clip, clip)"))),
        ("blend (core): clips 257 deep", f"""
walk = read_bvh(Path({str(SAMPLES)!r}) / "walk_a.bvh")
clip = big_rig(walk, 400, 257)
clock = time.perf_counter()
""" + textwrap.dedent(_refusal("blend_clips(clip, clip)"))),
    ]
    recipes = {
        "recipe: 10,000 characters": "'A' + ' + A' * 2499 + '   '",
        "recipe: 10,001 characters": "'A' + ' + A' * 2499 + '    '",
        "recipe: 100 levels": "'(' * 100 + 'A' + ')' * 100",
        "recipe: 101 levels": "'(' * 101 + 'A' + ')' * 101",
        "recipe: 400 parentheses": "'(' * 400 + 'A' + ')' * 400",
        "recipe: 999 minus signs": "'-' * 999 + 'A'",
    }
    for label, text in recipes.items():
        cases.append((label, f"text = {text}\nclock = time.perf_counter()\n" + textwrap.dedent(
            _refusal("outcome_recipe = parse_recipe(text)"))))
    return cases


def batch_case(folder: Path, joints: int, depth: int | None, frames: int) -> dict:
    """`python -m pca_blend a.bvh b.bvh -o out.bvh` on a rig, timed with its peak memory."""
    _run(_files(folder, joints, depth, frames) + "\noutcome = 'written'\n", folder)
    runner = f"""
import json, os, resource, subprocess, sys, time
clock = time.perf_counter()
result = subprocess.run([sys.executable, "-m", "pca_blend", "a.bvh", "b.bvh", "-o", "out.bvh", "--force"],
                        cwd={str(folder)!r}, capture_output=True, text=True,
                        env=dict(os.environ, PYTHONPATH={str(ROOT)!r}))
stages = [line for line in result.stderr.splitlines() if "%]" in line]
print(json.dumps({{"outcome": f"exit {{result.returncode}}" + ("" if result.returncode == 0 else
                  ": " + result.stderr.strip().splitlines()[-1][:110]),
                  "seconds": time.perf_counter() - clock,
                  "peak_mb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024}}))
"""
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(folder / "blender_user"))
    result = subprocess.run([sys.executable, "-c", runner], capture_output=True, text=True, env=env)
    return json.loads(result.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--batch", action="store_true", help="also time the batch command (needs bpy)")
    parser.add_argument("--frames", type=int, default=240, help="frames per clip of the rigs (default 240)")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory(prefix="pca_blend_bounds_") as name:
        folder = Path(name)
        for label, code in core_cases(folder, args.frames):
            report = _run(code, folder)
            print(f"{label}: {report}", file=sys.stderr)
            if not label.startswith("write the pair"):  # the files a case reads, made apart
                rows.append((label, report))
        if args.batch:
            for joints, depth in ((1100, None), (2000, None), (2000, 256)):
                shape = f"{joints:,} joints" + (f", {depth} deep" if depth else "")
                rows.append((f"batch command (bpy): {shape}, {args.frames} frames",
                             batch_case(folder, joints, depth, args.frames)))
                print(f"{rows[-1][0]}: {rows[-1][1]}", file=sys.stderr)
    print("| case | time | peak memory | outcome |")
    print("|---|---:|---:|---|")
    for label, report in rows:
        print(f"| {label} | {report['seconds']:.2f} s | {report['peak_mb']:,.0f} MB | {report['outcome']} |")


if __name__ == "__main__":
    main()
