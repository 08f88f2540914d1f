"""The strict BVH reader and writer: what it reads, what it refuses, and that it writes back
what it read."""

import math
from pathlib import Path

import numpy as np
import pytest

from conftest import mocap_files, sample_files
from pca_blend.core.io.bvh import format_bvh, parse_bvh, read_bvh, write_bvh
from pca_blend.core.motion.clip import Clip, Joint, Skeleton
from pca_blend.core.errors import PcaBlendError

# A root with positions, a joint with an unusual order, a joint whose name has ':' and '.'
# and position channels of its own plus an End Site, and a leaf with neither children nor
# End Site. 6 + 3 + 6 + 1 = 16 channels.
SMALL = """\
HIERARCHY
ROOT Hips
{
	OFFSET 0 0 0
	CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
	JOINT Spine
	{
		OFFSET 0 5.5 -0.25
		CHANNELS 3 Yrotation Xrotation Zrotation
		JOINT mixamorig:Neck.001
		{
			OFFSET 0 4 0
			CHANNELS 6 Xposition Yposition Zposition Xrotation Zrotation Yrotation
			End Site
			{
				OFFSET 0 2 0
			}
		}
	}
	JOINT Tail
	{
		OFFSET 0 -1 -3
		CHANNELS 1 Zrotation
	}
}
MOTION
Frames: 2
Frame Time: 0.04
1 2 3 90 -45 180 10 20 30 0 4 0 5 6 7 0
-1 -2 -3 0 0 0 0 0 0 0 4 0 0 0 0 -90
"""
SMALL_DEGREES = np.array(
    [
        [1, 2, 3, 90, -45, 180, 10, 20, 30, 0, 4, 0, 5, 6, 7, 0],
        [-1, -2, -3, 0, 0, 0, 0, 0, 0, 0, 4, 0, 0, 0, 0, -90],
    ],
    dtype=float,
)
SMALL_ROTATION_COLUMNS = [3, 4, 5, 6, 7, 8, 12, 13, 14, 15]


def _files_or_skip(files: list[Path], reason: str) -> list:
    if not files:
        return [pytest.param(None, marks=pytest.mark.skip(reason=reason))]
    return [pytest.param(path, id=path.name) for path in files]


def _assert_same_layout(a: Skeleton, b: Skeleton) -> None:
    assert b.joint_names == a.joint_names
    for joint_a, joint_b in zip(a.joints, b.joints):
        assert joint_b.parent == joint_a.parent
        assert joint_b.channels == joint_a.channels
        assert joint_b.rotation_order == joint_a.rotation_order
        np.testing.assert_array_equal(joint_b.offset, joint_a.offset)
        assert (joint_b.end_site is None) == (joint_a.end_site is None)
        if joint_a.end_site is not None:
            np.testing.assert_array_equal(joint_b.end_site, joint_a.end_site)


def _assert_round_trip(clip: Clip) -> None:
    again = parse_bvh(format_bvh(clip))
    _assert_same_layout(clip.skeleton, again.skeleton)
    assert again.frame_time == clip.frame_time
    assert again.motion.shape == clip.motion.shape
    # atol=0: a zero must come back exactly zero.
    np.testing.assert_allclose(again.motion, clip.motion, rtol=1e-6, atol=0)


# --- what the reader builds ----------------------------------------------------------------


def test_joints_in_file_order_with_parents():
    skeleton = parse_bvh(SMALL).skeleton
    assert skeleton.joint_names == ["Hips", "Spine", "mixamorig:Neck.001", "Tail"]
    assert [joint.parent for joint in skeleton.joints] == [-1, 0, 1, 0]


def test_offsets_as_written():
    skeleton = parse_bvh(SMALL).skeleton
    offsets = np.array([joint.offset for joint in skeleton.joints])
    np.testing.assert_array_equal(offsets, [[0, 0, 0], [0, 5.5, -0.25], [0, 4, 0], [0, -1, -3]])


