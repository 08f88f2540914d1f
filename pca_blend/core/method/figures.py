"""Figures that say how a blend came out: how far it lies from each input, how much its feet slide,
before and after the clean-up."""

from __future__ import annotations

import numpy as np

from ..rotations.euler import euler_to_matrix
from ..rotations.so3 import geodesic_angle
from ..method.blend import BlendResult, blend_rotations
from ..motion.clip import Clip, Skeleton
from ..gait.contacts import detect_contacts, find_feet, foot_skate
from ..errors import PcaBlendError


def mean_geodesic_deg(skeleton: Skeleton, rotations_x: np.ndarray, rotations_y: np.ndarray) -> float:
    """Mean angle (degrees) between two poses' joint rotations, over joints and frames.

    The rotations are (F, K) rotation channels in the skeleton's order, in radians.
    """
    angles = [
        geodesic_angle(euler_to_matrix(rotations_x[:, columns], order), euler_to_matrix(rotations_y[:, columns], order))
        for _, order, columns in skeleton.rotation_triples() if len(order) == 3
    ]
    return float(np.degrees(np.mean(angles))) if angles else 0.0


def _rms_deg(difference: np.ndarray) -> float:
    return float(np.degrees(np.sqrt(np.mean(difference**2))))


def _as_analysed(result: BlendResult, clip: Clip) -> np.ndarray:
    """A result clip's rotations as the analysis sees them: heading-free, in A's column order."""
    pair = result.pair
    if pair.base_heading is not None:
        from .heading import remove_heading

        clip, _ = remove_heading(clip)
    columns = clip.skeleton.rotation_columns() if pair.base == "a" else pair.b_columns
    return clip.motion[:, columns]


def _distances(skeleton: Skeleton, rotations: np.ndarray, alignment) -> dict:
    return {
        "geodesic_to_a_deg": mean_geodesic_deg(skeleton, rotations, alignment.a_on_base),
        "geodesic_to_b_deg": mean_geodesic_deg(skeleton, rotations, alignment.b_on_base),
    }


def _skate(clip: Clip, contacts, feet, exclude=None) -> dict:
    skate = foot_skate(clip, contacts, feet, exclude=exclude)
    return {"leg_lengths_per_s": float(skate.leg_lengths_per_second), "units_per_s": float(skate.units_per_second)}


def blend_figures(result: BlendResult) -> dict:
    """Distances of the result to A and B (after alignment), foot skate over the base's contacts,
    and what the clean-up did; the blend before clean-up ("raw") side by side."""
    pair = result.pair
    alignment = pair.alignment
    skeleton = pair.clip_a.skeleton
    raw_rotations = blend_rotations(pair, result.analysis, result.recipe, result.n_components)
    raw_clip = result.raw_clip or result.clip
    final_rotations = raw_rotations if result.clip is raw_clip else _as_analysed(result, result.clip)
    figures = {
        **_distances(skeleton, final_rotations, alignment),
        "geodesic_a_to_b_deg": mean_geodesic_deg(skeleton, alignment.a_on_base, alignment.b_on_base),
        # The raw blend's distances in the space the PCA works in: Euler channels (root mean square).
        "euler_rms_to_a_deg": _rms_deg(raw_rotations - alignment.a_on_base),
        "euler_rms_to_b_deg": _rms_deg(raw_rotations - alignment.b_on_base),
        "raw": _distances(skeleton, raw_rotations, alignment),
    }
    cleanup = result.cleanup
    if cleanup is not None:
        lock = cleanup.foot_lock
        figures["cleanup"] = {
            "clamp_deg": cleanup.clamp_deg, "clamp_held": cleanup.clamp_held,
            "smooth_hz": cleanup.smooth_hz, "jerk_before": cleanup.jerk_before, "jerk_after": cleanup.jerk_after,
            "foot_lock": lock is not None,
            "locked_frames": None if lock is None else int(lock.locked_frames),
            "root_drop_max": None if lock is None else float(np.max(lock.root_drop, initial=0.0)),
            "notes": list(cleanup.notes),
        }
    base_clip = pair.base_clip
    try:
        feet = find_feet(base_clip.skeleton)
    except PcaBlendError as error:  # a skeleton without two feet: no contacts to measure
        figures.update({"contact_frames": 0, "foot_skate": None, "foot_skate_note": str(error)})
        return figures
    contacts = detect_contacts(base_clip, feet)
    # Ease frames, where the lock blends in and out, are left out of the cleaned measure.
    ease = None if cleanup is None or cleanup.foot_lock is None else cleanup.foot_lock.ease
    raw, cleaned, own = _skate(raw_clip, contacts, feet), _skate(result.clip, contacts, feet, ease), \
        _skate(base_clip, contacts, feet)
    figures["contact_frames"] = int(foot_skate(base_clip, contacts, feet).contact_frames)
    figures["foot_skate"] = {
        "result_leg_lengths_per_s": cleaned["leg_lengths_per_s"], "result_units_per_s": cleaned["units_per_s"],
        "raw_leg_lengths_per_s": raw["leg_lengths_per_s"], "raw_units_per_s": raw["units_per_s"],
        "base_leg_lengths_per_s": own["leg_lengths_per_s"], "base_units_per_s": own["units_per_s"],
    }
    return figures
