"""Facing: the root's heading about the vertical split from the rest of its rotation."""

import numpy as np
import pytest

from conftest import mocap_files
from pca_blend.core.method import heading
from pca_blend.core.rotations import facing
from pca_blend.core.rotations.euler import (
    axis_rotation,
    euler_to_matrix,
    matrix_to_euler,
)
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.motion.clip import Clip, Joint, Skeleton
from pca_blend.core.errors import PcaBlendError
from pca_blend.core.rotations.continuity import make_continuous, twin_triples
from pca_blend.core.rotations.so3 import geodesic_angle, twist_angle
from helpers import joint_positions

ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation")
ROOT_ROTATION = slice(3, 6)  # the root's rotation columns in the motion, order ZYX


def random_rotations(count: int, seed: int) -> np.ndarray:
    """(count, 3, 3) rotations from uniformly random unit quaternions."""
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(4, count))
    w, x, y, z = q / np.linalg.norm(q, axis=0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


def turning_clip(frame_count: int = 150, seed: int = 0, root_channels=ROOT_CHANNELS) -> Clip:
    """A root that turns 200 degrees while it sways, plus a child joint, as a BVH reader gives
    them: principal Euler angles of smooth rotations."""
    skeleton = Skeleton(
        (
            Joint("Hips", -1, np.zeros(3), root_channels),
            Joint("Spine", 0, np.array([0.0, 10.0, 0.0]), ("Zrotation", "Xrotation", "Yrotation")),
        )
    )
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, frame_count)
    turn = np.radians(-20.0 + 200.0 * t)
    sway = rng.normal(0.0, 0.15, (2, 1)) * np.sin(2 * np.pi * 3 * t + rng.uniform(0, 6, (2, 1)))
    root = axis_rotation(turn, "Y") @ axis_rotation(sway[0], "X") @ axis_rotation(sway[1], "Z")
    motion = rng.normal(0.0, 0.3, (frame_count, skeleton.channel_count))
    motion[:, :3] = np.stack([np.sin(turn), np.full(frame_count, 90.0), 50.0 * t], axis=1)
    if "Zrotation" in root_channels:
        motion[:, ROOT_ROTATION] = matrix_to_euler(root, "ZYX")
    return Clip("turning", skeleton, 1 / 60, motion, source="turning.bvh")


def root_rotations(clip: Clip) -> np.ndarray:
    return euler_to_matrix(clip.motion[:, ROOT_ROTATION], "ZYX")


def real_clip_params():
    files = mocap_files()
    if not files:
        return [pytest.param(None, marks=pytest.mark.skip(reason="PCA_BLEND_MOCAP_DIR is not set"))]
    return [pytest.param(path, id=path.name) for path in files]


def real_root_rotations(clip: Clip) -> tuple[list[int], str, np.ndarray]:
    root = clip.skeleton.joints[0]
    channels = zip(clip.skeleton.channel_columns(0), root.channels)
    columns = [column for column, channel in channels if channel.endswith("rotation")]
    order = root.rotation_order
    return columns, order, euler_to_matrix(clip.motion[:, columns], order)


# --- headings of rotations --------------------------------------------------------------