def test_end_site_stored_on_its_joint_only():
    skeleton = parse_bvh(SMALL).skeleton
    np.testing.assert_array_equal(skeleton.joints[2].end_site, [0, 2, 0])
    assert [joint.end_site is None for joint in skeleton.joints] == [True, True, False, True]


def test_leaf_without_end_site_is_allowed():
    tail = parse_bvh(SMALL).skeleton.joints[3]
    assert tail.name == "Tail" and tail.end_site is None and tail.channels == ("Zrotation",)


def test_channels_and_rotation_order_per_joint():
    skeleton = parse_bvh(SMALL).skeleton
    assert skeleton.joints[0].channels == (
        "Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"
    )
    assert [joint.rotation_order for joint in skeleton.joints] == ["ZXY", "YXZ", "XZY", "Z"]
    assert [joint.has_position for joint in skeleton.joints] == [True, False, True, False]
    assert skeleton.channel_count == 16


def test_channel_names_in_any_case_are_stored_canonical():
    text = SMALL.replace(
        "CHANNELS 3 Yrotation Xrotation Zrotation", "CHANNELS 3 YROTATION xrotation zRotation"
    )
    assert parse_bvh(text).skeleton.joints[1].channels == ("Yrotation", "Xrotation", "Zrotation")


def test_keywords_are_case_insensitive():
    text = (
        SMALL.replace("HIERARCHY", "hierarchy")
        .replace("ROOT", "Root")
        .replace("OFFSET", "offset")
        .replace("CHANNELS", "Channels")
        .replace("End Site", "END SITE")
        .replace("MOTION", "motion")
        .replace("Frames:", "FRAMES:")
        .replace("Frame Time:", "frame time:")
    )
    clip = parse_bvh(text)
    _assert_same_layout(parse_bvh(SMALL).skeleton, clip.skeleton)
    np.testing.assert_array_equal(clip.motion, parse_bvh(SMALL).motion)


def test_rotations_become_radians_and_positions_stay_as_read():
    clip = parse_bvh(SMALL)
    expected = SMALL_DEGREES.copy()
    expected[:, SMALL_ROTATION_COLUMNS] = np.deg2rad(expected[:, SMALL_ROTATION_COLUMNS])
    assert clip.motion.dtype == np.float64
    np.testing.assert_allclose(clip.motion, expected, rtol=1e-12, atol=0)
    assert clip.motion[0, 3] == pytest.approx(math.pi / 2, rel=1e-12)
    # The neck's position channels are stored as read, not added to its OFFSET.
    np.testing.assert_array_equal(clip.motion[:, 9:12], [[0, 4, 0], [0, 4, 0]])


def test_frame_count_and_frame_time():
    clip = parse_bvh(SMALL)
    assert clip.frame_count == 2
    assert clip.frame_time == 0.04


def test_crlf_tabs_spaces_and_scientific_notation():
    text = (
        SMALL.replace("\n", "\r\n")
        .replace("OFFSET 0 5.5 -0.25", "OFFSET \t 0e0\t\t5.5E+0   -2.5e-1")
        .replace("1 2 3 90", "1.0e0\t2  3 \t 9.0E1")
    )
    clip = parse_bvh(text)
    np.testing.assert_array_equal(clip.skeleton.joints[1].offset, [0, 5.5, -0.25])
    np.testing.assert_allclose(clip.motion, parse_bvh(SMALL).motion, rtol=1e-15, atol=0)


def test_mixed_line_ends_are_read():
    lines = SMALL.split("\n")
    ends = ("\r\n", "\r", "\n")
    text = "".join(line + ends[i % 3] for i, line in enumerate(lines))
    clip = parse_bvh(text)
    np.testing.assert_array_equal(clip.motion, parse_bvh(SMALL).motion)


def test_frame_time_label_split_over_tokens():
    text = SMALL.replace("Frames: 2", "Frames :  2").replace("Frame Time: 0.04", "Frame\tTime :\t4e-2")
    clip = parse_bvh(text)
    assert clip.frame_count == 2 and clip.frame_time == 0.04


