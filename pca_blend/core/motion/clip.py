"""A motion clip as one plain object: skeleton, channel values, frame time."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from ..errors import PcaBlendError

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")

# Largest magnitude of a channel value (file units, degrees) pca_blend reads or writes. Blender
# keeps bones and keys in float32, which resolves 0.06 units or 0.1 degrees at 1e6 and
# overflows at 3.4e38 (bones collapse, keys turn into inf): a larger number is noise, not
# motion capture.
MAX_VALUE = 1e6

# The largest skeletons pca_blend takes: joints in all, and joints from the root down to the
# deepest (the root is at depth 1). Twice the joints of a full body-and-face game rig, and
# ten times the nesting of its longest chain (a tail or a tentacle of 20-30 bones); every step
# of the blend stays near linear in the joints up to here (README, "Safety").
MAX_JOINTS = 2000
MAX_JOINT_DEPTH = 256
JOINTS_NOTE = "a full body-and-face game rig has about 1,100"


@dataclass(frozen=True)
class Joint:
    """One ROOT or JOINT of a BVH hierarchy, with its channels as the file lists them."""

    name: str
    parent: int  # index into Skeleton.joints; -1 for the root
    offset: np.ndarray  # (3,) in file units
    channels: tuple[str, ...]  # e.g. ("Zrotation", "Xrotation", "Yrotation"), file order
    end_site: np.ndarray | None = None  # (3,) offset of the End Site, if the joint has one

    @property
    def rotation_order(self) -> str:
        """Axes of the rotation channels in file order, e.g. 'ZXY' (R = Rz @ Rx @ Ry)."""
        return "".join(c[0] for c in self.channels if c in ROTATION_CHANNELS)

    @property
    def has_position(self) -> bool:
        return any(c in POSITION_CHANNELS for c in self.channels)


@dataclass(frozen=True)
class Skeleton:
    """The hierarchy: joints in file (depth-first) order, which is also the channel order.

    Lookups by name, a joint's columns, its children and its depth are tables built once per
    skeleton (a rig of MAX_JOINTS joints would make a search per lookup quadratic).
    """

    joints: tuple[Joint, ...]

    @property
    def channel_count(self) -> int:
        return int(self._channel_starts[-1])

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    def joint_index(self, name: str) -> int:
        """Index of the joint called ``name`` (the first, if names repeat); KeyError if none."""
        return self._index_by_name[name]

    def channel_labels(self) -> list[str]:
        """One label per motion column, e.g. 'Hips.Zrotation'."""
        return [f"{j.name}.{c}" for j in self.joints for c in j.channels]

    def channel_columns(self, joint_index: int) -> list[int]:
        """Motion columns of one joint's channels, in the file's order."""
        start = int(self._channel_starts[joint_index])
        return list(range(start, start + len(self.joints[joint_index].channels)))

    def joint_rotation_columns(self, joint_index: int) -> list[int]:
        """Motion columns of one joint's rotation channels, in the file's (rotation) order."""
        joint = self.joints[joint_index]
        return [c for c, channel in zip(self.channel_columns(joint_index), joint.channels)
                if channel in ROTATION_CHANNELS]

    def rotation_triples(self) -> list[tuple[str, str, list[int]]]:
        """Per joint with rotation channels: its name, rotation order (file order) and its
        columns among ``rotation_columns()`` (the column space of ``Clip.rotations``)."""
        triples = []
        start = 0
        # rotation_columns() lists rotation channels in channel order, so a joint's own
        # rotation channels are consecutive there, in its file order.
        for joint in self.joints:
            count = len(joint.rotation_order)
            if count:
                triples.append((joint.name, joint.rotation_order, list(range(start, start + count))))
            start += count
        return triples

    def rotation_columns(self) -> np.ndarray:
        """Motion columns holding rotation channels (the analysis uses only these)."""
        return self._columns_of_kind[0].copy()

    def position_columns(self) -> np.ndarray:
        return self._columns_of_kind[1].copy()

    def children_of(self, joint_index: int) -> tuple[int, ...]:
        """The joints whose parent is ``joint_index``, in file order."""
        return self._children[joint_index]

    def depth_of(self, joint_index: int) -> int:
        """Number of ancestors of a joint: 0 for a top joint (one without a parent)."""
        return int(self._depths[joint_index])

    def nesting(self) -> tuple[int, str]:
        """Joints from the top joint down to the deepest (a lone root: 1), and the deepest's
        name (the first in file order); (0, '') without joints."""
        if not self.joints:
            return 0, ""
        deepest = int(np.argmax(self._depths))
        return int(self._depths[deepest]) + 1, self.joints[deepest].name

    @cached_property
    def _index_by_name(self) -> dict[str, int]:
        index_by_name: dict[str, int] = {}
        for index, joint in enumerate(self.joints):
            index_by_name.setdefault(joint.name, index)
        return index_by_name

    @cached_property
    def _channel_starts(self) -> np.ndarray:
        """(J + 1,) the first motion column of each joint, and the channel count last."""
        return np.concatenate([[0], np.cumsum([len(j.channels) for j in self.joints], dtype=int)]).astype(int)

    @cached_property
    def _columns_of_kind(self) -> tuple[np.ndarray, np.ndarray]:
        kinds = [c for j in self.joints for c in j.channels]
        rotations = np.array([i for i, c in enumerate(kinds) if c in ROTATION_CHANNELS], dtype=int)
        positions = np.array([i for i, c in enumerate(kinds) if c in POSITION_CHANNELS], dtype=int)
        return rotations, positions

    @cached_property
    def _children(self) -> tuple[tuple[int, ...], ...]:
        children: list[list[int]] = [[] for _ in self.joints]
        for index, joint in enumerate(self.joints):
            if 0 <= joint.parent < len(self.joints):
                children[joint.parent].append(index)
        return tuple(tuple(c) for c in children)

    @cached_property
    def _depths(self) -> np.ndarray:
        """Ancestors per joint, counted from the top joints down (-1 for a joint on a cycle of
        parents, which no reader makes)."""
        depths = np.full(len(self.joints), -1, dtype=int)
        stack = [(index, 0) for index, joint in enumerate(self.joints) if joint.parent < 0]
        while stack:
            index, depth = stack.pop()
            depths[index] = depth
            stack.extend((child, depth + 1) for child in self._children[index])
        return depths


class JointRotations(dict):
    """Joint index -> (F, 3, 3) local rotations carried by a clip (see `Clip.joint_rotations`),
    each read-only and equal to its joint's Euler channels' rotations to rounding. A dict
    of its own kind, so that the forward kinematics' memo can hold a weak reference to it."""

    def __init__(self, rotations=()) -> None:
        super().__init__()
        for index, matrices in dict(rotations).items():
            matrices = np.asarray(matrices, dtype=float)
            if matrices.flags.writeable:
                matrices = matrices.view()
                matrices.setflags(write=False)
            self[int(index)] = matrices

    def updated(self, rotations) -> JointRotations:
        """A copy with ``rotations`` (joint index -> (F, 3, 3)) added or replaced."""
        joined = JointRotations(self)
        joined.update(JointRotations(rotations))
        return joined


