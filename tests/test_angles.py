"""Euler angles in BVH file order and Blender modes; continuity of angle channels."""

import itertools

import numpy as np
import pytest

from pca_blend.core.rotations import euler as angles
from pca_blend.core.rotations import continuity, so3
from pca_blend.core.errors import PcaBlendError

ORDERS = ["".join(p) for p in itertools.permutations("XYZ")]


def random_rotations(count: int, seed: int) -> np.ndarray:
    """(count, 3, 3) rotations from uniformly random unit quaternions (not from Euler angles)."""
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(count, 4))
    w, x, y, z = (q / np.linalg.norm(q, axis=1, keepdims=True)).T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


def twin(triple: np.ndarray) -> np.ndarray:
    """The other Euler triple of the same rotation, wrapped into (-pi, pi]."""
    other = np.array([triple[0] + np.pi, np.pi - triple[1], triple[2] + np.pi])
    return np.angle(np.exp(1j * other))


@pytest.fixture
def mathutils(bpy_module):
    import mathutils

    return mathutils


# --- single axes and composition -------------------------------------------------------


def test_axis_rotation_turns_x_towards_y_about_z():
    rotation = angles.axis_rotation(np.pi / 2, "Z")
    assert np.allclose(rotation @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)


@pytest.mark.parametrize("order", ORDERS)
def test_euler_to_matrix_composes_axes_in_file_order(order):
    triple = np.array([0.3, -1.1, 2.4])
    expected = (
        angles.axis_rotation(triple[0], order[0])
        @ angles.axis_rotation(triple[1], order[1])
        @ angles.axis_rotation(triple[2], order[2])
    )
    assert np.allclose(angles.euler_to_matrix(triple, order), expected, atol=1e-15)


def test_euler_to_matrix_keeps_batch_shape():
    triples = np.random.default_rng(1).uniform(-np.pi, np.pi, (4, 5, 3))
    matrices = angles.euler_to_matrix(triples, "ZXY")
    assert matrices.shape == (4, 5, 3, 3)
    assert np.allclose(matrices[2, 3], angles.euler_to_matrix(triples[2, 3], "ZXY"), atol=1e-15)


@pytest.mark.parametrize("order", ["XY", "XXY", "ABC", "xyzz"])
def test_bad_rotation_order_is_an_error_naming_it(order):
    with pytest.raises(PcaBlendError, match=repr(order)):
        angles.euler_to_matrix(np.zeros(3), order)


def test_lower_case_order_is_accepted():
    triple = np.array([0.1, 0.2, 0.3])
    assert np.array_equal(angles.euler_to_matrix(triple, "zxy"), angles.euler_to_matrix(triple, "ZXY"))


# --- against Blender's mathutils -------------------------------------------------------


@pytest.mark.blender
@pytest.mark.parametrize("order", ORDERS)
def test_euler_to_matrix_matches_mathutils_with_reversed_mode(mathutils, order):
    rng = np.random.default_rng(2)
    for triple in rng.uniform(-np.pi, np.pi, (20, 3)):
        values_xyz = np.zeros(3)
        for position, axis in enumerate(order):
            values_xyz["XYZ".index(axis)] = triple[position]
        expected = np.array(mathutils.Euler(values_xyz, order[::-1]).to_matrix())
        # mathutils works in single precision
        assert np.allclose(angles.euler_to_matrix(triple, order), expected, atol=1e-6)


@pytest.mark.blender
@pytest.mark.parametrize("mode", ORDERS)
def test_euler_from_blender_matches_mathutils(mathutils, mode):
    for values in np.random.default_rng(3).uniform(-np.pi, np.pi, (20, 3)):
        expected = np.array(mathutils.Euler(values, mode).to_matrix())
        assert np.allclose(angles.euler_from_blender(values, mode), expected, atol=1e-6)


@pytest.mark.blender
@pytest.mark.parametrize("mode", ORDERS)
def test_blender_values_of_file_angles_rebuild_the_matrix_in_mathutils(mathutils, mode):
    order = angles.blender_mode_to_file_order(mode)
    for matrix in random_rotations(20, seed=5):
        values = angles.blender_values(angles.matrix_to_euler(matrix, order), mode)
        assert np.allclose(np.array(mathutils.Euler(values, mode).to_matrix()), matrix, atol=1e-6)


def test_the_blender_mode_of_a_file_order_is_its_reverse():
    assert angles.blender_mode_to_file_order("YXZ") == "ZXY"


# --- matrix to Euler -------------------------------------------------------------------


@pytest.mark.parametrize("order", ORDERS)
def test_matrix_to_euler_round_trips_random_rotations(order):
    matrices = random_rotations(500, seed=6)
    rebuilt = angles.euler_to_matrix(angles.matrix_to_euler(matrices, order), order)
    assert np.abs(rebuilt - matrices).max() < 1e-12


@pytest.mark.parametrize("order", ORDERS)
def test_matrix_to_euler_gives_the_principal_solution(order):
    triples = angles.matrix_to_euler(random_rotations(500, seed=7), order)
    assert np.all(np.abs(triples[:, 1]) <= np.pi / 2)
    assert np.all(np.abs(triples[:, [0, 2]]) <= np.pi)


