"""Quality checks of a result: pops against the inputs' speed, hinge joints bent beyond their
inputs' range, and the largest single channel's share of the variance."""

import numpy as np
import pytest

from pca_blend.core.errors import PcaBlendError
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.method.checks import (
    HINGE_SHARE, find_pops, hinge_axes, hinge_excess, largest_channel_share,
)
from pca_blend.core.rotations import so3
from pca_blend.core.rotations.euler import axis_rotation, euler_to_matrix

NAMES = ["Hips", "Knee", "Shoulder"]


def spin(degrees_per_second: float, fps: int, seconds: float = 2.0, axis: str = "Z") -> np.ndarray:
    """(F, 3, 3) a steady turn about one axis."""
    time = np.arange(int(seconds * fps)) / fps
    return axis_rotation(np.radians(degrees_per_second) * time, axis)


def joints(*per_joint: np.ndarray) -> np.ndarray:
    return np.stack(per_joint, axis=1)


# Pops.

@pytest.mark.parametrize("fps", [30, 60, 120])
def test_the_pop_threshold_is_twice_the_inputs_largest_turn_at_the_frame_time_plus_5_degrees(fps):
    a = joints(spin(90.0, fps), spin(30.0, fps, axis="X"), spin(0.0, fps))
    b = joints(spin(120.0, fps), spin(60.0, fps, axis="X"), spin(0.0, fps))
    pops = find_pops(a, a, b, 1.0 / fps, NAMES)
    expected = {"Hips": 2.0 * 120.0 / fps + 5.0, "Knee": 2.0 * 60.0 / fps + 5.0, "Shoulder": 5.0}
    assert pops.thresholds_deg == pytest.approx(expected, abs=1e-9)
    assert pops.count == 0 and pops.per_joint == {}
    # The result is A itself; the still shoulder comes nearest: 0 deg against its 5.
    assert pops.worst_joint == "Shoulder" and pops.excess_deg == pytest.approx(-5.0, abs=1e-12)


def test_a_turn_just_over_the_threshold_is_a_pop_and_just_under_is_not():
    fps = 60
    a = b = joints(spin(120.0, fps), spin(0.0, fps), spin(0.0, fps))  # 2 deg a frame: threshold 9 deg
    result = a.copy()
    over, under = np.radians(9.5 - 2.0), np.radians(8.5 - 2.0)  # on top of the frame's own 2 deg
    result[40:, 0] = result[40:, 0] @ axis_rotation(over, "Z")
    result[80:, 0] = result[80:, 0] @ axis_rotation(under, "Z")
    result[100:, 2] = result[100:, 2] @ axis_rotation(np.radians(6.0), "Y")  # over the still joint's 5 deg
    pops = find_pops(result, a, b, 1.0 / fps, NAMES)
    assert pops.count == 2 and pops.per_joint == {"Hips": 1, "Shoulder": 1}
    assert (pops.worst_joint, pops.worst_frame) == ("Shoulder", 100)
    assert pops.worst_turn_deg == pytest.approx(6.0, abs=1e-9)
    assert pops.excess_deg == pytest.approx(1.0, abs=1e-9)
    assert pops.to_dict()["excess_deg"] == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("fps", [30, 60, 120])
def test_a_result_between_its_inputs_has_no_pops_at_any_frame_rate(fps):
    rng = np.random.default_rng(fps)
    time = np.arange(3 * fps) / fps
    axes = rng.normal(size=(2, 3, 3))
    a = so3.exp(np.radians(40.0) * np.sin(2.0 * np.pi * time)[:, None, None] * axes[0])
    b = so3.exp(np.radians(40.0) * np.sin(2.0 * np.pi * 1.3 * time)[:, None, None] * axes[1])
    pops = find_pops(so3.slerp(a, b, 0.5), a, b, 1.0 / fps, NAMES)
    assert pops.count == 0 and pops.excess_deg < 0.0


def test_pops_name_bad_shapes():
    a = joints(spin(10.0, 30), spin(10.0, 30), spin(10.0, 30))
    with pytest.raises(PcaBlendError, match="result"):
        find_pops(a[:, :2], a, a, 1.0 / 30, NAMES)
    with pytest.raises(PcaBlendError, match="frame time"):
        find_pops(a, a, a, 0.0, NAMES)


