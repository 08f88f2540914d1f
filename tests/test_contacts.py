"""Foot contacts: feet found by name or shape, contacts from height and speed, foot skate."""

from dataclasses import replace
from functools import lru_cache

import numpy as np
import pytest

from conftest import SAMPLE_DIR, mocap_files
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.motion.clip import Clip, Joint, Skeleton
from pca_blend.core.gait.contacts import (
    Foot,
    detect_contacts,
    find_feet,
    foot_points,
    foot_skate,
    leg_length,
    remove_flicker,
    side_and_part,
)
from pca_blend.core.errors import PcaBlendError
from helpers import end_site_positions, joint_positions
from skeleton_shapes import quadruped_walk, with_still_top, z_up_clip

FRAMES_PER_CYCLE = 60  # sample_bvh/README.md
SAMPLE_NAMES = ("walk_a", "walk_b")
REAL = [pytest.param(path.name, id=path.stem) for path in mocap_files()]
LEG_NAMES = {  # hip, knee, ankle, toe of the left leg, by the file's naming
    "131": ("LeftHip", "LeftKnee", "LeftAnkle", "LeftToe"),
    "137": ("lfemur", "ltibia", "lfoot", "ltoes"),
    "142": ("lfemur", "ltibia", "lfoot", "ltoes"),
}


@lru_cache(maxsize=None)
def sample(name: str) -> Clip:
    return read_bvh(SAMPLE_DIR / f"{name}.bvh")


@lru_cache(maxsize=None)
def real(folder: str, name: str) -> Clip:
    return read_bvh(f"{folder}/{name}")


def names(clip: Clip, foot: Foot) -> tuple[str, str, str, str]:
    joints = clip.skeleton.joints
    return tuple(joints[i].name for i in (foot.hip, foot.knee, foot.ankle, foot.toe))


def scaled(clip: Clip, factor: float) -> Clip:
    """The clip in other units: offsets, End Sites and position channels times ``factor``."""
    joints = tuple(
        replace(j, offset=j.offset * factor, end_site=None if j.end_site is None else j.end_site * factor)
        for j in clip.skeleton.joints
    )
    skeleton = Skeleton(joints)
    motion = clip.motion.copy()
    motion[:, skeleton.position_columns()] *= factor
    return replace(clip, skeleton=skeleton, motion=motion)


def half_rate(clip: Clip) -> Clip:
    """Every other frame, each lasting twice as long."""
    return clip.with_motion(clip.motion[::2], frame_time=2.0 * clip.frame_time)


def unnamed(clip: Clip) -> Clip:
    """The clip with every joint renamed 'j0', 'j1', ...: nothing to find by name."""
    joints = tuple(replace(j, name=f"j{i}") for i, j in enumerate(clip.skeleton.joints))
    return replace(clip, skeleton=Skeleton(joints))


def changes(contacts: np.ndarray, side: int) -> np.ndarray:
    """Frames where one foot's contact state changes (the first frame of the new state)."""
    return np.flatnonzero(np.diff(contacts[:, side].astype(int))) + 1


def onsets(contacts: np.ndarray, side: int) -> np.ndarray:
    column = contacts[:, side]
    return np.flatnonzero(column[1:] & ~column[:-1]) + 1


@pytest.mark.parametrize(
    "name, expected",
    [
        ("LeftFoot", ("left", "foot")),
        ("RightToeBase", ("right", "toebase")),
        ("LeftUpLeg", ("left", "upleg")),
        ("lfemur", ("left", "femur")),
        ("rtibia", ("right", "tibia")),
        ("RHipJoint", ("right", "hipjoint")),
        ("mixamorig:LeftFoot", ("left", "foot")),
        ("Character1_RightLeg", ("right", "leg")),
        ("foot_l", ("left", "foot")),
        ("Foot.R", ("right", "foot")),
        ("FootLeft", ("left", "foot")),
        ("Hips", (None, "hips")),
    ],
)
def test_joint_names_give_side_and_part(name, expected):
    assert side_and_part(name) == expected


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_sample_feet_are_found_by_name(name):
    clip = sample(name)
    left, right = find_feet(clip.skeleton)
    assert (left.side, right.side) == ("left", "right")
    assert names(clip, left) == ("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase")
    assert names(clip, right) == ("RightUpLeg", "RightLeg", "RightFoot", "RightToeBase")


