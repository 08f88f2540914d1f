"""The bundled sample walks: made by their generator, shaped like the paper's data, two
clearly different styles, feet on the ground."""

import numpy as np
import pytest

from conftest import SAMPLE_DIR
from pca_blend.core.io.bvh import read_bvh
from helpers import end_site_positions, joint_positions

FRAMES_PER_CYCLE = 60
NAMES = ("walk_a", "walk_b")


@pytest.fixture(scope="module")
def clips():
    return {name: read_bvh(SAMPLE_DIR / f"{name}.bvh") for name in NAMES}


def positions(clip):
    """Joint positions (F, J, 3) and End Site positions, with a lookup by joint name."""
    return joint_positions(clip), end_site_positions(clip), clip.skeleton.joint_index


# --- made by the generator -------------------------------------------------------------


def test_committed_samples_equal_the_generator_output(generator):
    texts = generator.sample_texts()
    assert sorted(texts) == [f"{name}.bvh" for name in NAMES]
    for file_name, text in texts.items():
        with open(SAMPLE_DIR / file_name, encoding="utf-8", newline="") as handle:
            assert handle.read() == text, f"{file_name} differs: run sample_bvh/make_samples.py --force"


def test_generator_refuses_to_overwrite_without_force(generator, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(generator, "SAMPLE_DIR", tmp_path)
    assert generator.main([]) == 0
    first = {path.name: path.read_bytes() for path in tmp_path.glob("*.bvh")}
    assert generator.main([]) == 2
    assert "exists" in capsys.readouterr().err
    assert generator.main(["--force"]) == 0
    assert {path.name: path.read_bytes() for path in tmp_path.glob("*.bvh")} == first


# --- shaped like the paper's data ------------------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_sample_has_20_joints_and_63_channels(clips, name):
    skeleton = clips[name].skeleton
    assert len(skeleton.joints) == 20
    assert skeleton.channel_count == 63
    assert len(skeleton.rotation_columns()) == 60


@pytest.mark.parametrize("name", NAMES)
def test_sample_root_has_6_channels_and_other_joints_3_rotations(clips, name):
    joints = clips[name].skeleton.joints
    assert joints[0].name == "Hips" and joints[0].parent == -1
    assert joints[0].channels == (
        "Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"
    )
    assert all(joint.channels == ("Zrotation", "Xrotation", "Yrotation") for joint in joints[1:])


def test_samples_share_one_skeleton(clips):
    a, b = (clips[name].skeleton for name in NAMES)
    assert a.joint_names == b.joint_names
    for joint_a, joint_b in zip(a.joints, b.joints):
        assert joint_a.parent == joint_b.parent
        assert np.array_equal(joint_a.offset, joint_b.offset)


@pytest.mark.parametrize("name", NAMES)
def test_sample_has_end_sites_on_head_hands_and_toes(clips, name):
    with_sites = {joint.name for joint in clips[name].skeleton.joints if joint.end_site is not None}
    assert with_sites == {"Head", "LeftHand", "RightHand", "LeftToeBase", "RightToeBase"}


@pytest.mark.parametrize("name", NAMES)
def test_sample_is_four_cycles_of_60_frames(clips, name):
    assert clips[name].frame_count == 4 * FRAMES_PER_CYCLE


@pytest.mark.parametrize("name", NAMES)
def test_sample_pose_repeats_every_60_frames(clips, name):
    clip = clips[name]
    rotations = clip.rotations
    assert np.abs(rotations[FRAMES_PER_CYCLE:] - rotations[:-FRAMES_PER_CYCLE]).max() < np.radians(1e-3)
    # the root comes back to the same height and side, one stride further along +Z
    root = clip.motion[:, :3]
    per_cycle = root[FRAMES_PER_CYCLE:] - root[:-FRAMES_PER_CYCLE]
    assert np.abs(per_cycle[:, :2]).max() < 1e-3
    assert np.ptp(per_cycle[:, 2]) < 1e-3 and per_cycle[0, 2] > 0


@pytest.mark.parametrize("name", NAMES)
def test_sample_is_y_up_in_centimetres_walking_along_plus_z(clips, name):
    joint, site, index = positions(clips[name])
    head = site[index("Head")][:, 1]
    ankles = joint[:, [index("LeftFoot"), index("RightFoot")], 1]
    assert np.all(head > joint[:, 0, 1]) and np.all(joint[:, 0, 1] > ankles.max(axis=1))
    assert 150 < head.mean() < 190  # a person's height in cm
    assert np.all(np.diff(joint[:, 0, 2]) > 0)  # the root moves forward on every frame
    sideways = np.ptp(joint[:, 0, 0])
    assert sideways < 10


# --- two clearly different styles ------------------------------------------------------


def trunk_inclination(clip) -> np.ndarray:
    """(F,) forward lean in degrees of the line from the hips to the neck."""
    joint, _, index = positions(clip)
    trunk = joint[:, index("Neck")] - joint[:, index("Hips")]
    return np.degrees(np.arctan2(trunk[:, 2], trunk[:, 1]))


def test_walk_a_bends_forward_more_than_walk_b(clips):
    lean_a, lean_b = (trunk_inclination(clips[name]).mean() for name in NAMES)
    assert lean_a > 15
    assert lean_a - lean_b > 10


def hand_swing(clip) -> float:
    """Largest forward-backward travel of a hand relative to the root, in cm."""
    joint, site, index = positions(clip)
    return max(np.ptp(site[index(f"{side}Hand")][:, 2] - joint[:, 0, 2]) for side in ("Left", "Right"))


def test_walk_b_swings_its_arms_much_more_than_walk_a(clips):
    swing_a, swing_b = (hand_swing(clips[name]) for name in NAMES)
    assert swing_b > 3 * swing_a


def test_walk_b_travels_faster_with_longer_steps(clips):
    a, b = (clips[name] for name in NAMES)
    stride = {name: clips[name].motion[FRAMES_PER_CYCLE, 2] - clips[name].motion[0, 2] for name in NAMES}
    speed_a, speed_b = (
        stride[name] / (FRAMES_PER_CYCLE * clips[name].frame_time) for name in NAMES
    )
    assert stride["walk_b"] > 1.5 * stride["walk_a"]
    assert speed_b > 1.5 * speed_a
    assert a.frame_time > b.frame_time  # A's slower cycle spans more time in 60 frames


def test_walk_b_lands_on_the_heel_with_the_toes_up(clips):
    """With the ankle low (heel strike to foot flat), B's toes are clearly off the ground."""
    highest = {}
    for name in NAMES:
        joint, _, index = positions(clips[name])
        ankle = joint[:, index("RightFoot"), 1]
        toe = joint[:, index("RightToeBase"), 1]
        highest[name] = toe[ankle < 12].max()
    assert highest["walk_b"] > 5
    assert highest["walk_a"] < 3


# --- plausible bodies and feet on the ground -------------------------------------------


def channel(clip, joint_name: str, channel_name: str) -> np.ndarray:
    skeleton = clip.skeleton
    index = skeleton.joint_index(joint_name)
    column = skeleton.channel_columns(index)[skeleton.joints[index].channels.index(channel_name)]
    return np.degrees(clip.motion[:, column])


@pytest.mark.parametrize("name", NAMES)
def test_knees_and_elbows_never_bend_backwards(clips, name):
    for side in ("Left", "Right"):
        assert channel(clips[name], f"{side}Leg", "Xrotation").min() > 2  # knee bends the foot back
        assert channel(clips[name], f"{side}ForeArm", "Xrotation").max() < -2  # elbow, the hand forward


@pytest.mark.parametrize("name", NAMES)
def test_lowest_toe_stays_on_the_ground(clips, name):
    joint, site, index = positions(clips[name])
    toes = [index("LeftToeBase"), index("RightToeBase")]
    points = np.concatenate([joint[:, toes, 1], np.stack([site[t][:, 1] for t in toes], axis=1)], axis=1)
    lowest = points.min(axis=1)
    assert np.abs(lowest).max() < 0.5


@pytest.mark.parametrize("name", NAMES)
def test_no_foot_point_goes_below_the_ground(clips, name):
    joint, site, index = positions(clips[name])
    for side in ("Left", "Right"):
        assert joint[:, index(f"{side}Foot"), 1].min() > 5  # the ankle is 8 cm above the sole
        assert joint[:, index(f"{side}ToeBase"), 1].min() > -0.1
        assert site[index(f"{side}ToeBase")][:, 1].min() > -0.1


@pytest.mark.parametrize("name", NAMES)
def test_foot_on_the_ground_does_not_slide(clips, name):
    joint, _, index = positions(clips[name])
    for side in ("Left", "Right"):
        toe = joint[:, index(f"{side}ToeBase")]
        grounded = toe[:, 1] < 0.05
        both = grounded[1:] & grounded[:-1]
        assert both.sum() > clips[name].frame_count / 3  # flat on the ground a good part of the time
        slide = np.linalg.norm(np.diff(toe[:, [0, 2]], axis=0), axis=1)[both]
        assert slide.max() < 0.05