@pytest.mark.parametrize("order", ORDERS)
def test_matrix_to_euler_recovers_principal_angles(order):
    rng = np.random.default_rng(8)
    triples = np.column_stack(
        [rng.uniform(-3.1, 3.1, 100), rng.uniform(-1.5, 1.5, 100), rng.uniform(-3.1, 3.1, 100)]
    )
    recovered = angles.matrix_to_euler(angles.euler_to_matrix(triples, order), order)
    assert np.abs(recovered - triples).max() < 1e-9


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("middle", [np.pi / 2, -np.pi / 2])
def test_matrix_to_euler_at_gimbal_lock_sets_last_angle_zero(order, middle):
    matrix = angles.euler_to_matrix(np.array([0.7, middle, -0.4]), order)
    triple = angles.matrix_to_euler(matrix, order)
    assert triple[2] == 0.0
    assert triple[1] == pytest.approx(middle, abs=1e-9)
    assert np.abs(angles.euler_to_matrix(triple, order) - matrix).max() < 1e-12


# --- unwrap and branches ---------------------------------------------------------------


def test_unwrap_removes_two_pi_jumps_and_keeps_first_frame():
    smooth = np.column_stack([np.linspace(2.5, 9.0, 50), np.linspace(-1.0, -8.0, 50)])
    wrapped = np.angle(np.exp(1j * smooth))
    result = angles.unwrap(wrapped)
    assert result[0] == pytest.approx(wrapped[0], abs=0)
    assert np.abs(result - (smooth - smooth[0] + wrapped[0])).max() < 1e-9


def test_align_branch_puts_179_and_minus_179_degrees_two_degrees_apart():
    reference = np.full((10, 1), np.radians(179.0))
    other = np.full((7, 1), np.radians(-179.0))
    aligned = angles.align_branch(reference, other)
    assert np.degrees(aligned[0, 0] - reference[0, 0]) == pytest.approx(2.0, abs=1e-9)


def test_align_branch_shifts_each_channel_by_whole_turns_only():
    rng = np.random.default_rng(9)
    reference = rng.uniform(-1, 1, (20, 3))
    other = rng.uniform(-1, 1, (15, 3)) + np.array([0.0, 2 * angles.TAU, -angles.TAU])
    shift = angles.align_branch(reference, other) - other
    assert np.allclose(shift, np.array([0.0, -2 * angles.TAU, angles.TAU]), atol=1e-12)


def test_align_branch_rejects_different_channel_counts():
    with pytest.raises(PcaBlendError, match="channel"):
        angles.align_branch(np.zeros((4, 3)), np.zeros((4, 2)))


def smooth_path(frames: int, joints: int) -> np.ndarray:
    """(F, J, 3) Euler triples whose first and last angles cross +-pi and middle crosses pi/2."""
    t = np.linspace(0.0, 1.0, frames)[:, None]
    phase = np.arange(joints)[None, :] * 0.3
    return np.stack(
        [
            2.0 + 4.0 * t + phase,  # crosses pi
            1.0 + 1.2 * np.sin(np.pi * t + phase),  # crosses pi/2 and back
            -2.5 - 3.0 * t * (1 + phase),  # crosses -pi
        ],
        axis=-1,
    )


@pytest.mark.parametrize("order", ORDERS)
def test_make_continuous_recovers_a_smooth_path_from_principal_angles(order):
    path = smooth_path(200, 4)
    principal = angles.matrix_to_euler(angles.euler_to_matrix(path, order), order)
    principal[0] = path[0]  # the path starts on a principal triple except for branches
    result = continuity.make_continuous(principal, order)
    assert np.abs(result - path).max() < 1e-9


@pytest.mark.parametrize("order", ORDERS)
def test_make_continuous_keeps_every_frame_s_rotation(order):
    path = smooth_path(120, 3)
    principal = angles.matrix_to_euler(angles.euler_to_matrix(path, order), order)
    result = continuity.make_continuous(principal, order)
    difference = angles.euler_to_matrix(result, order) - angles.euler_to_matrix(principal, order)
    assert np.abs(difference).max() < 1e-12
    assert np.array_equal(result[0], principal[0])


def test_make_continuous_takes_a_single_joint():
    path = smooth_path(80, 1)[:, 0]
    principal = angles.matrix_to_euler(angles.euler_to_matrix(path, "ZXY"), "ZXY")
    principal[0] = path[0]
    assert np.abs(continuity.make_continuous(principal, "ZXY") - path).max() < 1e-9


# --- distances -------------------------------------------------------------------------


@pytest.mark.parametrize("angle", [1e-7, 0.3, 2.0, np.pi - 1e-6])
def test_geodesic_angle_of_a_turn_about_one_axis_is_that_angle(angle):
    start = random_rotations(1, seed=10)[0]
    turned = start @ angles.euler_to_matrix(np.array([angle, 0.0, 0.0]), "YXZ")
    assert so3.geodesic_angle(start, turned) == pytest.approx(angle, rel=1e-9)


def test_geodesic_angle_is_symmetric_and_batched():
    a, b = random_rotations(30, seed=11), random_rotations(30, seed=12)
    forward = so3.geodesic_angle(a, b)
    assert forward.shape == (30,)
    assert np.allclose(forward, so3.geodesic_angle(b, a), atol=1e-12)
    assert np.all((forward >= 0) & (forward <= np.pi))
