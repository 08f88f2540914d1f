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
from .limits import BlockBasis


DEFAULT_CLAMP_DEG = 3.0  # joint limits on by default: README, "Knees and elbows"


@dataclass(frozen=True)
class CleanupSettings:
    """Which clean-up steps to run, and how strongly."""

    foot_lock: bool = True  # keep the base clip's planted feet planted (two-bone IK)
    smooth_hz: float | None = None  # zero-phase low-pass of the result's rotations, cut-off in Hz
    clamp_deg: float | None = DEFAULT_CLAMP_DEG  # hold each joint within the inputs' range plus this


@dataclass(frozen=True)
class RowsAndClips:
    """How the clean-up moves between a blend's rows (the rotation space) and clips."""

    # rows -> clip (position channels from the clip given); with columns of the rows, only
    # their joints are made anew, the rest is the clip given's (which these rows made)
    to_clip: Callable[[np.ndarray, Clip | None, np.ndarray | None], Clip]
    to_rows: Callable[[Clip, np.ndarray | None], np.ndarray]  # clip -> rows (or those columns), as the analysis sees it
    input_ranges: tuple[np.ndarray, np.ndarray]  # all of A's and B's rows: the joint limits keep to them
    limit_basis: BlockBasis | np.ndarray | None = None  # the axes the joint limits hold (None: each channel)
    limit_ranges: tuple[np.ndarray, np.ndarray] | None = None  # `limits.basis_ranges` of the inputs, if known
    columns_of: Callable[[list[int]], np.ndarray] | None = None  # a clip's joints -> their columns of the rows


@dataclass(frozen=True)
class Cleanup:
    """The cleaned clip and what each step did."""

    clip: Clip
    clamp_deg: float | None = None
    clamp_held: int | None = None  # row values held at the widened range of the inputs, before the lock
    clamp_held_after_lock: int | None = None  # the same on the locked legs (limits hold on the result)
    smooth_hz: float | None = None
    jerk_before: float | None = None  # mean jerk of the rotation channels, rad/s³
    jerk_after: float | None = None
    foot_lock: object | None = None  # footlock.FootLock, when the feet were locked
    contacts: np.ndarray | None = None  # (F, feet) the base clip's contacts used for the lock
    feet: tuple | None = None  # the gait.Foot legs locked
    notes: tuple[str, ...] = field(default=())


def clean_up(rows: np.ndarray, raw: Clip | None, space: RowsAndClips, base_clip: Clip, settings: CleanupSettings,
             *, feet: tuple | None = None, contacts: np.ndarray | None = None, up: str = "y",
             root: int | None = None, floor: np.ndarray | None = None, base_feet=None) -> Cleanup:
    """Apply the clean-up that `settings` ask for to the blend (``rows`` made ``raw``).

    In order: joint limits, smoothing, the foot lock on the base clip's contacts, then the
    joint limits once more on the rotations the lock wrote (a foot held planted must not bend
    a knee or an ankle beyond what the inputs do; the lock gives way there). ``feet`` and
    ``contacts`` (F, feet) say where the base clip's feet stand (None: no feet, no lock);
    ``up`` and ``root`` (the motion root's joint index) which way the lock lowers the root, and
    through which joint. ``raw`` may be None (made from ``rows`` if needed); ``floor`` is the
    base's `ground_levels` of the feet and ``base_feet`` its `footlock.base_feet`, if known already.
    """
    clamp_held = clamp_again = jerk_before = jerk_after = None
    cleaned = rows
    if settings.clamp_deg is not None:
        cleaned, clamp_held = _limited(cleaned, space, settings.clamp_deg)
    frame_time = base_clip.frame_time
    if settings.smooth_hz is not None:
        from .filters import lowpass, mean_jerk

        jerk_before = mean_jerk(cleaned, frame_time)
        cleaned = lowpass(cleaned, frame_time, settings.smooth_hz)
        jerk_after = mean_jerk(cleaned, frame_time)
    clip = raw if cleaned is rows and raw is not None else space.to_clip(cleaned, None, None)

    lock = None
    notes = []
    if settings.foot_lock and feet is not None:
        from ..gait.contacts import ground_levels
        from .footlock import lock_feet, turned_joints

        try:
            floor = ground_levels(base_clip, feet, up) if floor is None else floor
            lock = lock_feet(clip, contacts, feet, up=up, root=root, floor=floor,
                             base=base_clip if base_feet is None else base_feet)
        except PcaBlendError as error:  # legs the IK cannot turn: leave them
            notes.append(f"feet not locked: {error}")
            lock = None
        else:
            clip = lock.clip
            notes.extend(f"foot lock: {note}" for note in lock.notes)
            if settings.clamp_deg is not None:
                clip, clamp_again = _limited_again(cleaned, clip, space, settings.clamp_deg, turned_joints(feet),
                                                   every_joint=settings.smooth_hz is not None)
    return Cleanup(clip, settings.clamp_deg, clamp_held, clamp_again, settings.smooth_hz, jerk_before, jerk_after,
                   lock, contacts, feet, tuple(notes))


def _limited_again(rows: np.ndarray, locked: Clip, space: RowsAndClips, widen_deg: float, turned: list[int],
                   every_joint: bool) -> tuple[Clip, int]:
    """The locked clip (made from ``rows``, then the foot lock turned the ``turned`` joints)
    held within the limits again, and how many values were held.

    Only the turned joints are read back off the clip: every other joint's rows are still
    ``rows``, held by the first pass. They are held again only with ``every_joint`` (smoothing
    after the first pass may have taken them past a limit); only the joints a limit holds are
    made anew."""
    from .limits import BlockBasis

    if space.columns_of is None:
        limited, held = _limited(space.to_rows(locked, None), space, widen_deg, again=True)
        return (space.to_clip(limited, locked, None) if held else locked), held
    columns = space.columns_of(turned)
    read = space.to_rows(locked, columns)
    # A dense basis mixes every channel: no part of it holds on its own.
    if every_joint or not (space.limit_basis is None or isinstance(space.limit_basis, BlockBasis)):
        again = rows.copy()
        again[:, columns] = read
        limited, held = _limited(again, space, widen_deg, again=True)
        changed = np.flatnonzero((limited != again).any(axis=0))
    else:
        part, held = _limited(read, space, widen_deg, again=True, columns=columns)
        limited = rows.copy()
        limited[:, columns] = part
        changed = columns[(part != read).any(axis=0)]
    return (space.to_clip(limited, locked, changed) if held else locked), held


def _limited(rows: np.ndarray, space: RowsAndClips, widen_deg: float, again: bool = False,
             columns: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Rows held within the limits, and how many values were held; `again` for rows made from a
    clip of rows held once (the joints the lock left alone hold exactly, not by round-off).
    With ``columns`` (whole joints' blocks of the basis), ``rows`` are those columns alone."""
    from .limits import ROUND_OFF, clamp_to_inputs

    (a, b), basis, ranges = space.input_ranges, space.limit_basis, space.limit_ranges
    if columns is not None:
        basis = None if basis is None else basis.of_columns(columns)
        if ranges is None:
            a, b = a[:, columns], b[:, columns]
        else:
            ranges = (ranges[0][columns], ranges[1][columns])
    clamped = clamp_to_inputs(rows, a, b, widen_deg, basis, ranges, tolerance=ROUND_OFF if again else 0.0)
    return clamped.values, int(clamped.held)