def test_blank_lines_in_motion_are_skipped():
    text = SMALL.replace("\n-1 -2", "\n\n   \n-1 -2") + "\n\n"
    np.testing.assert_array_equal(parse_bvh(text).motion, parse_bvh(SMALL).motion)


def test_empty_motion_is_allowed():
    text = SMALL.split("Frames:")[0] + "Frames: 0\nFrame Time: 0.04\n"
    clip = parse_bvh(text)
    assert clip.motion.shape == (0, 16)
    assert clip.frame_count == 0


def test_read_bvh_names_the_clip_after_the_file(tmp_path):
    path = tmp_path / "walk_fast.bvh"
    path.write_bytes(SMALL.replace("\n", "\r\n").encode())
    clip = read_bvh(path)
    assert clip.name == "walk_fast"
    assert clip.source == str(path)
    np.testing.assert_array_equal(clip.motion, parse_bvh(SMALL).motion)


def test_reads_10000_frames_of_100_channels_value_for_value():
    rng = np.random.default_rng(7)
    header = SMALL.split("MOTION")[0].replace("CHANNELS 1 Zrotation", "CHANNELS 1 Zrotation\n" + "\n".join(
        f"JOINT Extra{i}\n{{\nOFFSET 0 1 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n}}" for i in range(28)
    ))
    degrees = np.round(rng.uniform(-180, 180, size=(10_000, 16 + 28 * 3)), 6)
    text = header + "MOTION\nFrames: 10000\nFrame Time: 0.0083333\n" + "\n".join(
        " ".join(f"{value:.6f}" for value in row) for row in degrees
    )
    clip = parse_bvh(text)
    assert clip.motion.shape == (10_000, 100)
    rotations = clip.skeleton.rotation_columns()
    assert rotations.size == 10 + 28 * 3
    expected = degrees.copy()
    expected[:, rotations] = np.radians(degrees[:, rotations])
    np.testing.assert_allclose(clip.motion, expected, rtol=1e-15, atol=1e-13)


# --- writing ---------------------------------------------------------------------------------


def test_format_uses_tabs_lf_and_the_motion_header():
    text = format_bvh(parse_bvh(SMALL))
    assert "\r" not in text and text.endswith("\n")
    assert "\n\tJOINT Spine\n\t{\n\t\tOFFSET " in text
    assert "\n\t\t\tEnd Site\n\t\t\t{\n\t\t\t\tOFFSET " in text
    assert "\nMOTION\nFrames: 2\nFrame Time: 0.04\n" in text


def test_format_writes_rotations_in_degrees():
    last_line = format_bvh(parse_bvh(SMALL)).rstrip("\n").split("\n")[-1]
    written = [float(value) for value in last_line.split()]
    np.testing.assert_allclose(written, SMALL_DEGREES[1], rtol=1e-12, atol=0)


def test_round_trip_of_small_file_is_exact():
    clip = parse_bvh(SMALL)
    again = parse_bvh(format_bvh(clip))
    _assert_same_layout(clip.skeleton, again.skeleton)
    np.testing.assert_array_equal(again.motion, clip.motion)


def test_round_trip_of_computed_values():
    clip = parse_bvh(SMALL)
    rng = np.random.default_rng(3)
    # Full-precision values over many magnitudes, as a blend produces them.
    scales = 10.0 ** rng.integers(-8, 4, size=(50, 16))
    computed = clip.with_motion(rng.normal(scale=2.0, size=(50, 16)) * scales)
    _assert_round_trip(computed)


@pytest.mark.parametrize("path", _files_or_skip(sample_files(), "no files in sample_bvh/ yet"))
def test_round_trip_of_sample_files(path):
    _assert_round_trip(read_bvh(path))


