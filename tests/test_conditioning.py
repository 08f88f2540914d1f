"""Euler ill-conditioning: gimbal lock and channels spanning over a turn found and said by joint."""

import numpy as np
import pytest

from pca_blend.core.errors import PcaBlendError
from pca_blend.core.rotations import so3
from pca_blend.core.rotations.conditioning import (
    GIMBAL_GAIN, euler_conditions, euler_warnings, joint_condition,
)
from pca_blend.core.rotations.continuity import make_continuous
from pca_blend.core.rotations.euler import axis_rotation, euler_to_matrix, matrix_to_euler

TIME = np.arange(240) / 120.0  # 2 s at 120 fps
SWAY = np.radians(4.0) * np.sin(2.0 * np.pi * TIME)  # a walk's few degrees of pitch and roll
ROLL = np.radians(3.0) * np.sin(2.0 * np.pi * TIME + 1.0)


def continuous(rotations: np.ndarray, order: str) -> np.ndarray:
    """Continuous Euler angles of (F, 3, 3) rotations, as the `euler` space reads them."""
    return make_continuous(matrix_to_euler(rotations, order), order)


@pytest.mark.parametrize("heading_deg", [90.0, -90.0])
def test_a_zyx_root_walking_along_x_is_near_gimbal_lock(heading_deg):
    # Y up: walking along +-X turns the root 90 deg about Y, the middle axis of ZYX.
    rotations = axis_rotation(np.radians(heading_deg), "Y") @ axis_rotation(SWAY, "X") @ axis_rotation(ROLL, "Z")
    angles = continuous(rotations, "ZYX")
    (condition,) = euler_conditions([("Hips", "ZYX", angles)])
    # ZYX has R[Z, X] = -sin(middle): the middle angle read from the matrices themselves.
    middle = np.degrees(np.arcsin(-rotations[:, 2, 0]))
    peak = middle[np.argmax(np.abs(middle))]
    assert condition.joint == "Hips"
    assert condition.middle_peak_deg == pytest.approx(peak, abs=1e-9)
    assert np.sign(condition.middle_peak_deg) == np.sign(heading_deg) and abs(peak) > 89.0
    assert condition.gain > 1000.0
    (line,) = euler_warnings([("Hips", "ZYX", angles)])
    assert line.startswith("joint 'Hips' (ZYX): middle angle Yrotation reaches ")
    assert f"{peak:.1f}\u00b0" in line and "--space tangent" in line and "Rotation space: Tangent" in line


def test_a_zxy_spine_held_at_88_degrees_is_named_with_its_middle_angle():
    middle = np.radians(88.0) + np.radians(0.4) * np.sin(2.0 * np.pi * TIME)
    angles = np.column_stack([SWAY, middle, ROLL])
    (condition,) = euler_conditions([("Spine", "ZXY", angles)])
    assert condition.middle_peak_deg == pytest.approx(88.4, abs=1e-3)
    assert condition.gain == pytest.approx(1.0 / np.cos(np.radians(88.4)), rel=1e-6)
    assert condition.spans_deg == {}
    (line,) = euler_warnings([("Spine", "ZXY", angles)])
    assert "joint 'Spine' (ZXY): middle angle Xrotation reaches 88.4\u00b0" in line
    assert "moves Zrotation and Yrotation by up to 36\u00b0" in line


def test_the_twin_triple_of_a_locked_joint_is_found_too():
    # The same spine written as its twin triples (a0 + pi, pi - a1, a2 + pi): middle 92 deg.
    angles = np.column_stack([SWAY + np.pi, np.full_like(TIME, np.radians(92.0)), ROLL + np.pi])
    (condition,) = euler_conditions([("Spine", "ZXY", angles)])
    assert condition.middle_peak_deg == pytest.approx(88.0, abs=1e-9)


def test_the_gain_is_the_outer_angles_change_per_turn():
    # The stated gain 1 / |cos(middle)| is the largest change of each outer angle per unit of
    # turn (the norm of its row of the Jacobian), measured by finite differences.
    for middle_deg in (30.0, 80.0, 88.0):
        angles = np.array([0.3, np.radians(middle_deg), -0.5])
        rotation = euler_to_matrix(angles, "ZXY")
        step = 1e-7
        jacobian = np.column_stack([
            (matrix_to_euler(rotation @ so3.exp(step * axis), "ZXY") - angles) / step for axis in np.eye(3)
        ])
        gain = 1.0 / np.cos(np.radians(middle_deg))
        assert np.linalg.norm(jacobian[[0, 2]], axis=1) == pytest.approx([gain, gain], rel=1e-5)


def test_the_margin_lies_where_a_degree_of_turn_moves_the_outer_angles_ten():
    margin_deg = np.degrees(np.arccos(1.0 / GIMBAL_GAIN))  # 84.26
    for middle_deg, flagged in ((margin_deg - 0.05, False), (margin_deg + 0.05, True), (-margin_deg - 0.05, True)):
        angles = np.column_stack([SWAY, np.full_like(TIME, np.radians(middle_deg)), ROLL])
        assert (joint_condition("Spine", "ZXY", angles) is not None) == flagged


def test_a_joint_spinning_through_two_turns_is_named_with_its_span():
    spin = 2.0 * 2.0 * np.pi * TIME / TIME[-1]  # 720 deg about its first axis, continuous
    angles = np.column_stack([spin, SWAY, ROLL])
    (line,) = euler_warnings([("Hips", "YXZ", angles)])
    assert line.startswith("joint 'Hips' (YXZ): Yrotation spans 720\u00b0 (more than a full turn)")
    assert "middle angle" not in line
    # A one-channel joint spinning past a turn too; one just under a turn is fine.
    assert euler_conditions([("Wheel", "X", spin[:, None])])[0].spans_deg == {"Xrotation": pytest.approx(720.0)}
    assert euler_conditions([("Wheel", "X", 0.49 * spin[:, None])]) == []


def test_a_well_conditioned_joint_has_no_warning():
    knee = np.column_stack([ROLL, np.radians(30.0 - 30.0 * np.cos(2.0 * np.pi * TIME)), SWAY])
    lifted_arm = np.column_stack([SWAY, np.radians(75.0) + SWAY, np.radians(170.0) + ROLL])
    assert euler_warnings([("LeftKnee", "ZXY", knee), ("LeftShoulder", "ZXY", lifted_arm)]) == []


def test_warnings_come_one_line_per_joint_in_joint_order():
    spine = np.column_stack([SWAY, np.full_like(TIME, np.radians(89.0)), ROLL])
    spin = np.column_stack([4.0 * np.pi * TIME / TIME[-1], SWAY, ROLL])
    knee = np.column_stack([ROLL, SWAY, SWAY])
    lines = euler_warnings([("Spin", "ZXY", spin), ("Knee", "ZXY", knee), ("Spine", "ZXY", spine)])
    assert [line.split("'")[1] for line in lines] == ["Spin", "Spine"]


def test_exact_gimbal_lock_says_the_gain_has_no_bound():
    angles = np.column_stack([SWAY, np.full_like(TIME, np.pi / 2.0), ROLL])
    (line,) = euler_warnings([("Hips", "ZYX", angles)])
    assert "reaches 90.0\u00b0" in line and "without bound" in line


def test_angles_that_do_not_match_the_order_are_named():
    with pytest.raises(PcaBlendError, match="joint 'Knee'"):
        joint_condition("Knee", "ZXY", np.zeros((10, 2)))