# Hinges.

FRAMES = 240
PHASE = np.linspace(0.0, 4.0 * np.pi, FRAMES)
KNEE_AXIS = np.array([0.96, 0.28, 0.0])  # a knee's axis, not along any of its frame's axes
REST = so3.exp(np.array([0.2, -0.4, 0.1]))


def knee(bend_deg: np.ndarray, wobble_deg: float = 0.0) -> np.ndarray:
    """(F, 3, 3) a knee bending about KNEE_AXIS from REST, optionally wobbling off the axis."""
    bend = np.radians(bend_deg)[:, None] * KNEE_AXIS
    wobble = np.radians(wobble_deg) * np.stack([np.zeros(len(bend_deg)), np.zeros(len(bend_deg)),
                                                np.sin(3.0 * PHASE[: len(bend_deg)])], axis=1)
    return REST @ so3.exp(bend) @ so3.exp(wobble)


def ball(scale_deg: float = 30.0) -> np.ndarray:
    """(F, 3, 3) a ball joint circling about two axes alike."""
    return REST @ so3.exp(np.radians(scale_deg) * np.stack([np.cos(PHASE), np.sin(PHASE), 0.0 * PHASE], axis=1))


BEND_A = 30.0 - 30.0 * np.cos(PHASE)  # 0..60 deg
BEND_B = 30.0 - 30.0 * np.cos(1.5 * PHASE)


def knee_pair(wobble_deg: float = 0.0):
    bend_a, bend_b = BEND_A, BEND_B
    a = joints(ball(), knee(bend_a, wobble_deg), ball(20.0))
    b = joints(ball(25.0), knee(bend_b, wobble_deg), ball(10.0))
    return a, b


def test_a_knee_bent_20_degrees_backwards_exceeds_its_inputs_range_by_20():
    a, b = knee_pair()
    result = a.copy()
    result[:, 1] = knee(np.linspace(60.0, -20.0, FRAMES))
    hinges = hinge_excess(result, a, b, NAMES)
    assert hinges.joints == ["Knee"]
    (bend,) = hinges.bends
    assert abs(abs(bend.hinge.axis @ KNEE_AXIS) - 1.0) < 1e-9
    assert bend.hinge.share == pytest.approx(1.0, abs=1e-12)
    low, high = bend.hinge.range_deg
    both = np.concatenate([BEND_A, BEND_B])
    assert high - low == pytest.approx(both.max() - both.min(), abs=1e-9)  # 0 to (nearly) 60
    assert hinges.excess_deg == {"Knee": pytest.approx(20.0, abs=1e-9)}
    assert bend.worst_frame == FRAMES - 1 and hinges.worst is bend


def test_a_wobbling_knee_is_still_a_hinge_and_its_excess_nearly_the_same():
    a, b = knee_pair(wobble_deg=4.0)
    result = a.copy()
    result[:, 1] = knee(np.linspace(60.0, -20.0, FRAMES), wobble_deg=4.0)
    hinges = hinge_excess(result, a, b, NAMES)
    assert hinges.joints == ["Knee"]
    assert HINGE_SHARE < hinges.bends[0].hinge.share < 1.0
    assert hinges.excess_deg["Knee"] == pytest.approx(20.0, abs=0.5)


def test_a_result_inside_the_range_has_no_excess_and_the_inputs_themselves_none():
    a, b = knee_pair(wobble_deg=4.0)
    inside = a.copy()
    inside[:, 1] = knee(np.linspace(1.0, 59.0, FRAMES), wobble_deg=4.0)
    for result in (inside, a, b):
        bend = hinge_excess(result, a, b, NAMES).bends[0]
        assert bend.excess_deg == 0.0 and bend.worst_frame is None


def test_a_ball_joint_and_a_joint_that_barely_bends_are_no_hinges():
    a, b = knee_pair()
    axes = {axis.joint: axis for axis in hinge_axes(a, b, NAMES)}
    assert axes["Hips"].share < 0.6 and not axes["Hips"].is_hinge
    small = joints(ball(), knee(np.linspace(0.0, 15.0, FRAMES)), ball())
    (axis,) = [h for h in hinge_axes(small, small, NAMES) if h.joint == "Knee"]
    assert axis.share == pytest.approx(1.0) and not axis.is_hinge