@pytest.mark.mocap
@pytest.mark.parametrize("name", REAL)
def test_real_feet_are_found_by_name(mocap, name):
    clip = real(str(mocap), name)
    left, right = find_feet(clip.skeleton)
    expected = LEG_NAMES[name[:3]]
    assert names(clip, left) == expected
    mirrored = tuple(n.replace("Left", "Right") if "Left" in n else "r" + n[1:] for n in expected)
    assert names(clip, right) == mirrored


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_unnamed_feet_fall_back_to_the_lowest_end_effectors(name):
    clip = sample(name)
    assert find_feet(unnamed(clip).skeleton) == find_feet(clip.skeleton)


@pytest.mark.mocap
@pytest.mark.parametrize("name", REAL)
def test_unnamed_real_feet_fall_back_to_the_lowest_end_effectors(mocap, name):
    clip = real(str(mocap), name)
    assert find_feet(unnamed(clip).skeleton) == find_feet(clip.skeleton)


def test_a_skeleton_with_one_leg_names_the_problem():
    rotations = ("Zrotation", "Xrotation", "Yrotation")
    joints = (
        Joint("Hips", -1, np.zeros(3), ("Xposition", "Yposition", "Zposition") + rotations),
        Joint("LeftUpLeg", 0, np.array([9.0, 0.0, 0.0]), rotations),
        Joint("LeftLeg", 1, np.array([0.0, -45.0, 0.0]), rotations),
        Joint("LeftFoot", 2, np.array([0.0, -45.0, 0.0]), rotations, np.array([0.0, -8.0, 10.0])),
        Joint("Head", 0, np.array([0.0, 60.0, 0.0]), rotations, end_site=np.array([0.0, 10.0, 0.0])),
    )
    with pytest.raises(PcaBlendError, match=r"top joint 'Hips'.*\(at 'LeftFoot'\) have no mirror images"):
        find_feet(Skeleton(joints))


def test_a_foot_without_toe_joint_uses_the_ankle_end_site():
    rotations = ("Zrotation", "Xrotation", "Yrotation")
    joints = [Joint("Hips", -1, np.zeros(3), ("Xposition", "Yposition", "Zposition") + rotations)]
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        hip = len(joints)
        joints += [
            Joint(f"{side}Thigh", 0, np.array([sign * 9.0, 0.0, 0.0]), rotations),
            Joint(f"{side}Shin", hip, np.array([0.0, -45.0, 0.0]), rotations),
            Joint(f"{side}Ankle", hip + 1, np.array([0.0, -45.0, 0.0]), rotations, np.array([0, -8.0, 12])),
        ]
    skeleton = Skeleton(tuple(joints))
    left, right = find_feet(skeleton)
    assert (left.hip, left.knee, left.ankle, left.toe, left.toe_end_site) == (1, 2, 3, 3, True)
    motion = np.random.default_rng(3).normal(0.0, 0.3, (5, skeleton.channel_count))
    clip = Clip("plain", skeleton, 1 / 30, motion)
    assert np.allclose(foot_points(clip, right)[:, 1], end_site_positions(clip)[6], atol=1e-12)


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_sample_leg_length_is_thigh_plus_shank(name):
    clip = sample(name)
    left, right = find_feet(clip.skeleton)
    # sample_bvh/README.md: hip to ankle 91 cm (thigh 46 + shank 45)
    assert leg_length(clip.skeleton, left) == pytest.approx(91.0, abs=1e-9)
    assert leg_length(clip.skeleton, right) == pytest.approx(91.0, abs=1e-9)


