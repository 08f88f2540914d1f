"""Figures that say how a blend came out: how far it lies from each input, how much its feet slide."""

from __future__ import annotations

import numpy as np

from .angles import euler_to_matrix, geodesic_angle
from .blend import BlendResult
from .clip import Skeleton
from .contacts import detect_contacts, find_feet, foot_skate
from .errors import PcaBlendError
from .recipes import evaluate_recipe


def _rotation_triples(skeleton: Skeleton) -> list[tuple[str, list[int]]]:
    """(rotation order, columns in rotation-channel space) of every joint with 3 rotation channels."""
    triples, start = [], 0
    for joint in skeleton.joints:
        count = len(joint.rotation_order)
        if count == 3:
            triples.append((joint.rotation_order, list(range(start, start + 3))))
        start += count
    return triples


def mean_geodesic_deg(skeleton: Skeleton, rotations_x: np.ndarray, rotations_y: np.ndarray) -> float:
    """Mean angle (degrees) between two poses' joint rotations, over joints and frames.

    The rotations are (F, K) rotation channels in the skeleton's order, in radians.
    """
    angles = [
        geodesic_angle(euler_to_matrix(rotations_x[:, columns], order), euler_to_matrix(rotations_y[:, columns], order))
        for order, columns in _rotation_triples(skeleton)
    ]
    return float(np.degrees(np.mean(angles))) if angles else 0.0


def _rms_deg(difference: np.ndarray) -> float:
    return float(np.degrees(np.sqrt(np.mean(difference**2))))


def blend_figures(result: BlendResult) -> dict:
    """Distances of the result to A and B (after alignment) and foot skate over the base's contacts."""
    pair = result.pair
    alignment = pair.alignment
    # The result as the analysis sees it (heading split off, on the base's frames).
    blended = evaluate_recipe(result.recipe, result.analysis, alignment.a_on_base, alignment.b_on_base,
                              result.n_components)
    skeleton = pair.clip_a.skeleton
    base_clip = pair.base_clip
    figures = {
        "geodesic_to_a_deg": mean_geodesic_deg(skeleton, blended, alignment.a_on_base),
        "geodesic_to_b_deg": mean_geodesic_deg(skeleton, blended, alignment.b_on_base),
        "geodesic_a_to_b_deg": mean_geodesic_deg(skeleton, alignment.a_on_base, alignment.b_on_base),
        # The same distances in the space the PCA works in: Euler channels (root mean square).
        "euler_rms_to_a_deg": _rms_deg(blended - alignment.a_on_base),
        "euler_rms_to_b_deg": _rms_deg(blended - alignment.b_on_base),
    }
    try:
        feet = find_feet(base_clip.skeleton)
    except PcaBlendError as error:  # a skeleton without two feet: no contacts to measure
        figures.update({"contact_frames": 0, "foot_skate": None, "foot_skate_note": str(error)})
        return figures
    contacts = detect_contacts(base_clip, feet)
    skate_result = foot_skate(result.clip, contacts, feet)
    skate_base = foot_skate(base_clip, contacts, feet)
    figures["contact_frames"] = int(skate_base.contact_frames)
    figures["foot_skate"] = {
        "result_leg_lengths_per_s": float(skate_result.leg_lengths_per_second),
        "result_units_per_s": float(skate_result.units_per_second),
        "base_leg_lengths_per_s": float(skate_base.leg_lengths_per_second),
        "base_units_per_s": float(skate_base.units_per_second),
    }
    return figures