@pytest.mark.mocap
@pytest.mark.parametrize("path", _files_or_skip(mocap_files(), "PCA_BLEND_MOCAP_DIR is not set"))
def test_round_trip_of_real_clips(path, mocap):
    _assert_round_trip(read_bvh(path))


def test_write_bvh_then_read_bvh(tmp_path):
    clip = parse_bvh(SMALL)
    path = tmp_path / "out.bvh"
    write_bvh(clip, path)
    again = read_bvh(path)
    _assert_same_layout(clip.skeleton, again.skeleton)
    np.testing.assert_array_equal(again.motion, clip.motion)


def test_write_refuses_an_existing_file_and_leaves_it_untouched(tmp_path):
    path = tmp_path / "out.bvh"
    path.write_text("precious")
    with pytest.raises(PcaBlendError, match="force") as caught:
        write_bvh(parse_bvh(SMALL), path)
    assert str(caught.value).startswith(f"'{path}'")  # the writer quotes the names it gives
    assert path.read_text() == "precious"
    assert sorted(tmp_path.iterdir()) == [path]


def test_write_with_force_replaces_an_existing_file(tmp_path):
    path = tmp_path / "out.bvh"
    path.write_text("old")
    write_bvh(parse_bvh(SMALL), path, force=True)
    assert read_bvh(path).frame_count == 2


def test_write_refuses_non_finite_motion_naming_the_channel(tmp_path):
    clip = parse_bvh(SMALL)
    motion = clip.motion.copy()
    motion[1, 7] = np.nan
    with pytest.raises(PcaBlendError, match=r"frame 1 \(counting from 0\), Spine\.Xrotation"):
        write_bvh(clip.with_motion(motion), tmp_path / "out.bvh")
    assert list(tmp_path.iterdir()) == []


def test_format_refuses_joints_out_of_depth_first_order():
    joints = parse_bvh(SMALL).skeleton.joints
    # Tail (child of the root) moved between Spine and Spine's child.
    shuffled = (joints[0], joints[1], Joint("Tail", 0, joints[3].offset, joints[3].channels),
                Joint(joints[2].name, 1, joints[2].offset, joints[2].channels, joints[2].end_site))
    clip = Clip("bad", Skeleton(shuffled), 0.04, np.zeros((1, 16)))
    with pytest.raises(PcaBlendError, match="depth-first"):
        format_bvh(clip)


# --- the real clips --------------------------------------------------------------------------


@pytest.mark.mocap
def test_6_channel_joints_keep_positions_as_read(mocap):
    clip = read_bvh(mocap / "142_05_EDIT_LOOP.bvh")
    skeleton = clip.skeleton
    assert all(len(joint.channels) == 6 for joint in skeleton.joints)
    # On non-root joints of these files the position channels repeat the OFFSET.
    for index, joint in enumerate(skeleton.joints[1:], start=1):
        positions = clip.motion[:, skeleton.channel_columns(index)[:3]]
        offsets = np.broadcast_to(joint.offset, positions.shape)
        np.testing.assert_allclose(positions, offsets, rtol=1e-9, atol=0)


@pytest.mark.mocap
def test_mixed_rotation_orders_in_one_file(mocap):
    skeleton = read_bvh(mocap / "131_01.bvh").skeleton
    order = {joint.name: joint.rotation_order for joint in skeleton.joints}
    assert order["LeftShoulder"] == "ZXY" and order["RightElbow"] == "ZXY"
    assert order["LeftHip"] == "ZYX" and order["Hips"] == "ZYX"
    assert skeleton.joints[0].channels[:3] == ("Xposition", "Yposition", "Zposition")


# --- what the reader refuses -----------------------------------------------------------------


def _mutated(marker: str, delta: int, new_line: str) -> tuple[str, int]:
    """SMALL with the line ``delta`` lines after the one reading ``marker`` replaced, and the
    replaced line's number."""
    lines = SMALL.split("\n")
    index = [line.strip() for line in lines].index(marker) + delta
    lines[index] = new_line
    return "\n".join(lines), index + 1