@pytest.mark.mocap
@pytest.mark.parametrize("name", REAL)
def test_real_leg_length_is_knee_plus_ankle_offset(mocap, name):
    clip = real(str(mocap), name)
    skeleton = clip.skeleton
    for foot in find_feet(skeleton):
        knee, ankle = skeleton.joints[foot.knee], skeleton.joints[foot.ankle]
        expected = np.linalg.norm(knee.offset) + np.linalg.norm(ankle.offset)
        assert leg_length(skeleton, foot) == pytest.approx(expected, rel=1e-12)


def test_foot_points_are_the_ankle_and_toe_joint_positions():
    clip = sample("walk_b")
    positions = joint_positions(clip)
    for foot in find_feet(clip.skeleton):
        points = foot_points(clip, foot)
        assert points.shape == (clip.frame_count, 2, 3)
        assert np.allclose(points[:, 0], positions[:, foot.ankle], atol=1e-12)
        assert np.allclose(points[:, 1], positions[:, foot.toe], atol=1e-12)


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_sample_right_contacts_begin_at_the_right_heel_strikes(name):
    contacts = detect_contacts(sample(name))
    # sample_bvh/README.md: the right heel strikes on frames 0, 60, 120, 180
    strikes = onsets(contacts, 1)
    assert len(strikes) == 3
    assert np.all(np.abs(strikes - np.array([60, 120, 180])) <= 1)


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_sample_left_contacts_begin_half_a_cycle_after_the_right(name):
    contacts = detect_contacts(sample(name))
    strikes = onsets(contacts, 0)
    assert np.all(np.abs(strikes - np.array([30, 90, 150, 210])) <= 1)


@pytest.mark.parametrize("index, name", list(enumerate(SAMPLE_NAMES)))
def test_sample_stance_lasts_as_long_as_the_generator_made_it(generator, index, name):
    contacts = detect_contacts(sample(name))
    toe_off = generator.STYLES[index].toe_off  # fraction of the cycle the foot stands
    for side in range(2):
        fraction = contacts[:, side].mean()
        assert abs(fraction - toe_off) <= 3.0 / FRAMES_PER_CYCLE, (side, fraction, toe_off)


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_sample_contacts_alternate_between_the_feet(name):
    contacts = detect_contacts(sample(name))
    strikes = sorted([(f, 0) for f in onsets(contacts, 0)] + [(f, 1) for f in onsets(contacts, 1)])
    sides = [side for _, side in strikes]
    assert all(a != b for a, b in zip(sides, sides[1:]))


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_every_frame_has_a_foot_on_the_ground_in_a_walk(name):
    contacts = detect_contacts(sample(name))
    assert contacts.any(axis=1).all()


def raised_left_foot(knee_degrees: np.ndarray) -> Clip:
    """walk_b's frame 45 (left foot flat in mid-stance) held, the left knee bent per frame."""
    clip = sample("walk_b")
    motion = np.repeat(clip.motion[45:46], len(knee_degrees), axis=0)
    knee = clip.skeleton.joint_index("LeftLeg")
    column = clip.skeleton.channel_columns(knee)[clip.skeleton.joints[knee].channels.index("Xrotation")]
    motion[:, column] += np.radians(knee_degrees)
    return clip.with_motion(motion, frame_time=1 / 30)


def test_a_slow_foot_held_above_the_ground_is_not_in_contact():
    # 40 frames standing, the knee bends 60 degrees over 2 s (slowly), holds, and straightens
    ramp = 30.0 * (1.0 - np.cos(np.linspace(0.0, np.pi, 60)))
    knee = np.concatenate([np.zeros(40), ramp, np.full(40, 60.0), ramp[::-1], np.zeros(40)])
    contacts = detect_contacts(raised_left_foot(knee))
    assert contacts[:40, 0].all()
    assert not contacts[100:140, 0].any()
    assert contacts[-40:, 0].all()


