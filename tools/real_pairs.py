"""Measure pca_blend on the real walking pairs: alignment modes, recipes, foot skate, the paper's claim.

    python tools/real_pairs.py [MOCAP_DIR]      # default: $PCA_BLEND_MOCAP_DIR

Prints Markdown tables (the README shows them). Runs on the numpy core alone, with the same
settings as the batch command's defaults (σ target 0.9, base b, facing aligned).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pca_blend.core.method.blend import analyze_pair, choose_n_components, finish_blend, prepare_pair  # noqa: E402
from pca_blend.core.io.bvh import read_bvh  # noqa: E402
from pca_blend.core.method.figures import blend_figures, mean_geodesic_deg  # noqa: E402
from pca_blend.core.method.recipes import parse_recipe  # noqa: E402

PAIRS = (
    ("131_01.bvh", "131_02.bvh"),
    ("142_05_EDIT_LOOP.bvh", "142_08_EDIT_LOOP.bvh"),
    ("137_33_EDIT_LOOP.bvh", "137_38_EDIT_LOOP.bvh"),
)
RECIPES = ("eq9", "eq10", "eq11", "eq12", "eq13")
MODES = ("resample", "cycle", "dtw")
NEARER_A = {"eq10", "eq11"}  # the paper: eq10/eq11 resemble A, eq12/eq13 resemble B
NEARER_B = {"eq12", "eq13"}


def _blend(pair, analysis, recipe_name, n):
    return finish_blend(pair, analysis, parse_recipe(recipe_name), n)


def outside_top_share(analysis, a, b, n) -> float:
    """||(B - A) P_rest|| / ||B - A||: for eq11, the distance to A is exactly (B - A) P_rest."""
    difference = b - a
    rest = difference @ analysis.eigenvectors[:, n:]
    return float(np.linalg.norm(rest) / max(np.linalg.norm(difference), 1e-300))


def alignment_table(folder: Path) -> list[str]:
    lines = ["| pair | mode | cycles A / B | mean angle A↔B after alignment (°) | eq11 foot skate, raw (leg/s) | "
             "base's own (leg/s) |",
             "|---|---|---|---:|---:|---:|"]
    for name_a, name_b in PAIRS:
        a, b = read_bvh(folder / name_a), read_bvh(folder / name_b)
        for mode in MODES:
            pair = prepare_pair(a, b, align=mode)
            analysis = analyze_pair(pair)
            n = choose_n_components(analysis, None, 0.9)
            figures = blend_figures(_blend(pair, analysis, "eq11", n))
            details = pair.alignment.details
            cycles = f"{details['cycles_a']} / {details['cycles_b']}" if "cycles_a" in details else "–"
            used = pair.alignment.mode + (" (fell back)" if pair.alignment.mode != mode else "")
            lines.append(
                f"| {a.name} + {b.name} | {used} | {cycles} | {figures['geodesic_a_to_b_deg']:.2f} | "
                f"{figures['foot_skate']['raw_leg_lengths_per_s']:.3f} | "
                f"{figures['foot_skate']['base_leg_lengths_per_s']:.3f} |"
            )
    return lines


def recipe_table(folder: Path, mode: str) -> list[str]:
    lines = ["| pair | recipe | n (σ) | to A (°) | to B (°) | nearer | paper's claim | Euler RMS to A / B (°) | "
             "(B−A) outside top n | contact frames |",
             "|---|---|---|---:|---:|---|---|---:|---:|---:|"]
    for name_a, name_b in PAIRS:
        a, b = read_bvh(folder / name_a), read_bvh(folder / name_b)
        pair = prepare_pair(a, b, align=mode)
        analysis = analyze_pair(pair)
        n = choose_n_components(analysis, None, 0.9)
        share = outside_top_share(analysis, pair.alignment.a_on_base, pair.alignment.b_on_base, n)
        for recipe in RECIPES:
            figures = blend_figures(_blend(pair, analysis, recipe, n))
            to_a, to_b = figures["raw"]["geodesic_to_a_deg"], figures["raw"]["geodesic_to_b_deg"]
            nearer = "A" if to_a < to_b else "B"
            if recipe in NEARER_A:
                claim = "holds" if nearer == "A" else "fails"
            elif recipe in NEARER_B:
                claim = "holds" if nearer == "B" else "fails"
            else:
                claim = "–"
            lines.append(
                f"| {a.name} + {b.name} | {recipe} | {n} ({analysis.sigma_at(n):.3f}) | {to_a:.2f} | {to_b:.2f} | "
                f"{nearer} | {claim} | {figures['euler_rms_to_a_deg']:.2f} / {figures['euler_rms_to_b_deg']:.2f} | "
                f"{share:.2f} | {figures['contact_frames']} |"
            )
    return lines


def cleanup_table(folder: Path, mode: str) -> list[str]:
    lines = ["| pair | recipe | foot skate: base's own | raw | cleaned | target (1.2 × own + 0.02) | "
             "root drop, max (% leg) | to A / B cleaned (°) | mean jerk, --smooth 6 (rad/s³) | "
             "eq9 values held by --clamp 5 |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    from pca_blend.core.method.blend import BlendSettings
    from pca_blend.core.gait.contacts import find_feet, leg_length

    for name_a, name_b in PAIRS:
        a, b = read_bvh(folder / name_a), read_bvh(folder / name_b)
        pair = prepare_pair(a, b, align=mode)
        analysis = analyze_pair(pair)
        n = choose_n_components(analysis, None, 0.9)
        leg = min(leg_length(b.skeleton, foot) for foot in find_feet(b.skeleton))
        held = blend_figures(finish_blend(pair, analysis, parse_recipe("eq9"), n,
                                          BlendSettings(clamp_deg=5.0, foot_lock=False)))["cleanup"]["clamp_held"]
        for recipe in RECIPES:
            figures = blend_figures(_blend(pair, analysis, recipe, n))
            smoothed = blend_figures(finish_blend(pair, analysis, parse_recipe(recipe), n,
                                                  BlendSettings(smooth_hz=6.0)))["cleanup"]
            skate = figures["foot_skate"]
            target = 1.2 * skate["base_leg_lengths_per_s"] + 0.02
            verdict = "reported" if recipe == "eq9" else ("met" if skate["result_leg_lengths_per_s"] <= target else "MISSED")
            lines.append(
                f"| {a.name} + {b.name} | {recipe} | {skate['base_leg_lengths_per_s']:.3f} | "
                f"{skate['raw_leg_lengths_per_s']:.3f} | {skate['result_leg_lengths_per_s']:.3f} | "
                f"{target:.3f} ({verdict}) | {100 * figures['cleanup']['root_drop_max'] / leg:.1f} | "
                f"{figures['geodesic_to_a_deg']:.2f} / {figures['geodesic_to_b_deg']:.2f} | "
                f"{smoothed['jerk_before']:,.0f} → {smoothed['jerk_after']:,.0f} | "
                f"{held if recipe == 'eq9' else ''} |"
            )
    return lines


def main(argv: list[str]) -> int:
    folder = Path(argv[1] if len(argv) > 1 else os.environ.get("PCA_BLEND_MOCAP_DIR", ""))
    if not folder.is_dir():
        sys.stderr.write("real_pairs: give the folder of real clips (or set PCA_BLEND_MOCAP_DIR)\n")
        return 2
    print("## Alignment modes\n")
    print("\n".join(alignment_table(folder)))
    from pca_blend.core.method.blend import DEFAULT_ALIGN

    print(f"\n## Recipes under the default alignment ({DEFAULT_ALIGN})\n")
    print("\n".join(recipe_table(folder, DEFAULT_ALIGN)))
    print(f"\n## Clean-up under the default settings (foot lock on)\n")
    print("\n".join(cleanup_table(folder, DEFAULT_ALIGN)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
