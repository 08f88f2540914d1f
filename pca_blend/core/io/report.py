"""The JSON report of a blend: what went in, what was chosen, what came out, how long it took.

The report is strict JSON (RFC 8259): a figure that is not a finite number is written as
``null`` and named in a note, since ``NaN`` and ``Infinity`` are not JSON and most parsers
refuse them; every string is valid Unicode (a file name's bytes that are not UTF-8 as ``\\xNN``).
"""

from __future__ import annotations

import json
import math
import numbers

import numpy as np

from ..method.blend import BlendResult
from ..motion.clip import Clip
from .messages import json_text


def _input_entry(label: str, clip: Clip, path: str | None) -> dict:
    return {
        "label": label,
        "path": clip.source if path is None else path,
        "name": clip.name,
        "frame_count": clip.frame_count,
        "frame_time": clip.frame_time,
        "joint_count": len(clip.skeleton.joints),
    }


def build_report(result: BlendResult, timings: dict[str, float], outputs: dict[str, str] | None = None,
                 extra: dict | None = None, input_paths: tuple[str, str] | None = None) -> dict:
    """A JSON-ready dict of the blend (see README, 'The report'); ``input_paths`` are the
    files of A and B (else the clips' sources)."""
    paths = input_paths or (None, None)
    analysis = result.analysis
    report = {
        "K": analysis.channel_count,
        "n": result.n_components,
        "sigma": result.sigma,
        "sigma_curve": [float(s) for s in analysis.sigma],
        "eigenvalues": [float(v) for v in analysis.eigenvalues],
        "recipe": result.recipe.name,
        "expression": result.recipe.formula(),
        "frame_count": result.pair.frame_count,
        "frame_time": result.clip.frame_time,
        "result_frame_count": result.clip.frame_count,
        "base": result.pair.base,
        "space": result.pair.space.name,
        "up": result.pair.up,
        "motion_root": result.pair.motion_root,
        "align": {
            "mode": result.pair.pairing.mode,
            "facing": result.pair.facing is not None,
            "warnings": list(result.pair.pairing.warnings),
            **result.pair.pairing.details,
        },
        "euler_repairs": list(result.pair.euler_repairs),
        "euler_warnings": list(result.pair.euler_warnings),
        "input_spikes": [dict(spike) for spike in result.pair.input_spikes],
        "notes": list(result.notes),
        "inputs": [_input_entry("A", result.pair.clip_a, paths[0]), _input_entry("B", result.pair.clip_b, paths[1])],
        "outputs": dict(outputs or {}),
        "timings": {stage: round(seconds, 6) for stage, seconds in timings.items()},
    }
    report.update(extra or {})
    return report


def _strict(value, where: str, non_finite: list[str]):
    """``value`` with non-finite numbers as None (their places added to ``non_finite``) and
    strings as valid Unicode."""
    if isinstance(value, (np.ndarray, np.generic)):
        value = value.tolist()
    if isinstance(value, dict):
        return {json_text(str(key)): _strict(item, f"{where}.{key}" if where else str(key), non_finite)
                for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_strict(item, f"{where}[{index}]", non_finite) for index, item in enumerate(value)]
    if isinstance(value, str):
        return json_text(value)
    if isinstance(value, bool) or value is None:
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        if not math.isfinite(value):
            non_finite.append(where)
            return None
        return float(value)
    return value


def report_json(report: dict) -> str:
    """The report as strict JSON text: non-finite figures as null, listed in a note."""
    non_finite: list[str] = []
    strict = _strict(report, "", non_finite)
    if non_finite:
        shown = ", ".join(non_finite[:20]) + (f" and {len(non_finite) - 20} more" if len(non_finite) > 20 else "")
        strict.setdefault("notes", []).append(f"figures that are not finite numbers are written as null: {shown}")
        strict["non_finite"] = non_finite
    return json.dumps(strict, indent=2, allow_nan=False) + "\n"