def test_a_foot_held_up_all_clip_long_gets_no_ground_of_its_own():
    contacts = detect_contacts(raised_left_foot(np.full(60, 60.0)))
    assert not contacts[:, 0].any()


def test_a_few_frames_through_the_floor_leave_the_ground_level_alone():
    clip = sample("walk_b")
    motion = clip.motion.copy()
    motion[[50, 51, 52], clip.skeleton.channel_columns(0)[1]] -= 30.0  # the body dips 30 cm
    dipped, plain = detect_contacts(clip.with_motion(motion)), detect_contacts(clip)
    away = np.r_[0:45, 58:clip.frame_count]
    assert np.array_equal(dipped[away], plain[away])


def test_a_gap_shorter_than_the_minimum_is_filled():
    frame_time = 0.01  # minimum gap 0.08 s = 8 frames
    contacts = np.zeros((40, 2), dtype=bool)
    contacts[5:15, 0] = contacts[22:35, 0] = True  # a 7-frame gap
    contacts[5:15, 1] = contacts[23:35, 1] = True  # an 8-frame gap
    cleaned = remove_flicker(contacts, frame_time)
    assert cleaned[5:35, 0].all()
    assert np.array_equal(cleaned[:, 1], contacts[:, 1])


def test_a_contact_shorter_than_the_minimum_is_dropped():
    frame_time = 0.01  # minimum contact 0.05 s = 5 frames
    contacts = np.zeros((40, 2), dtype=bool)
    contacts[10:14, 0] = True
    contacts[10:15, 1] = True
    cleaned = remove_flicker(contacts, frame_time)
    assert not cleaned[:, 0].any()
    assert np.array_equal(cleaned[:, 1], contacts[:, 1])


def test_short_runs_at_the_clip_ends_are_kept():
    contacts = np.zeros((40, 2), dtype=bool)
    contacts[:2, 0] = contacts[-2:, 0] = True
    assert np.array_equal(remove_flicker(contacts, 0.01), contacts)


def test_a_cyclic_clip_fills_a_gap_across_the_seam():
    contacts = np.zeros((40, 2), dtype=bool)
    contacts[3:37, 0] = True  # the gap runs 37..39 then 0..2: 6 frames
    cleaned = remove_flicker(contacts, 0.01, cyclic=True)
    assert cleaned[:, 0].all()
    assert not remove_flicker(contacts, 0.01)[:, 0].all()


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_sample_contacts_do_not_depend_on_units(name):
    clip = sample(name)
    inches = scaled(clip, 1 / 2.54)
    assert np.array_equal(detect_contacts(inches), detect_contacts(clip))


@pytest.mark.mocap
@pytest.mark.parametrize("name", REAL)
def test_real_contacts_do_not_depend_on_units(mocap, name):
    clip = real(str(mocap), name)
    assert np.array_equal(detect_contacts(scaled(clip, 2.54)), detect_contacts(clip))


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_sample_contacts_do_not_depend_on_frame_rate(name):
    clip = sample(name)
    full, half = detect_contacts(clip), detect_contacts(half_rate(clip))
    for side in range(2):
        times_full = changes(full, side) * clip.frame_time
        times_half = changes(half, side) * 2.0 * clip.frame_time
        assert len(times_half) == len(times_full)
        assert np.all(np.abs(times_half - times_full) <= 2.0 * clip.frame_time)


@pytest.mark.mocap
def test_real_contacts_do_not_depend_on_frame_rate(mocap):
    clip = real(str(mocap), "131_01.bvh")
    full, half = detect_contacts(clip), detect_contacts(half_rate(clip))
    for side in range(2):
        times_full = changes(full, side) * clip.frame_time
        times_half = changes(half, side) * 2.0 * clip.frame_time
        assert len(times_half) == len(times_full)
        assert np.all(np.abs(times_half - times_full) <= 2.0 * clip.frame_time)


