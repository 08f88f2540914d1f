"""A motion clip as one plain object: skeleton, channel values, frame time."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import PcaBlendError

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")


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
    """The hierarchy: joints in file (depth-first) order, which is also the channel order."""

    joints: tuple[Joint, ...]

    @property
    def channel_count(self) -> int:
        return sum(len(j.channels) for j in self.joints)

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    def joint_index(self, name: str) -> int:
        for index, joint in enumerate(self.joints):
            if joint.name == name:
                return index
        raise KeyError(name)

    def channel_labels(self) -> list[str]:
        """One label per motion column, e.g. 'Hips.Zrotation'."""
        return [f"{j.name}.{c}" for j in self.joints for c in j.channels]

    def channel_columns(self, joint_index: int) -> list[int]:
        """Motion columns of one joint's channels, in the file's order."""
        start = sum(len(j.channels) for j in self.joints[:joint_index])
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
        kinds = [c for j in self.joints for c in j.channels]
        return np.array([i for i, c in enumerate(kinds) if c in ROTATION_CHANNELS], dtype=int)

    def position_columns(self) -> np.ndarray:
        kinds = [c for j in self.joints for c in j.channels]
        return np.array([i for i, c in enumerate(kinds) if c in POSITION_CHANNELS], dtype=int)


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
        """A copy of this clip with other channel values (and optionally other fields)."""
        return replace(self, motion=np.asarray(motion, dtype=float), **changes)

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
