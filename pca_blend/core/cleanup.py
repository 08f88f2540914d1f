"""Clean-up of a blend, as the paper asks: joint limits, less jitter, feet that stay planted.

Joint limits and smoothing work on the blended rotation channels as the analysis sees them
(unwrapped, on A's branch, heading-free); the feet are locked last, on the finished clip,
where the base clip's contacts say they stand.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .clip import Clip
from .errors import PcaBlendError

if TYPE_CHECKING:
    from .blend import BlendSettings, PreparedPair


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
    contacts: np.ndarray | None = None  # (F, 2) the base clip's contacts used for the lock
    notes: tuple[str, ...] = field(default=())


def clean_up(pair: PreparedPair, rotations: np.ndarray, raw: Clip, settings: BlendSettings) -> Cleanup:
    """Apply the clean-up that `settings` ask for to the blend (`rotations` made `raw`)."""
    from .blend import result_clip

    clamp_held = jerk_before = jerk_after = None
    cleaned = rotations
    if settings.clamp_deg is not None:
        from .limits import clamp_to_inputs

        clamped = clamp_to_inputs(cleaned, pair.a_all, pair.b_all, settings.clamp_deg)
        cleaned, clamp_held = clamped.values, int(clamped.held)
    frame_time = pair.base_clip.frame_time
    if settings.smooth_hz is not None:
        from .filters import lowpass, mean_jerk

        jerk_before = mean_jerk(cleaned, frame_time)
        cleaned = lowpass(cleaned, frame_time, settings.smooth_hz)
        jerk_after = mean_jerk(cleaned, frame_time)
    clip = raw if cleaned is rotations else result_clip(pair, cleaned, raw.name)

    lock = contacts = None
    notes = []
    if settings.foot_lock:
        from .contacts import detect_contacts, find_feet
        from .footlock import lock_feet

        try:
            feet = find_feet(pair.base_clip.skeleton)
            contacts = detect_contacts(pair.base_clip, feet)
            lock = lock_feet(clip, contacts, feet)
        except PcaBlendError as error:  # no two feet, or legs the IK cannot turn: leave them
            notes.append(f"feet not locked: {error}")
            lock = contacts = None
        else:
            clip = lock.clip
    return Cleanup(clip, settings.clamp_deg, clamp_held, settings.smooth_hz, jerk_before, jerk_after, lock,
                   contacts, tuple(notes))