def test_the_figures_do_not_depend_on_the_joints_frame():
    # A bone roll: every rotation of the joint conjugated by one fixed rotation.
    a, b = knee_pair(wobble_deg=4.0)
    result = a.copy()
    result[:, 1] = knee(np.linspace(65.0, -20.0, FRAMES), wobble_deg=4.0)
    roll = so3.exp(np.array([0.7, -1.1, 0.4]))
    rolled = [roll @ x @ roll.T for x in (result, a, b)]
    before, after = hinge_excess(result, a, b, NAMES), hinge_excess(*rolled, NAMES)
    assert before.joints == after.joints == ["Knee"]
    (x,), (y,) = before.bends, after.bends
    assert y.hinge.share == pytest.approx(x.hinge.share, abs=1e-9)
    assert y.hinge.range_deg == pytest.approx(x.hinge.range_deg, abs=1e-9)
    assert y.result_range_deg == pytest.approx(x.result_range_deg, abs=1e-9)
    assert y.excess_deg == pytest.approx(x.excess_deg, abs=1e-9) and x.excess_deg > 10.0
    assert np.abs(y.hinge.axis - roll @ x.hinge.axis).max() < 1e-9


def test_real_knees_and_elbows_are_hinges_in_every_pair(mocap):
    pairs = {("131_01", "131_02"): ["LeftKnee", "RightKnee", "LeftElbow", "RightElbow"],
             ("142_05_EDIT_LOOP", "142_08_EDIT_LOOP"): ["ltibia", "rtibia", "lradius", "rradius"],
             ("137_33_EDIT_LOOP", "137_38_EDIT_LOOP"): ["ltibia", "rtibia", "lradius", "rradius"]}
    for files, expected in pairs.items():
        clips = [read_bvh(mocap / f"{name}.bvh") for name in files]
        triples = [t for t in clips[0].skeleton.rotation_triples() if len(t[1]) == 3]
        a, b = (np.stack([euler_to_matrix(c.rotations[:, cols], order) for _, order, cols in triples], axis=1)
                for c in clips)
        names = [name for name, _, _ in triples]
        hinges = hinge_excess(a, a, b, names)
        assert set(expected) <= set(hinges.joints)
        assert max(hinges.excess_deg.values()) == 0.0  # an input lies inside its own range


# Largest single channel.

def test_the_largest_channel_share_is_its_variance_over_the_trace():
    rng = np.random.default_rng(3)
    rows = rng.normal(size=(5000, 3)) * np.array([1.0, 2.0, 3.0]) + np.array([10.0, -4.0, 100.0])
    label, share = largest_channel_share(rows, ["a", "b", "c"])
    variance = rows.var(axis=0)
    assert label == "c" and share == pytest.approx(variance[2] / variance.sum(), abs=1e-15)
    assert share == pytest.approx(9.0 / 14.0, abs=0.02)


def test_the_largest_channel_share_of_two_clips_rows_is_that_of_them_joined_bit_for_bit():
    rng = np.random.default_rng(4)
    for width in (1, 2, 60):
        a = rng.normal(size=(9000, width)) * rng.uniform(0.1, 3.0, width) + 5.0
        b = rng.normal(size=(7001, width)) - 1.0
        labels = [f"c{k}" for k in range(width)]
        assert largest_channel_share((a, b), labels) == largest_channel_share(np.concatenate([a, b]), labels)


def test_one_varying_channel_holds_all_and_none_varying_gives_none():
    rows = np.column_stack([np.full(10, 3.0), np.arange(10.0), np.zeros(10)])
    assert largest_channel_share(rows, ["x", "y", "z"]) == ("y", 1.0)
    assert largest_channel_share(np.ones((10, 3)), ["x", "y", "z"]) == (None, 0.0)
    with pytest.raises(PcaBlendError, match="2 channel labels"):
        largest_channel_share(rows, ["x", "y"])