def test_heading_turns_forward_plus_z_towards_plus_x():
    quarter = facing.heading_matrices(np.array([np.pi / 2]))[0]
    assert np.allclose(quarter @ [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], atol=1e-15)
    assert np.allclose(quarter @ [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)


def test_heading_of_a_pure_yaw_is_the_yaw_unwrapped_along_time():
    yaw = np.linspace(-3.0, 9.0, 200)  # more than a full turn
    assert np.allclose(facing.heading_angles(facing.heading_matrices(yaw)), yaw, atol=1e-12)


def test_split_heading_rebuilds_every_root_rotation():
    rotations = random_rotations(500, seed=1)
    headings, rest = facing.split_heading(rotations)
    assert np.abs(facing.heading_matrices(headings) @ rest - rotations).max() < 1e-12


def test_the_rest_has_no_twist_about_the_vertical():
    _, rest = facing.split_heading(random_rotations(500, seed=2))
    assert np.abs(twist_angle(rest, np.array([0.0, 1.0, 0.0]))).max() < 1e-12


def test_a_turn_about_the_vertical_adds_to_the_heading_exactly():
    rotations = random_rotations(300, seed=3)
    rotations = rotations[np.abs(twist_angle(rotations, np.array([0.0, 1.0, 0.0]))) < 2.5]  # away from +-pi
    turn = facing.heading_matrices(np.full(len(rotations), 0.6))
    # One frame at a time: unwrapping along time would join unrelated random rotations.
    turned = np.array([facing.heading_angles(r[None])[0] for r in turn @ rotations])
    own = np.array([facing.heading_angles(r[None])[0] for r in rotations])
    assert np.abs(np.angle(np.exp(1j * (turned - own - 0.6)))).max() < 1e-12


@pytest.mark.parametrize("up", ["y", "z"])
def test_a_forward_axis_tipped_near_vertical_still_gives_the_yaw(up):
    yaw = np.linspace(-3.0, 3.0, 50)
    tilt = "X"  # a pitch about a level axis, applied after the turn
    rotations = facing.heading_matrices(yaw, up) @ axis_rotation(np.full(50, np.radians(89.5)), tilt)
    assert np.allclose(facing.heading_angles(rotations, up), yaw, atol=1e-12)


def test_the_up_axis_must_be_y_or_z():
    with pytest.raises(PcaBlendError, match="up axis"):
        facing.heading_angles(random_rotations(3, seed=4), up="x")


# --- clips ------------------------------------------------------------------------------


def test_a_pure_yaw_root_has_the_identity_as_rest():
    clip = turning_clip()
    yaw = np.radians(np.linspace(-20.0, 180.0, clip.frame_count))
    motion = clip.motion.copy()
    motion[:, ROOT_ROTATION] = matrix_to_euler(facing.heading_matrices(yaw), "ZYX")
    rest_clip, headings = heading.remove_heading(clip.with_motion(motion))
    assert np.abs(rest_clip.motion[:, ROOT_ROTATION]).max() < 1e-12
    assert np.allclose(headings, yaw, atol=1e-12)


def test_remove_heading_changes_only_the_root_rotation_channels():
    clip = turning_clip()
    rest_clip, _ = heading.remove_heading(clip)
    others = np.ones(clip.skeleton.channel_count, dtype=bool)
    others[ROOT_ROTATION] = False
    assert np.array_equal(rest_clip.motion[:, others], clip.motion[:, others])
    assert not np.allclose(rest_clip.motion[:, ROOT_ROTATION], clip.motion[:, ROOT_ROTATION])


def test_the_rest_channels_are_continuous_and_the_rest_of_the_turn():
    clip = turning_clip()
    rest_clip, headings = heading.remove_heading(clip)
    rest = rest_clip.motion[:, ROOT_ROTATION]
    # The sway is at most a few tenths of a radian and 150 frames sample it finely.
    assert np.abs(rest).max() < 1.0 and np.abs(np.diff(rest, axis=0)).max() < 0.1
    rebuilt = facing.heading_matrices(headings) @ euler_to_matrix(rest, "ZYX")
    assert np.abs(rebuilt - root_rotations(clip)).max() < 1e-12


def test_apply_heading_undoes_remove_heading():
    clip = turning_clip()
    rebuilt = heading.apply_heading(*heading.remove_heading(clip))
    assert np.abs(root_rotations(rebuilt) - root_rotations(clip)).max() < 1e-12
    others = np.ones(clip.skeleton.channel_count, dtype=bool)
    others[ROOT_ROTATION] = False
    assert np.array_equal(rebuilt.motion[:, others], clip.motion[:, others])


def test_apply_heading_with_a_reference_gives_back_the_original_channel_values():
    clip = turning_clip()
    # A file that stores the other triple of every frame (middle angle past 90 degrees), made
    # continuous along time: not what matrix_to_euler would give.
    motion = clip.motion.copy()
    motion[:, ROOT_ROTATION] = make_continuous(twin_triples(motion[:, ROOT_ROTATION]), "ZYX")
    clip = clip.with_motion(motion)
    assert np.abs(motion[:, 4]).min() > np.pi / 2
    rebuilt = heading.apply_heading(*heading.remove_heading(clip), reference=motion[:, ROOT_ROTATION])
    assert np.abs(rebuilt.motion - clip.motion).max() < 1e-9


def test_turning_a_clip_about_the_vertical_keeps_its_rest_and_adds_the_turn():
    clip = turning_clip()
    turned = heading.apply_heading(clip, np.full(clip.frame_count, np.pi / 2))
    rest_clip, headings = heading.remove_heading(clip)
    turned_rest, turned_headings = heading.remove_heading(turned)
    change = geodesic_angle(root_rotations(rest_clip), root_rotations(turned_rest))
    assert change.max() < 1e-9
    assert np.abs(turned_headings - headings - np.pi / 2).max() < 1e-9


def test_a_root_without_rotation_channels_has_zero_headings_and_is_unchanged():
    clip = turning_clip(root_channels=("Xposition", "Yposition", "Zposition"))
    rest_clip, headings = heading.remove_heading(clip)
    assert rest_clip is clip and np.array_equal(headings, np.zeros(clip.frame_count))
    assert heading.apply_heading(clip, headings) is clip


def test_a_root_without_rotation_channels_cannot_take_a_turn():
    clip = turning_clip(root_channels=("Xposition", "Yposition", "Zposition"))
    with pytest.raises(PcaBlendError, match="Hips"):
        heading.apply_heading(clip, np.full(clip.frame_count, 0.5))


def test_apply_heading_needs_one_heading_per_frame():
    clip = turning_clip()
    with pytest.raises(PcaBlendError, match="one per frame"):
        heading.apply_heading(clip, np.zeros(clip.frame_count - 1))


# --- real clips -------------------------------------------------------------------------


@pytest.mark.mocap
@pytest.mark.parametrize("path", real_clip_params())
def test_heading_round_trip_on_real_clips(path, mocap):
    clip = read_bvh(path)
    columns, order, rotations = real_root_rotations(clip)
    rest_clip, headings = heading.remove_heading(clip)
    rebuilt = heading.apply_heading(rest_clip, headings)
    assert np.abs(euler_to_matrix(rebuilt.motion[:, columns], order) - rotations).max() < 1e-12


@pytest.mark.mocap
@pytest.mark.parametrize("path", real_clip_params())
def test_turning_a_real_clip_keeps_its_rest_and_adds_the_turn(path, mocap):
    clip = read_bvh(path)
    columns, order, _ = real_root_rotations(clip)
    turned = heading.apply_heading(clip, np.full(clip.frame_count, np.pi / 2))
    rest_clip, headings = heading.remove_heading(clip)
    turned_rest, turned_headings = heading.remove_heading(turned)
    change = geodesic_angle(
        euler_to_matrix(rest_clip.motion[:, columns], order),
        euler_to_matrix(turned_rest.motion[:, columns], order),
    )
    assert change.max() < 1e-9
    turn = turned_headings - headings
    assert np.abs(turn - turn[0]).max() < 1e-9
    assert abs(np.angle(np.exp(1j * (turn[0] - np.pi / 2)))) < 1e-9


@pytest.mark.mocap
def test_131_01_heading_follows_the_line_through_the_hips(mocap):
    clip = read_bvh(mocap / "131_01.bvh")
    _, headings = heading.remove_heading(clip)
    positions = joint_positions(clip)
    names = clip.skeleton.joint_names
    left = positions[:, names.index("LeftHip")] - positions[:, names.index("RightHip")]
    # Facing +Z, the left hip lies towards +X (Y up): the hip line's heading is atan2(-z, x).
    hip_headings = np.unwrap(np.arctan2(-left[:, 2], left[:, 0]))
    assert np.degrees(np.abs(headings - hip_headings)).max() < 5.0
    swing = np.degrees(np.ptp(headings))
    assert abs(swing - np.degrees(np.ptp(hip_headings))) < 2.0


@pytest.mark.mocap
def test_131_01_turns_further_than_its_yrotation_channel_can_show(mocap):
    clip = read_bvh(mocap / "131_01.bvh")
    _, headings = heading.remove_heading(clip)
    # The ZYX root's Yrotation is the middle angle, held within +-90 degrees by the principal
    # solution; the hips turn past that, and Z and X swing by nearly 180 degrees to make up.
    yrotation = clip.motion[:, clip.skeleton.channel_labels().index("Hips.Yrotation")]
    assert np.degrees(np.abs(yrotation).max()) < 90.0 < np.degrees(headings.max())


@pytest.mark.mocap
@pytest.mark.parametrize("path", real_clip_params())
def test_the_rest_of_a_real_walking_root_is_far_from_gimbal_lock(path, mocap):
    clip = read_bvh(path)
    columns, _, _ = real_root_rotations(clip)
    rest_clip, _ = heading.remove_heading(clip)
    assert np.degrees(np.abs(rest_clip.motion[:, columns[1]])).max() < 45.0
