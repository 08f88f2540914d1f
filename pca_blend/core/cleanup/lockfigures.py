"""What the foot lock did, in figures for the report: root bob, knee speed, feet in the floor.

- Root acceleration: the 95th percentile of |d²h/dt²| of the motion root's world height h
  (along the up axis), second differences, file units per s². The lock's root drop adds to
  the base's own; the figure is given for the result and for the base clip, and their
  ratio when the base's root moves up and down at all (above the round-off of its heights:
  a root gliding at one height has no acceleration to compare with, the ratio is None).
- Knee speed: the geodesic angle between the knee's local rotations on consecutive frames,
  per second (°/s), its maximum over the frames and the legs; for the result, the raw blend
  and each input on its own frames.
- Sink: how far the lower of a foot's ankle and toe points lies below its floor (the base
  clip's ground level of that point), in leg lengths (the shorter leg's); negative when
  every foot stays above its floor on every frame.
"""

from __future__ import annotations

import numpy as np

from ..errors import PcaBlendError
from ..gait.contacts import Foot, feet_points, leg_length
from ..motion.clip import Clip
from ..motion.kinematics import joint_frames
from ..rotations.so3 import geodesic_angle
from ..gait.contacts import ground_levels
from ..motion.axes import up_vector
from ..motion.roots import top_joint
from .footlock import FootLock

ACCELERATION_PERCENTILE = 95.0
# Round-off of a second difference of heights is about 4 eps |h|; FK adds a few eps per joint.
ACCELERATION_ROUND_OFF = 64.0 * np.finfo(float).eps


def _root_height(clip: Clip, root: int | None, up: str) -> np.ndarray:
    """(F,) the root joint's (the top joint's for None) world height, file units."""
    root = top_joint(clip.skeleton) if root is None else root
    return joint_frames(clip, [root])[root][0] @ up_vector(up)


def root_vertical_acceleration(clip: Clip, root: int | None = None, up: str = "y") -> np.ndarray:
    """(F - 2,) |second difference| of the root joint's world height per s², file units."""
    return np.abs(np.diff(_root_height(clip, root, up), 2)) / clip.frame_time**2


def acceleration_round_off(clip: Clip, root: int | None = None, up: str = "y") -> float:
    """What `root_vertical_acceleration` can read from rounding alone, file units per s²."""
    scale = float(np.abs(_root_height(clip, root, up)).max(initial=0.0))
    return ACCELERATION_ROUND_OFF * scale / clip.frame_time**2


def knee_angular_speed(clip: Clip, feet: tuple[Foot, ...]) -> np.ndarray:
    """(F - 1, feet) turn of each knee's local rotation from one frame to the next, °/s."""
    # The memo's joints one by one (`joint_frames`): no (F, J, 3, 3) array of every joint.
    transforms = joint_frames(clip, [foot.knee for foot in feet])
    speeds = []
    for foot in feet:
        parent = clip.skeleton.joints[foot.knee].parent
        knee = transforms[foot.knee][1]
        local = knee if parent < 0 else np.swapaxes(transforms[parent][1], -1, -2) @ knee
        speeds.append(np.degrees(geodesic_angle(local[:-1], local[1:])) / clip.frame_time)
    return np.stack(speeds, axis=1) if speeds else np.zeros((max(clip.frame_count - 1, 0), 0))


def sink_below_floor(clip: Clip, feet: tuple[Foot, ...], floor: np.ndarray, up: str = "y") -> np.ndarray:
    """(F, feet) how far the lower of each foot's ankle and toe points lies below its floor
    ((feet, 2): ankle, toe), file units; negative above it."""
    axis = up_vector(up)
    points = feet_points(clip, feet)  # (F, feet, 2, 3): one look-up in the FK memo for all the feet
    columns = [np.maximum(floor[k, 0] - points[:, k, 0] @ axis, floor[k, 1] - points[:, k, 1] @ axis)
               for k in range(len(feet))]
    return np.stack(columns, axis=1)


def _same_legs(clip: Clip, reference: Clip, feet: tuple[Foot, ...]) -> tuple[Foot, ...]:
    """``feet`` of ``reference`` as joints of ``clip``, matched by name."""
    names = reference.skeleton.joint_names
    try:
        return tuple(Foot(foot.side, *(clip.skeleton.joint_index(names[j]) for j in (foot.hip, foot.knee, foot.ankle)))
                     for foot in feet)
    except KeyError as error:
        raise PcaBlendError(f"clip {clip.name!r} lacks a leg joint of {reference.name!r}: {error}") from error


def _percentile(values: np.ndarray) -> float:
    return float(np.percentile(values, ACCELERATION_PERCENTILE)) if values.size else 0.0


def _max(values: np.ndarray) -> float:
    return float(values.max()) if values.size else 0.0


def lock_figures(base_clip: Clip, inputs: tuple[Clip, ...], raw_clip: Clip, locked: FootLock,
                 feet: tuple[Foot, ...], up: str | None = None, root: int | None = None) -> dict:
    """The foot lock's figures (module docstring) as plain numbers.

    ``base_clip`` gave the contacts, the root path and the floor; ``inputs`` are the clips
    blended (A, B); ``raw_clip`` is the blend before the lock and ``locked`` the lock of it;
    ``up`` and ``root`` default to the lock's own.
    """
    up = locked.up if up is None else up
    root = locked.root if root is None else root
    leg = min(leg_length(base_clip.skeleton, foot) for foot in feet)
    result = locked.clip
    # Each clip's figures one after the other, so that its joints are still in the FK memo
    # (which keeps about two clips' legs at 100k frames) when the next figure asks for them;
    # the raw clip last, whose feet `blend_figures` measures next.
    base_acceleration = _percentile(root_vertical_acceleration(base_clip, root, up))
    base_moves = base_acceleration > acceleration_round_off(base_clip, root, up)
    floor = ground_levels(base_clip, feet, up)
    knee_inputs = [_max(knee_angular_speed(clip, _same_legs(clip, base_clip, feet))) for clip in inputs]
    fastest_input = max(knee_inputs, default=0.0)
    acceleration = _percentile(root_vertical_acceleration(result, root, up))
    knee_result = _max(knee_angular_speed(result, feet))
    sink = _max(sink_below_floor(result, feet, floor, up)) / leg
    knee_raw = _max(knee_angular_speed(raw_clip, feet))
    raw_sink = _max(sink_below_floor(raw_clip, feet, floor, up)) / leg
    drop = locked.root_drop
    return {
        "root_acceleration_p95": acceleration,
        "base_root_acceleration_p95": base_acceleration,
        "root_acceleration_ratio": acceleration / base_acceleration if base_moves else None,
        "root_drop_max": float(drop.max(initial=0.0)),
        "root_drop_max_leg_lengths": float(drop.max(initial=0.0)) / leg,
        "root_drop_frames": int(np.count_nonzero(drop > 0.0)),
        "root_drop_need_frames": int(np.count_nonzero(locked.need > 0.0)),  # contact frames asking for a drop
        "knee_speed_max_deg_per_s": knee_result,
        "raw_knee_speed_max_deg_per_s": knee_raw,
        "input_knee_speed_max_deg_per_s": knee_inputs,
        "knee_speed_ratio": knee_result / fastest_input if fastest_input > 0.0 else None,
        "raw_knee_speed_ratio": knee_raw / fastest_input if fastest_input > 0.0 else None,
        "sink_max_leg_lengths": sink,
        "raw_sink_max_leg_lengths": raw_sink,
        "notes": list(locked.notes),
    }
