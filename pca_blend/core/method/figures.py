"""Figures that say how a blend came out: how far it lies from each input, how much its feet
slide, before and after the clean-up."""

from __future__ import annotations

import numpy as np

from ..blas import on_one_blas_thread
from ..gait.contacts import foot_skate
from ..motion.clip import Clip
from ..rotations.so3 import geodesic_angle
from .blend import BlendResult
from .checks import find_pops, hinge_axes, hinge_excess, largest_channel_share, pop_thresholds_deg
from .pair import analysed_poses
from .spaces import Poses


def mean_geodesic_deg(poses_x: Poses, poses_y: Poses) -> float:
    """Mean angle (degrees) between two poses' rotations, over the joints with three rotation
    channels and the frames."""
    return _mean_geodesic_deg(poses_x.rotations, poses_y.rotations)


def _mean_geodesic_deg(rotations_x: np.ndarray, rotations_y: np.ndarray) -> float:
    if rotations_x.shape[1] == 0:
        return 0.0
    return float(np.degrees(geodesic_angle(rotations_x, rotations_y).mean()))


def _rms_deg(rows: np.ndarray, other: np.ndarray) -> float:
    """Root mean square of ``rows - other`` in degrees, the squares taken in the difference's
    own array (no second rows-sized temporary)."""
    difference = np.subtract(rows, other)
    np.square(difference, out=difference)
    return float(np.degrees(np.sqrt(np.mean(difference))))


def _distances(rotations: np.ndarray, a_on_base: np.ndarray, b_on_base: np.ndarray) -> dict:
    return {
        "geodesic_to_a_deg": _mean_geodesic_deg(rotations, a_on_base),
        "geodesic_to_b_deg": _mean_geodesic_deg(rotations, b_on_base),
    }


def _skate(clip: Clip, contacts, feet, up: str, exclude=None) -> dict:
    skate = foot_skate(clip, contacts, feet, exclude=exclude, up=up)
    return {"leg_lengths_per_s": float(skate.leg_lengths_per_second), "units_per_s": float(skate.units_per_second)}


def _pops(rotations: np.ndarray, a_on_base: np.ndarray, b_on_base: np.ndarray, pair, thresholds: np.ndarray) -> dict:
    """Frames where a joint turns far faster than either input does (`checks.find_pops`)."""
    pops = find_pops(rotations, a_on_base, b_on_base, pair.base_clip.frame_time, list(pair.layout.joints),
                     thresholds_deg=thresholds)
    return pops.to_dict()


def _hinges(rotations: np.ndarray, pair, axes) -> dict:
    """How far the result bends each hinge joint (knees, elbows: joints whose inputs turn
    mainly about one axis) beyond the range both inputs span, over all their frames (their
    `hinge_axes`, found already: `hinge_excess` then reads no input rotations, and the
    inputs' every frame may be let go)."""
    hinges = hinge_excess(rotations, None, None, list(pair.layout.joints), axes)
    worst = hinges.worst
    return {
        "joints": hinges.joints,
        "excess_deg": {joint: float(excess) for joint, excess in hinges.excess_deg.items()},
        "worst_joint": None if worst is None else worst.hinge.joint,
        "worst_excess_deg": 0.0 if worst is None else float(worst.excess_deg),
    }


class _Decoded:
    """Rows' rotations, each set decoded once while it is wanted and let go after: each is a
    clip-long (F, J3, 3, 3) array (144 MB at 100k frames and 20 joints), and the figures
    need at most three of them at a time."""

    def __init__(self, space):
        self.space = space
        self.kept: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def __call__(self, rows: np.ndarray) -> np.ndarray:
        """The rows' rotations (the base's rows serve as both its every frame and itself on
        its own frames: one decode)."""
        if id(rows) not in self.kept:
            self.kept[id(rows)] = (rows, self.space.decode_rotations(rows))  # the rows kept: their id stays theirs
        return self.kept[id(rows)][1]

    def keep_only(self, *rows: np.ndarray) -> None:
        """Let go of every decode but those of ``rows``."""
        wanted = {id(r) for r in rows}
        self.kept = {key: value for key, value in self.kept.items() if key in wanted}