FRAME_0 = "1 2 3 90 -45 180 10 20 30 0 4 0 5 6 7 0"
FRAME_1 = "-1 -2 -3 0 0 0 0 0 0 0 4 0 0 0 0 -90"

# (id, marker line, which line from it to replace, the replacement, what the message says,
#  the blamed line counted from the replaced one)
ERROR_CASES = [
    ("misspelt keyword", "OFFSET 0 5.5 -0.25", 0, "OFSET 0 5.5 -0.25", "expected 'OFFSET', found 'OFSET'", 0),
    ("unknown channel", "CHANNELS 3 Yrotation Xrotation Zrotation", 0, "CHANNELS 3 Yrotation Xrot Zrotation",
     "joint 'Spine': unknown channel name 'Xrot'", 0),
    ("duplicate channel", "CHANNELS 3 Yrotation Xrotation Zrotation", 0,
     "CHANNELS 3 Yrotation Xrotation Yrotation", "joint 'Spine': channel 'Yrotation' listed twice", 0),
    ("too few channel names", "CHANNELS 1 Zrotation", 0, "CHANNELS 2 Zrotation",
     "unknown channel name '}'", 1),
    ("channel count not a number", "CHANNELS 1 Zrotation", 0, "CHANNELS one Zrotation",
     "joint 'Tail': expected a channel count, found 'one'", 0),
    ("duplicate joint name", "JOINT Tail", 0, "JOINT Spine",
     "duplicate joint name 'Spine' (first declared on line 6)", 0),
    ("joint without a name", "JOINT Tail", 0, "JOINT", "expected a joint name, found '{'", 1),
    ("no ROOT", "ROOT Hips", 0, "Hips", "expected 'ROOT', found 'Hips'", 0),
    ("second ROOT", "MOTION", 0, "ROOT Other", "a second ROOT", 0),
    ("missing opening brace", "JOINT Tail", 1, "", "expected '{', found 'OFFSET'", 1),
    ("missing closing brace of the root", "MOTION", -1, "",
     "expected 'JOINT', 'End Site' or '}' in joint 'Hips', found 'MOTION'", 1),
    ("missing closing brace of a leaf", "CHANNELS 1 Zrotation", 1, "",
     "expected 'JOINT', 'End Site' or '}' in joint 'Hips', found 'MOTION'", 2),
    ("extra closing brace", "MOTION", 0, "}\nMOTION", "expected 'MOTION' after the hierarchy, found '}'", 0),
    ("second End Site", "CHANNELS 1 Zrotation", 0,
     "CHANNELS 1 Zrotation End Site { OFFSET 0 0 0 } End Site { OFFSET 0 0 0 }",
     "joint 'Tail' has a second End Site", 0),
    ("OFFSET not a number", "OFFSET 0 4 0", 0, "OFFSET 0 nan 0",
     "expected a number for the OFFSET of joint 'mixamorig:Neck.001', found 'nan'", 0),
    ("missing Frames label", "Frames: 2", 0, "2", "expected 'Frames:', found '2'", 0),
    ("negative frame time", "Frame Time: 0.04", 0, "Frame Time: -0.04", "frame time must be a positive", 0),
    ("zero frame time", "Frame Time: 0.04", 0, "Frame Time: 0", "frame time must be a positive", 0),
    ("frame count not an integer", "Frames: 2", 0, "Frames: 2.5", "non-negative integer, found '2.5'", 0),
    ("negative frame count", "Frames: 2", 0, "Frames: -1", "non-negative integer, found '-1'", 0),
    ("truncated motion", "Frames: 2", 0, "Frames: 3", "truncated: expected 3 frames, found 2", 3),
    ("extra frame line", "Frames: 2", 0, "Frames: 1", "more frame lines than 'Frames: 1' declares", 3),
    ("too few values", FRAME_0, 0, FRAME_0.rsplit(" ", 1)[0], "frame line has 15 values, expected 16", 0),
    ("too many values", FRAME_1, 0, FRAME_1 + " 5", "frame line has 17 values, expected 16", 0),
    ("NaN value", FRAME_1, 0, FRAME_1.replace("-3 0 0 0", "-3 0 nan 0"),
     "Hips.Xrotation: expected a finite number, found 'nan'", 0),
    ("inf value", FRAME_0, 0, FRAME_0.replace("10 20", "10 -inf"),
     "Spine.Xrotation: expected a finite number, found '-inf'", 0),
    ("overflowing value", FRAME_0, 0, FRAME_0.replace("5 6 7", "5 1e999 7"),
     "mixamorig:Neck.001.Zrotation: expected a finite number, found '1e999'", 0),
    ("junk token", FRAME_0, 0, FRAME_0.replace("20 30", "20 1.2.3"),
     "Spine.Zrotation: expected a finite number, found '1.2.3'", 0),
    ("letters in a value", FRAME_1, 0, FRAME_1.replace("-90", "x90"),
     "Tail.Zrotation: expected a finite number, found 'x90'", 0),
    ("underscore in a value", FRAME_1, 0, FRAME_1.replace("-90", "-9_0"),
     "Tail.Zrotation: expected a finite number, found '-9_0'", 0),
]


