"""Where Euler channels are a poor space for the PCA: near gimbal lock, or turning round and round.

For ``R = R_i(a0) R_j(a1) R_k(a2)`` (file order), a turn of size d moves the outer angles a0
and a2 by up to ``d / |cos a1|``: near a middle angle of +-90 degrees they swing through whole
turns while the joint barely moves, and two channels then hold most of a pair's variance. A
channel that spans more than a full turn does the same for a joint that truly spins. Either
way the `euler` space serves the joint badly and the `tangent` space does not.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import PcaBlendError

# Largest tolerated gain from a joint's turn to its outer angles' change. At 10, capture noise
# of half a degree a frame becomes 5 degrees of jitter in two channels, whose variance the PCA
# then reads as motion a hundred times over. The gain is 1 / |cos(middle)|, so this flags a
# middle angle within 5.7 degrees of +-90 (beyond 84.3 degrees).
GIMBAL_GAIN = 10.0
FULL_TURN_DEG = 360.0
SUGGESTION = "use --space tangent (panel: Rotation space: Tangent)"


@dataclass(frozen=True)
class EulerCondition:
    """What makes one joint's Euler channels ill-conditioned."""

    joint: str
    order: str  # file order, e.g. 'ZXY'
    middle_peak_deg: float | None = None  # the middle angle nearest +-90 (principal, in [-90, 90])
    gain: float | None = None  # there, the most a 1-degree turn moves an outer angle, degrees
    spans_deg: dict[str, float] = field(default_factory=dict)  # channels spanning over a turn

    @property
    def message(self) -> str:
        """One line naming the joint, what is wrong, and the space to use instead."""
        problems = []
        if self.middle_peak_deg is not None:
            outer = f"{self.order[0]}rotation and {self.order[2]}rotation"
            # At the lock itself the gain has no bound; above 1000 its digits say nothing.
            by = f"by up to {self.gain:.0f}\u00b0" if self.gain < 1000.0 else "without bound"
            problems.append(
                f"middle angle {self.order[1]}rotation reaches {self.middle_peak_deg:.1f}\u00b0 "
                f"(near gimbal lock: a 1\u00b0 turn moves {outer} {by})"
            )
        problems += [f"{channel} spans {span:.0f}\u00b0 (more than a full turn)"
                     for channel, span in self.spans_deg.items()]
        return (f"joint '{self.joint}' ({self.order}): " + "; ".join(problems)
                + f"; its Euler channels are ill-conditioned, {SUGGESTION}")


def joint_condition(joint: str, order: str, angles: np.ndarray) -> EulerCondition | None:
    """The trouble with one joint's continuous (F, C) angles (radians, file order, C = len(order),
    both clips' frames together), or None when its Euler channels are well-conditioned."""
    angles = np.asarray(angles, dtype=float)
    if angles.ndim != 2 or angles.shape[1] != len(order) or not 1 <= len(order) <= 3:
        raise PcaBlendError(
            f"joint '{joint}': angles of shape {angles.shape} do not match rotation order {order!r}"
        )
    if angles.shape[0] == 0:
        return None
    middle_peak = gain = None
    if len(order) == 3:
        # The twin triple has middle pi - a1 and 2*pi shifts change nothing: |cos a1| is the
        # distance from the lock on either, and arcsin(sin a1) the principal middle angle.
        cosine = np.abs(np.cos(angles[:, 1]))
        nearest = int(np.argmin(cosine))
        if cosine[nearest] < 1.0 / GIMBAL_GAIN:
            middle_peak = float(np.degrees(np.arcsin(np.sin(angles[nearest, 1]))))
            gain = 1.0 / max(float(cosine[nearest]), 1e-12)
    spans = np.degrees(angles.max(axis=0) - angles.min(axis=0))
    wide = {f"{axis}rotation": float(span) for axis, span in zip(order, spans) if span > FULL_TURN_DEG}
    if middle_peak is None and not wide:
        return None
    return EulerCondition(joint, order, middle_peak, gain, wide)


def euler_conditions(joints: list[tuple[str, str, np.ndarray]]) -> list[EulerCondition]:
    """The ill-conditioned joints among (name, order, continuous (F, C) angles) in joint order."""
    found = (joint_condition(name, order, angles) for name, order, angles in joints)
    return [condition for condition in found if condition is not None]


def euler_warnings(joints: list[tuple[str, str, np.ndarray]]) -> list[str]:
    """One line per ill-conditioned joint (see `EulerCondition.message`), in joint order."""
    return [condition.message for condition in euler_conditions(joints)]