@dataclass(frozen=True)
class Clip:
    """A motion: per frame one row of channel values.

    Rotation channels are in radians (the file's degrees converted on reading), position
    channels in file units, columns in the skeleton's channel order.
    """

    name: str
    skeleton: Skeleton
    frame_time: float  # seconds per frame
    motion: np.ndarray  # (frame_count, channel_count), float64
    source: str = field(default="", compare=False)  # file the clip came from, for messages
    # Joint index -> (frame_count, 3, 3) the local rotations its Euler channels stand for, where
    # the clip was made from rotations (a decode, the foot lock): forward kinematics and the
    # bake take them instead of turning the channels back into matrices (`known_rotations`).
    joint_rotations: JointRotations | None = field(default=None, compare=False, repr=False)

    @property
    def frame_count(self) -> int:
        return int(self.motion.shape[0])

    @property
    def duration(self) -> float:
        return self.frame_count * self.frame_time

    @property
    def rotations(self) -> np.ndarray:
        """(frame_count, K) rotation channels in radians: the data the PCA works on."""
        return self.motion[:, self.skeleton.rotation_columns()]

    def with_motion(self, motion: np.ndarray, **changes) -> Clip:
        """A copy of this clip with other channel values (and optionally other fields). The
        rotations it carries (`joint_rotations`) go along only with this very motion array
        (a renamed copy), unless given."""
        motion = np.asarray(motion, dtype=float)
        if "joint_rotations" not in changes and motion is not self.motion:
            changes["joint_rotations"] = None
        return replace(self, motion=motion, **changes)

    def known_rotations(self, index: int) -> np.ndarray | None:
        """(F, 3, 3) the carried local rotations of joint ``index`` (read-only), or None."""
        return None if self.joint_rotations is None else self.joint_rotations.get(index)

    def with_rotations(self, rotations: np.ndarray) -> Clip:
        """A copy with the rotation channels replaced, position channels kept."""
        motion = self.motion.copy()
        motion[:, self.skeleton.rotation_columns()] = rotations
        return self.with_motion(motion)