@pytest.mark.parametrize(
    "marker, delta, new_line, message, blamed",
    [case[1:] for case in ERROR_CASES],
    ids=[case[0] for case in ERROR_CASES],
)
def test_malformed_file_is_refused_naming_file_and_line(tmp_path, marker, delta, new_line, message, blamed):
    text, line_number = _mutated(marker, delta, new_line)
    path = tmp_path / "walk.bvh"
    path.write_text(text)
    with pytest.raises(PcaBlendError) as caught:
        read_bvh(path)
    assert str(caught.value).startswith(f"{path}:{line_number + blamed}: ")
    assert message in str(caught.value)


def test_empty_file_is_refused(tmp_path):
    path = tmp_path / "empty.bvh"
    path.write_text("")
    with pytest.raises(PcaBlendError, match=r"expected 'HIERARCHY', found end of file") as caught:
        read_bvh(path)
    assert str(caught.value).startswith(f"{path}:1: ")


def test_missing_file_is_refused_naming_it(tmp_path):
    path = tmp_path / "missing.bvh"
    with pytest.raises(PcaBlendError, match="no such file") as caught:
        read_bvh(path)
    assert str(caught.value).startswith(str(path))


def test_folder_is_refused_naming_it(tmp_path):
    with pytest.raises(PcaBlendError, match="folder") as caught:
        read_bvh(tmp_path)
    assert str(caught.value).startswith(str(tmp_path))


def test_parse_errors_start_with_the_source():
    with pytest.raises(PcaBlendError) as caught:
        parse_bvh(SMALL.replace("OFFSET 0 5.5", "OFSET 0 5.5"), source="walk.bvh")
    assert str(caught.value) == "walk.bvh:8: expected 'OFFSET', found 'OFSET'"


@pytest.mark.parametrize("path", [pytest.param(p, id=p.name) for p in sample_files() + mocap_files()])
def test_numpys_reader_and_the_word_by_word_path_read_the_same_values(path):
    """Frame lines of only digits, signs, points, e, spaces and tabs go through numpy's reader;
    a form feed between the values (whitespace to Python, not to that check) sends every block
    word by word instead: the values must be the same to the bit."""
    text = path.read_text(encoding="utf-8")
    header, frames = text.split("Frame Time:", 1)
    frame_time_line, frame_lines = frames.split("\n", 1)
    slow_text = header + "Frame Time:" + frame_time_line + "\n" + frame_lines.replace(" ", " \f")
    fast, slow = parse_bvh(text), parse_bvh(slow_text)
    assert fast.motion.shape == slow.motion.shape == (fast.frame_count, fast.skeleton.channel_count)
    np.testing.assert_array_equal(fast.motion, slow.motion)
