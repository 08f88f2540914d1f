"""Measure pca_blend on the real walking pairs: rotation spaces, alignment, recipes, clean-up.

    python tools/real_pairs.py [MOCAP_DIR]      # default: $PCA_BLEND_MOCAP_DIR

Prints the Markdown tables the README shows. Runs on the numpy core alone, with the batch
command's defaults (σ target 0.9, base b, gait cycles, facing aligned, tangent space, joint
limits and foot lock on) unless a table says otherwise.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path


sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pca_blend.core.cleanup.steps import CleanupSettings  # noqa: E402
from pca_blend.core.io.bvh import read_bvh  # noqa: E402
from pca_blend.core.method.blend import analyze_pair, choose_n_components, finish_blend  # noqa: E402
from pca_blend.core.method.figures import blend_figures  # noqa: E402
from pca_blend.core.method.pair import DEFAULT_ALIGN, prepare_pair  # noqa: E402
from pca_blend.core.method.recipes import parse_recipe  # noqa: E402

PAIRS = (
    ("131_01.bvh", "131_02.bvh"),
    ("142_05_EDIT_LOOP.bvh", "142_08_EDIT_LOOP.bvh"),
    ("137_33_EDIT_LOOP.bvh", "137_38_EDIT_LOOP.bvh"),
)
RECIPES = ("eq9", "eq10", "eq11", "eq12", "eq13")
MODES = ("resample", "cycle", "dtw")
SPACES = ("tangent", "euler")
NEARER = {"eq10": "A", "eq11": "A", "eq12": "B", "eq13": "B"}  # the paper's claim
OFF = CleanupSettings(foot_lock=False, clamp_deg=None)  # the paper's blend, before any clean-up


def _pairs(folder: Path):
    for name_a, name_b in PAIRS:
        yield read_bvh(folder / name_a), read_bvh(folder / name_b)


def _analysed(a, b, **options):
    pair = prepare_pair(a, b, **options)
    analysis = analyze_pair(pair)
    return pair, analysis, choose_n_components(analysis, None, 0.9)


def _figures(pair, analysis, n, recipe, cleanup=CleanupSettings()):
    return blend_figures(finish_blend(pair, analysis, parse_recipe(recipe), n, cleanup))


def space_table(folder: Path) -> list[str]:
    lines = ["| pair | space | recipe | n (σ) | to A (°) | to B (°) | nearer | paper's claim | pops (raw / cleaned) | "
             "largest channel's share |",
             "|---|---|---|---|---:|---:|---|---|---:|---|"]
    for a, b in _pairs(folder):
        for space in SPACES:
            pair, analysis, n = _analysed(a, b, space=space)
            for recipe in RECIPES:
                raw = _figures(pair, analysis, n, recipe, OFF)
                cleaned = _figures(pair, analysis, n, recipe)
                to_a, to_b = raw["geodesic_to_a_deg"], raw["geodesic_to_b_deg"]
                nearer = "A" if to_a < to_b else "B"
                claim = "–" if recipe not in NEARER else ("holds" if NEARER[recipe] == nearer else "fails")
                largest = raw["largest_channel"]
                lines.append(
                    f"| {a.name} + {b.name} | {space} | {recipe} | {n} ({analysis.sigma_at(n):.3f}) | {to_a:.2f} | "
                    f"{to_b:.2f} | {nearer} | {claim} | {raw['pops']['count']} / {cleaned['pops']['count']} | "
                    f"{100 * largest['share']:.0f}% ({largest['label']}) |")
    return lines


def alignment_table(folder: Path) -> list[str]:
    lines = ["| pair | mode | cycles A / B | mean angle A↔B after alignment (°) | eq11 foot skate, raw (leg/s) | "
             "base's own (leg/s) |",
             "|---|---|---|---:|---:|---:|"]
    for a, b in _pairs(folder):
        for mode in MODES:
            pair, analysis, n = _analysed(a, b, align=mode)
            figures = _figures(pair, analysis, n, "eq11")
            details = pair.pairing.details
            cycles = f"{details['cycles_a']} / {details['cycles_b']}" if "cycles_a" in details else "–"
            used = pair.pairing.mode + (" (fell back)" if pair.pairing.mode != mode else "")
            lines.append(
                f"| {a.name} + {b.name} | {used} | {cycles} | {figures['geodesic_a_to_b_deg']:.2f} | "
                f"{figures['foot_skate']['raw_leg_lengths_per_s']:.3f} | "
                f"{figures['foot_skate']['base_leg_lengths_per_s']:.3f} |")
    return lines


def hinge_table(folder: Path) -> list[str]:
    lines = ["| pair | recipe | worst hinge beyond the inputs' range, no clean-up (°) | foot lock only (°) | "
             "defaults: limits + lock (°) |",
             "|---|---|---|---|---|"]
    lock_only = CleanupSettings(clamp_deg=None)
    for a, b in _pairs(folder):
        pair, analysis, n = _analysed(a, b)
        for recipe in RECIPES:
            cells = []
            for cleanup in (OFF, lock_only, CleanupSettings()):
                hinges = _figures(pair, analysis, n, recipe, cleanup)["hinges"]
                cells.append(f"{hinges['worst_excess_deg']:.1f} ({hinges['worst_joint']})")
            lines.append(f"| {a.name} + {b.name} | {recipe} | " + " | ".join(cells) + " |")
    return lines


def lock_table(folder: Path) -> list[str]:
    lines = ["| pair | recipe | root accel. p95 / base's | knee speed / faster input's (raw) | deepest sink (leg) | "
             "root drop, max (% leg) | foot skate: own / raw / cleaned / target (leg/s) |",
             "|---|---|---:|---:|---:|---:|---|"]
    for a, b in _pairs(folder):
        pair, analysis, n = _analysed(a, b)
        for recipe in RECIPES:
            figures = _figures(pair, analysis, n, recipe)
            lock, skate = figures["foot_lock"], figures["foot_skate"]
            target = 1.2 * skate["base_leg_lengths_per_s"] + 0.02
            verdict = "" if recipe == "eq9" else (" met" if skate["result_leg_lengths_per_s"] <= target else " MISSED")
            lines.append(
                f"| {a.name} + {b.name} | {recipe} | {lock['root_acceleration_ratio']:.2f} | "
                f"{lock['knee_speed_ratio']:.2f} ({lock['raw_knee_speed_ratio']:.2f}) | "
                f"{lock['sink_max_leg_lengths']:.3f} | {100 * lock['root_drop_max_leg_lengths']:.1f} | "
                f"{skate['base_leg_lengths_per_s']:.3f} / {skate['raw_leg_lengths_per_s']:.3f} / "
                f"{skate['result_leg_lengths_per_s']:.3f} / {target:.3f}{verdict} |")
    return lines


def notes_lines(folder: Path) -> list[str]:
    lines = []
    for a, b in _pairs(folder):
        for space in SPACES:
            pair = prepare_pair(a, b, space=space)
            spikes = [f"{s['clip']} {s['joint']} at {s['frames']}" for s in pair.input_spikes]
            lines.append(f"- {a.name} + {b.name}, {space}: spikes: {', '.join(spikes) or 'none'}; "
                         f"Euler warnings: {len(pair.euler_warnings)}")
            lines.extend(f"  - {warning}" for warning in pair.euler_warnings)
    return lines


def main(argv: list[str]) -> int:
    folder = Path(argv[1] if len(argv) > 1 else os.environ.get("PCA_BLEND_MOCAP_DIR", ""))
    if not folder.is_dir():
        sys.stderr.write("real_pairs: give the folder of real clips (or set PCA_BLEND_MOCAP_DIR)\n")
        return 2
    print("## Rotation spaces (raw blend: distances and the claim; pops raw and cleaned)\n")
    print("\n".join(space_table(folder)))
    print("\n## Alignment modes (tangent space)\n")
    print("\n".join(alignment_table(folder)))
    print(f"\n## Hinge joints (default alignment {DEFAULT_ALIGN})\n")
    print("\n".join(hinge_table(folder)))
    print("\n## Foot lock under the defaults\n")
    print("\n".join(lock_table(folder)))
    print("\n## Input spikes and Euler warnings\n")
    print("\n".join(notes_lines(folder)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