def skeleton_to_dict(skeleton: Skeleton) -> dict:
    """A JSON-ready description of the hierarchy (stored on armatures the add-on imports)."""
    return {
        "joints": [
            {
                "name": j.name,
                "parent": j.parent,
                "offset": [float(v) for v in j.offset],
                "channels": list(j.channels),
                "end_site": None if j.end_site is None else [float(v) for v in j.end_site],
            }
            for j in skeleton.joints
        ]
    }


def skeleton_from_dict(data: dict) -> Skeleton:
    """The inverse of `skeleton_to_dict`."""
    return Skeleton(
        tuple(
            Joint(
                name=str(j["name"]),
                parent=int(j["parent"]),
                offset=np.array(j["offset"], dtype=float),
                channels=tuple(str(c) for c in j["channels"]),
                end_site=None if j["end_site"] is None else np.array(j["end_site"], dtype=float),
            )
            for j in data["joints"]
        )
    )


def check_skeleton_bounds(skeleton: Skeleton, where: str) -> None:
    """Refuse a skeleton past MAX_JOINTS joints or MAX_JOINT_DEPTH joints deep; ``where``
    (the file or clip) starts the message."""
    count = len(skeleton.joints)
    if count > MAX_JOINTS:
        raise PcaBlendError(f"{where}: the skeleton has {count:,} joints: pca_blend takes at most "
                            f"{MAX_JOINTS:,} ({JOINTS_NOTE})")
    depth, deepest = skeleton.nesting()
    if depth > MAX_JOINT_DEPTH:
        raise PcaBlendError(f"{where}: joint '{deepest}' is nested {depth} joints deep: pca_blend takes "
                            f"hierarchies at most {MAX_JOINT_DEPTH} joints deep")


# Frame times pca_blend accepts: up to 10,000 frames a second (Blender's frame rate is an
# integer below 32,768) and down to one frame an hour.
MIN_FRAME_TIME = 1e-4
MAX_FRAME_TIME = 3600.0


def check_frame_time(clip: Clip) -> None:
    """Refuse frame times no motion capture has (they overflow speeds and Blender's frame rate)."""
    if not MIN_FRAME_TIME <= clip.frame_time <= MAX_FRAME_TIME:
        raise PcaBlendError(
            f"{clip.source or clip.name}: frame time {clip.frame_time:g} s is outside the range "
            f"pca_blend supports ({MIN_FRAME_TIME:g} to {MAX_FRAME_TIME:g} s)"
        )
