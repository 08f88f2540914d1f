"""The JSON report of a blend: what went in, what was chosen, what came out, how long it took."""

from __future__ import annotations

from ..method.blend import BlendResult
from ..motion.clip import Clip


def _input_entry(label: str, clip: Clip) -> dict:
    return {
        "label": label,
        "path": clip.source,
        "name": clip.name,
        "frame_count": clip.frame_count,
        "frame_time": clip.frame_time,
        "joint_count": len(clip.skeleton.joints),
    }


def build_report(result: BlendResult, timings: dict[str, float], outputs: dict[str, str] | None = None,
                 extra: dict | None = None) -> dict:
    """A JSON-ready dict of the blend (see README, 'The report')."""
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
        "inputs": [_input_entry("A", result.pair.clip_a), _input_entry("B", result.pair.clip_b)],
        "outputs": dict(outputs or {}),
        "timings": {stage: round(seconds, 6) for stage, seconds in timings.items()},
    }
    report.update(extra or {})
    return report
