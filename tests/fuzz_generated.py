"""Whole BVH files made from random numbers, and damage done to any text, for the fuzz suite.

`random_pair` draws a skeleton (a random tree of 1 to 40 joints, grown depth first so that it
is a file's order: any channel layout and rotation order, End Sites or none, zero-length
bones) and two motions on it (0 to 90 frames, smooth or noisy, still or at gimbal lock,
frame times across the supported range): the pair a blend needs, since both clips must share
a layout. `extra_joints_pair` puts a few random joints (twist bones, chains, joints with
positions) on the sample walk, so the feet, contacts and cycles have a real gait to find.
`damaged` edits a text: words replaced, deleted or inserted, lines dropped or repeated,
bytes flipped. Every draw comes from the numpy generator it is given: seeded, repeatable.
"""

from __future__ import annotations

import numpy as np

from bounds_rigs import big_rig
from pca_blend.core.io.bvh import MAX_MAGNITUDE, format_bvh
from pca_blend.core.motion.clip import MAX_FRAME_TIME, MIN_FRAME_TIME, Clip, Joint, Skeleton

POSITIONS = ("Xposition", "Yposition", "Zposition")
ROTATIONS = ("Xrotation", "Yrotation", "Zrotation")
# Names a rig may use, so that some random trees are searched for legs by name too.
NAMES = ("Hips", "Spine", "Spine1", "Chest", "Neck", "Head", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase",
         "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase", "LeftArm", "RightArm", "lfoot", "rfoot",
         "Foot_L", "Foot_R", "Tail", "joint_Root", "Ünïcode", "x" * 60)
FRAME_TIMES = (1 / 30, 1 / 60, 1 / 120, 0.02, 0.04, 0.1, MIN_FRAME_TIME, MAX_FRAME_TIME, 1 / 24000)
# Words for edits: keywords, numbers and junk, so that some edits still parse.
WORDS = ("{", "}", "ROOT", "JOINT", "End", "Site", "OFFSET", "CHANNELS", "MOTION", "Frames:", "Frame", "Time:",
         "0", "1", "3", "6", "-1", "0.0", "1e7", "nan", "inf", "1e308", "-0", "1.2.3", "abc", "Xrotation",
         "Zposition", "Hips", "\x1b", "٣", "9" * 400)


def pick(rng: np.random.Generator, values):
    return values[int(rng.integers(len(values)))]


def edit_word(rng: np.random.Generator, line: str, tokens) -> tuple[str, int, int]:
    """The line with one word replaced by, deleted for, or preceded by one of `tokens`; and
    which of those (0, 1, 2) at which word."""
    words = line.split() or [""]
    position = int(rng.integers(len(words)))
    action = int(rng.integers(3))
    token = pick(rng, tokens)
    if action == 0:
        words[position] = token
    elif action == 1:
        del words[position]
    else:
        words.insert(position, token)
    return " ".join(words), action, position


def _channels(rng: np.random.Generator, is_root: bool) -> tuple[str, ...]:
    kind = rng.random()
    rotations = tuple(rng.permutation(ROTATIONS))
    if is_root and kind < 0.8:
        positions = tuple(rng.permutation(POSITIONS)) if rng.random() < 0.2 else POSITIONS
        return positions + rotations
    if kind < 0.65:
        return rotations
    if kind < 0.75:
        return POSITIONS + rotations  # every joint with 6 channels, as Blender's exporter writes
    if kind < 0.85:
        return rotations[: int(rng.integers(1, 3))]  # a hinge, or two axes
    if kind < 0.93:
        return ()
    return tuple(rng.permutation(POSITIONS + ROTATIONS)[: int(rng.integers(1, 7))])


def random_skeleton(rng: np.random.Generator, max_joints: int = 40) -> Skeleton:
    """A random tree in depth-first order: each new joint the child of an open one."""
    count = int(rng.integers(1, max_joints + 1))
    joints: list[Joint] = []
    open_joints: list[int] = []
    used: set[str] = set()
    for index in range(count):
        while open_joints and rng.random() < 0.3:
            open_joints.pop()
        parent = open_joints[-1] if open_joints else (-1 if index == 0 else 0)
        name = pick(rng, NAMES) if rng.random() < 0.5 else f"j{index}"
        if name in used:
            name = f"{name}_{index}"
        used.add(name)
        scale = pick(rng, (0.0, 1.0, 10.0, 100.0)) if rng.random() < 0.2 else 10.0
        offset = np.zeros(3) if index == 0 else np.round(rng.normal(0.0, scale, 3), 3)
        site = np.round(rng.normal(0.0, 5.0, 3), 3) if rng.random() < 0.4 else None
        joints.append(Joint(name, parent, offset, _channels(rng, index == 0), site))
        open_joints.append(index)
    return Skeleton(tuple(joints))


