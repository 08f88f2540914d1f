"""Clean-up of a blend, as the paper asks: joint limits, less jitter, feet that stay planted.

Joint limits and smoothing work on the blended rotation channels as the analysis sees them
(unwrapped, on A's branch, heading-free); the feet are locked last, on the finished clip,
where the base clip's contacts say they stand.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import PcaBlendError
from ..motion.clip import Clip


@dataclass(frozen=True)
class CleanupSettings:
    """Which clean-up steps to run, and how strongly."""

    foot_lock: bool = True  # keep the base clip's planted feet planted (two-bone IK)
    smooth_hz: float | None = None  # zero-phase low-pass of the result's rotations, cut-off in Hz
    clamp_deg: float | None = None  # hold each rotation channel within the inputs' range plus this


@dataclass(frozen=True)
class Cleanup:
    """The cleaned clip and what each step did."""

    clip: Clip
    clamp_deg: float | None = None
    clamp_held: int | None = None  # rotation values held at the widened range of the inputs
    smooth_hz: float | None = None
    jerk_before: float | None = None  # mean jerk of the rotation channels, rad/s³
    jerk_after: float | None = None
    foot_lock: object | None = None  # footlock.FootLock, when the feet were locked
    contacts: np.ndarray | None = None  # (F, feet) the base clip's contacts used for the lock
    feet: tuple | None = None  # the gait.Foot legs locked
    notes: tuple[str, ...] = field(default=())


def clean_up(rotations: np.ndarray, raw: Clip, rebuild: Callable[[np.ndarray], Clip],
             input_ranges: tuple[np.ndarray, np.ndarray], base_clip: Clip, settings: CleanupSettings,
             limit_basis: np.ndarray | None = None, *, up: str = "y", root: int | None = None) -> Cleanup:
    """Apply the clean-up that `settings` ask for to the blend (`rotations` made `raw`).

    ``rebuild`` turns cleaned rotations back into a clip as `raw` was made; ``input_ranges``
    are all of A's and B's rotations as analysed, whose range the joint limits keep to;
    ``base_clip`` says where the feet stand; ``limit_basis`` (K, K) the axes the joint limits
    hold (None: each channel); ``up`` and ``root`` (the motion root's joint index) say which
    way the foot lock lowers the root, and through which joint.
    """
    clamp_held = jerk_before = jerk_after = None
    cleaned = rotations
    if settings.clamp_deg is not None:
        from .limits import clamp_to_inputs

        clamped = clamp_to_inputs(cleaned, *input_ranges, settings.clamp_deg, limit_basis)
        cleaned, clamp_held = clamped.values, int(clamped.held)
    frame_time = base_clip.frame_time
    if settings.smooth_hz is not None:
        from .filters import lowpass, mean_jerk

        jerk_before = mean_jerk(cleaned, frame_time)
        cleaned = lowpass(cleaned, frame_time, settings.smooth_hz)
        jerk_after = mean_jerk(cleaned, frame_time)
    clip = raw if cleaned is rotations else rebuild(cleaned)

    lock = contacts = feet = None
    notes = []
    if settings.foot_lock:
        from ..gait.contacts import detect_contacts, find_feet
        from .footlock import ground_levels, lock_feet

        try:
            feet = find_feet(base_clip.skeleton)
            contacts = detect_contacts(base_clip, feet)
            lock = lock_feet(clip, contacts, feet, up=up, root=root, floor=ground_levels(base_clip, feet, up))
        except PcaBlendError as error:  # no two feet, or legs the IK cannot turn: leave them
            notes.append(f"feet not locked: {error}")
            lock = contacts = feet = None
        else:
            clip = lock.clip
            notes.extend(f"foot lock: {note}" for note in lock.notes)
    return Cleanup(clip, settings.clamp_deg, clamp_held, settings.smooth_hz, jerk_before, jerk_after, lock,
                   contacts, feet, tuple(notes))