def still_clip(frame_count: int = 30, frame_time: float = 1 / 30) -> Clip:
    """walk_b's first pose held for ``frame_count`` frames."""
    clip = sample("walk_b")
    return clip.with_motion(np.repeat(clip.motion[:1], frame_count, axis=0), frame_time=frame_time)


def test_foot_skate_of_a_still_clip_is_zero():
    clip = still_clip()
    skate = foot_skate(clip, np.ones((clip.frame_count, 2), dtype=bool))
    assert skate.leg_lengths_per_second == 0.0
    assert skate.units_per_second == 0.0
    assert skate.contact_frames == 2 * clip.frame_count


def test_foot_skate_of_a_gliding_pose_is_its_speed():
    clip = still_clip()
    velocity = np.array([30.0, 0.0, -40.0])  # cm/s along X and Z: 50 cm/s
    motion = clip.motion.copy()
    root_position = clip.skeleton.channel_columns(0)[:3]  # Xposition Yposition Zposition
    motion[:, root_position] += np.arange(clip.frame_count)[:, None] * clip.frame_time * velocity
    skate = foot_skate(clip.with_motion(motion), np.ones((clip.frame_count, 2), dtype=bool))
    assert skate.units_per_second == pytest.approx(50.0, rel=1e-9)
    assert skate.leg_lengths_per_second == pytest.approx(50.0 / 91.0, rel=1e-9)


def test_foot_skate_ignores_vertical_motion():
    clip = still_clip()
    motion = clip.motion.copy()
    motion[:, clip.skeleton.channel_columns(0)[1]] += 5.0 * np.sin(np.arange(clip.frame_count))  # bob in Y
    skate = foot_skate(clip.with_motion(motion), np.ones((clip.frame_count, 2), dtype=bool))
    assert skate.units_per_second == 0.0


def test_foot_skate_without_contact_frames_is_zero():
    clip = sample("walk_a")
    skate = foot_skate(clip, np.zeros((clip.frame_count, 2), dtype=bool))
    assert (skate.leg_lengths_per_second, skate.units_per_second, skate.contact_frames) == (0.0, 0.0, 0)


def test_foot_skate_exclude_is_the_same_as_removing_those_contacts():
    clip = sample("walk_b")
    contacts = detect_contacts(clip)
    exclude = np.random.default_rng(7).random(contacts.shape) < 0.3
    with_exclude = foot_skate(clip, contacts, exclude=exclude)
    removed = foot_skate(clip, contacts & ~exclude)
    assert with_exclude == removed
    assert with_exclude.contact_frames == int((contacts & ~exclude).sum())


def test_foot_skate_rejects_contacts_of_another_shape():
    clip = sample("walk_a")
    with pytest.raises(PcaBlendError, match="do not fit clip"):
        foot_skate(clip, np.ones((clip.frame_count - 1, 2), dtype=bool))


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_sample_stance_feet_barely_move_next_to_swing_feet(name):
    clip = sample(name)
    contacts = detect_contacts(clip)
    stance = foot_skate(clip, contacts)
    swing = foot_skate(clip, ~contacts)
    assert stance.leg_lengths_per_second < 0.2
    assert stance.leg_lengths_per_second < 0.1 * swing.leg_lengths_per_second


@pytest.mark.mocap
@pytest.mark.parametrize("name", REAL)
def test_real_stance_feet_barely_move_next_to_swing_feet(mocap, name):
    clip = real(str(mocap), name)
    contacts = detect_contacts(clip)
    stance = foot_skate(clip, contacts)
    swing = foot_skate(clip, ~contacts)
    assert np.isfinite(stance.units_per_second)
    assert stance.leg_lengths_per_second < 0.3
    assert stance.leg_lengths_per_second < 0.15 * swing.leg_lengths_per_second