def random_motion(rng: np.random.Generator, skeleton: Skeleton, frame_count: int) -> np.ndarray:
    """(frame_count, channels) values, rotations in radians: smooth waves, noise, a still
    pose, gimbal lock or values near the reader's limit."""
    count = skeleton.channel_count
    frames = np.arange(frame_count)[:, None]
    style = rng.random()
    amplitude = rng.uniform(0.0, 120.0, (1, count))
    period = rng.uniform(8.0, 80.0, (1, count))
    degrees = rng.uniform(-180.0, 180.0, (1, count)) + amplitude * np.sin(2 * np.pi * frames / period)
    if style < 0.1:
        degrees = np.repeat(degrees[:1], frame_count, axis=0)  # not a frame of motion
    elif style < 0.2:
        degrees = rng.uniform(-180.0, 180.0, (frame_count, count))
    elif style < 0.25:
        degrees[:, 1::3] = 90.0  # middle angles at gimbal lock
    elif style < 0.3:
        degrees = np.clip(degrees * 1e4, -MAX_MAGNITUDE, MAX_MAGNITUDE)
    motion = np.deg2rad(degrees)
    positions = skeleton.position_columns()
    walk = np.cumsum(rng.normal(0.0, 1.0, (frame_count, positions.size)), axis=0)
    motion[:, positions] = np.clip(walk + rng.normal(0.0, 50.0, (1, positions.size)), -MAX_MAGNITUDE, MAX_MAGNITUDE)
    return motion


def _frames(rng: np.random.Generator) -> int:
    return int(pick(rng, (0, 1, 2, 3))) if rng.random() < 0.1 else int(rng.integers(4, 91))


def random_pair(rng: np.random.Generator) -> tuple[Clip, Clip]:
    """Two clips on one random skeleton, with their own frame counts and frame times; the
    second (the partner) always one a blend takes (its own skeleton aside)."""
    skeleton = random_skeleton(rng)
    clip = Clip("a", skeleton, float(pick(rng, FRAME_TIMES)), random_motion(rng, skeleton, _frames(rng)),
                source="random_a.bvh")
    # The partner is always a clip a blend takes, so that a refusal is about the file.
    partner_time = float(pick(rng, [t for t in FRAME_TIMES if MIN_FRAME_TIME <= t <= MAX_FRAME_TIME]))
    partner = Clip("b", skeleton, partner_time, random_motion(rng, skeleton, int(rng.integers(4, 91))),
                   source="random_b.bvh")
    return clip, partner


def extra_joints_pair(rng: np.random.Generator, walk_a: Clip, walk_b: Clip) -> tuple[Clip, Clip]:
    """The sample walks (their first two gait cycles) with the same few random joints added
    under the head, a chain or flat, moving by up to 30 degrees."""
    # Two of the walks' four gait cycles, and a few frames: the blend's time grows with both.
    walk_a, walk_b = (walk.with_motion(walk.motion[:125]) for walk in (walk_a, walk_b))
    joint_count = len(walk_a.skeleton.joints) + int(rng.integers(1, 40))
    depth = None if rng.random() < 0.5 else 4 + int(rng.integers(0, joint_count - len(walk_a.skeleton.joints) + 1))
    seed = int(rng.integers(1 << 30))
    return (big_rig(walk_a, joint_count, depth, seed=seed, amplitude_deg=float(rng.uniform(0.0, 30.0))),
            big_rig(walk_b, joint_count, depth, seed=seed + 1, amplitude_deg=float(rng.uniform(0.0, 30.0))))


def clip_bytes(clip: Clip) -> bytes:
    return format_bvh(clip).encode()


def damaged(rng: np.random.Generator, data: bytes, edits: int) -> tuple[str, bytes]:
    """``data`` with ``edits`` random edits (words, lines or bytes); a label says which."""
    labels = []
    for _ in range(edits):
        kind = rng.random()
        if kind < 0.5:
            data, label = _word_edit(rng, data)
        elif kind < 0.75:
            data, label = _line_edit(rng, data)
        else:
            data, label = _byte_edit(rng, data)
        labels.append(label)
    return "; ".join(labels), data


def _word_edit(rng: np.random.Generator, data: bytes) -> tuple[bytes, str]:
    lines = data.decode("utf-8", "surrogateescape").split("\n")
    header = next((i for i, line in enumerate(lines) if line.strip().upper() == "MOTION"), len(lines) - 1)
    # Half the edits land in the hierarchy, where they change the structure.
    index = int(rng.integers(header + 3)) if rng.random() < 0.5 else int(rng.integers(len(lines)))
    index = min(index, len(lines) - 1)
    lines[index], action, position = edit_word(rng, lines[index], WORDS)
    label = f"{('replace', 'delete', 'insert')[action]} word {position} of line {index + 1}"
    return "\n".join(lines).encode("utf-8", "surrogateescape"), label


def _line_edit(rng: np.random.Generator, data: bytes) -> tuple[bytes, str]:
    lines = data.split(b"\n")
    i, j = (int(v) for v in rng.integers(0, len(lines), 2))
    action = int(rng.integers(3))
    if action == 0:
        del lines[i]
    elif action == 1:
        lines.insert(i, lines[j])
    else:
        lines[i], lines[j] = lines[j], lines[i]
    return b"\n".join(lines), f"{('delete', 'repeat', 'swap')[action]} lines {i + 1}, {j + 1}"


def _byte_edit(rng: np.random.Generator, data: bytes) -> tuple[bytes, str]:
    if not data:
        return bytes(rng.integers(0, 256, 8, dtype=np.uint8)), "random bytes"
    at = int(rng.integers(len(data)))
    action = int(rng.integers(4))
    value = bytes([int(rng.integers(256))])
    if action == 0:
        data = data[:at] + value + data[at + 1:]
    elif action == 1:
        data = data[:at] + value + data[at:]
    elif action == 2:
        data = data[:at] + data[at + 1:]
    else:
        span = int(rng.integers(1, 64))
        data = data[:at] + data[at:at + span] * int(rng.integers(2, 5)) + data[at + span:]
    return data, f"{('set', 'insert', 'delete', 'repeat')[action]} byte(s) at {at}"