def _rotation_figures(result: BlendResult) -> dict:
    """The figures read off the rotations of the result, the raw blend and the inputs.

    Rotations only: no figure reads the Euler channels, which cost more than the rotations.
    The inputs' every frame give the hinge axes first and are let go; then A and B on the
    base's frames stay while the raw blend and then the result come and go one after the
    other (three clip-long arrays at a time instead of five).
    """
    pair = result.pair
    space = pair.space
    joints = list(pair.layout.joints)
    rotations_of = _Decoded(space)
    axes = hinge_axes(rotations_of(pair.a_all), rotations_of(pair.b_all), joints)  # every frame of A and B
    rotations_of.keep_only(pair.a_on_base, pair.b_on_base)
    a_on_base, b_on_base = rotations_of(pair.a_on_base), rotations_of(pair.b_on_base)
    thresholds = pop_thresholds_deg(a_on_base, b_on_base, pair.base_clip.frame_time, len(joints))
    a_to_b = _mean_geodesic_deg(a_on_base, b_on_base)

    def rotation_figures(rotations: np.ndarray) -> tuple[dict, dict, dict]:
        return (_distances(rotations, a_on_base, b_on_base), _pops(rotations, a_on_base, b_on_base, pair, thresholds),
                _hinges(rotations, pair, axes))

    raw_distances, raw_pops, raw_hinges = rotation_figures(rotations_of(result.rows))
    if result.clip is result.raw_clip:
        final_distances, final_pops, final_hinges = raw_distances, raw_pops, raw_hinges
    else:
        rotations_of.keep_only(pair.a_on_base, pair.b_on_base)
        final_distances, final_pops, final_hinges = rotation_figures(analysed_poses(pair, result.clip).rotations)
    return {
        **final_distances,
        "geodesic_a_to_b_deg": a_to_b,
        # The raw blend's distances in the space the PCA works in (root mean square of the rows).
        "space_rms_to_a_deg": _rms_deg(result.rows, pair.a_on_base),
        "space_rms_to_b_deg": _rms_deg(result.rows, pair.b_on_base),
        "raw": raw_distances,
        "pops": final_pops,
        "raw_pops": raw_pops,
        "hinges": final_hinges,
        "raw_hinges": raw_hinges,
        "largest_channel": dict(zip(("label", "share"), largest_channel_share(
            (pair.fit_a, pair.fit_b), list(space.coordinate_labels())))),
    }


@on_one_blas_thread
def blend_figures(result: BlendResult) -> dict:
    """Distances of the result to A and B (after alignment), foot skate over the base's contacts,
    and what the clean-up did; the blend before clean-up ("raw") side by side."""
    pair = result.pair
    figures = _rotation_figures(result)  # its decoded rotations let go before the foot lock's figures
    cleanup = result.cleanup
    lock = cleanup.foot_lock
    figures["cleanup"] = {
        "clamp_deg": cleanup.clamp_deg, "clamp_held": cleanup.clamp_held,
        "clamp_held_after_lock": cleanup.clamp_held_after_lock,
        "smooth_hz": cleanup.smooth_hz, "jerk_before": cleanup.jerk_before, "jerk_after": cleanup.jerk_after,
        "foot_lock": lock is not None,
        "locked_frames": None if lock is None else int(lock.locked_frames),
        "root_drop_max": None if lock is None else float(np.max(lock.root_drop, initial=0.0)),
        "notes": list(cleanup.notes),
    }
    base_clip = pair.base_clip
    gait = pair.base_gait
    up = pair.up
    # The base's skate first and the raw blend's right after the lock's figures, which end on
    # the raw blend: each clip's feet are then still in the FK memo when they are asked again.
    own = None if gait is None else _skate(base_clip, gait.contacts, gait.feet, up)
    if lock is not None:
        from ..cleanup.lockfigures import lock_figures

        figures["foot_lock"] = lock_figures(base_clip, (pair.clip_a, pair.clip_b), result.raw_clip, lock,
                                            cleanup.feet, up=pair.up)
    if gait is None:  # a skeleton without feet: no contacts to measure
        figures.update({"contact_frames": 0, "foot_skate": None, "foot_skate_note": "no feet found"})
        return figures
    feet, contacts = gait.feet, gait.contacts
    # Ease frames, where the lock blends in and out, are left out of the cleaned measure.
    ease = None if lock is None else lock.ease
    raw, cleaned = _skate(result.raw_clip, contacts, feet, up), _skate(result.clip, contacts, feet, up, ease)
    figures["contact_frames"] = int(np.count_nonzero(contacts))
    figures["foot_skate"] = {
        "result_leg_lengths_per_s": cleaned["leg_lengths_per_s"], "result_units_per_s": cleaned["units_per_s"],
        "raw_leg_lengths_per_s": raw["leg_lengths_per_s"], "raw_units_per_s": raw["units_per_s"],
        "base_leg_lengths_per_s": own["leg_lengths_per_s"], "base_units_per_s": own["units_per_s"],
    }
    return figures