@pytest.mark.mocap
@pytest.mark.parametrize("name", REAL)
def test_real_foot_skate_per_leg_length_does_not_depend_on_units(mocap, name):
    clip = real(str(mocap), name)
    contacts = detect_contacts(clip)
    base, inches = foot_skate(clip, contacts), foot_skate(scaled(clip, 2.54), contacts)
    assert inches.leg_lengths_per_second == pytest.approx(base.leg_lengths_per_second, rel=1e-9)
    assert inches.units_per_second == pytest.approx(2.54 * base.units_per_second, rel=1e-9)
    assert inches.contact_frames == base.contact_frames


# --- any up axis, any top joint, any number of feet


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_sample_contacts_are_the_same_z_up(name):
    clip = sample(name)
    turned = z_up_clip(clip)
    assert np.array_equal(detect_contacts(turned, up="z"), detect_contacts(clip))
    contacts = detect_contacts(clip)
    skate, turned_skate = foot_skate(clip, contacts), foot_skate(turned, contacts, up="z")
    assert turned_skate.units_per_second == pytest.approx(skate.units_per_second, rel=1e-9)
    assert turned_skate.contact_frames == skate.contact_frames


@pytest.mark.mocap
@pytest.mark.parametrize("name", REAL)
def test_real_contacts_are_the_same_z_up(mocap, name):
    clip = real(str(mocap), name)
    assert np.array_equal(detect_contacts(z_up_clip(clip), up="z"), detect_contacts(clip))


def test_a_walk_under_a_still_top_joint_has_the_same_contacts():
    clip = sample("walk_b")
    assert np.array_equal(detect_contacts(with_still_top(clip)), detect_contacts(clip))


def near_a_change(plan: np.ndarray, frames: np.ndarray) -> bool:
    """Whether every frame lies within one frame of a change of the planned column."""
    changes = np.flatnonzero(np.diff(plan.astype(int))) + 1
    return all(np.min(np.abs(changes - frame)) <= 1 for frame in frames)


@pytest.mark.parametrize("front_raise", [0.0, 8.0])
def test_a_quadrupeds_four_feet_stand_when_planned(front_raise):
    # With the front paws 8 cm (0.25 leg lengths) above the hind paws in the rest pose,
    # and standing there, the front feet keep a ground of their own.
    walk = quadruped_walk(front_raise=front_raise)
    contacts = detect_contacts(walk.clip)
    assert contacts.shape == (walk.clip.frame_count, 4)
    for k in range(4):
        wrong = np.flatnonzero(contacts[:, k] != walk.stance[:, k])
        assert len(wrong) <= 4 and near_a_change(walk.stance[:, k], wrong), (k, wrong)


def test_a_quadrupeds_contacts_are_the_same_z_up():
    walk = quadruped_walk()
    assert np.array_equal(detect_contacts(z_up_clip(walk.clip), up="z"), detect_contacts(walk.clip))


def test_a_quadrupeds_standing_paws_do_not_skate():
    walk = quadruped_walk()
    stance = walk.stance
    inner = stance & np.roll(stance, 1, axis=0) & np.roll(stance, -1, axis=0)  # away from lift-off and touch-down
    skate = foot_skate(walk.clip, inner)
    assert skate.contact_frames == int(inner.sum())
    assert skate.units_per_second < 1e-9
    swing = foot_skate(walk.clip, ~stance)
    assert swing.units_per_second > 50.0  # faster than the body (50 cm/s) on average


def test_contacts_of_some_feet_are_their_columns():
    walk = quadruped_walk()
    feet = find_feet(walk.clip.skeleton)
    assert np.array_equal(detect_contacts(walk.clip, feet[2:]), detect_contacts(walk.clip)[:, 2:])
    with pytest.raises(PcaBlendError, match=r"\(192 frames, 2 feet\)"):
        foot_skate(walk.clip, np.ones((192, 4), dtype=bool), feet[2:])
