"""Rotation log and exp, means, interpolation and twist, against identities and closed forms."""

import numpy as np
import pytest

from pca_blend.core.rotations import so3
from pca_blend.core.rotations.euler import axis_rotation


def random_vectors(count, seed, max_angle=np.pi):
    rng = np.random.default_rng(seed)
    axes = rng.normal(size=(count, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    return axes * rng.uniform(0.0, max_angle, size=(count, 1))


def test_exp_gives_rotations():
    rotations = so3.exp(random_vectors(500, seed=1))
    assert np.abs(np.swapaxes(rotations, -1, -2) @ rotations - np.eye(3)).max() < 1e-14
    assert np.allclose(np.linalg.det(rotations), 1.0, atol=1e-14)


def test_exp_of_a_turn_about_z_is_the_axis_rotation():
    angles = np.linspace(-3.0, 3.0, 13)
    vectors = np.stack([np.zeros_like(angles), np.zeros_like(angles), angles], axis=1)
    assert np.abs(so3.exp(vectors) - axis_rotation(angles, "Z")).max() < 1e-15


@pytest.mark.parametrize("max_angle", [1e-9, 1e-5, 1e-3, 1.0, np.pi - 1e-3])
def test_log_undoes_exp_below_a_half_turn(max_angle):
    vectors = random_vectors(400, seed=2, max_angle=max_angle)
    assert np.abs(so3.log(so3.exp(vectors)) - vectors).max() < 1e-12


def test_log_near_and_at_a_half_turn_gives_the_same_rotation_with_angle_pi():
    axes = random_vectors(200, seed=3, max_angle=1.0)
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    for angle in (np.pi - 1e-7, np.pi):
        rotations = so3.exp(axes * angle)
        vectors = so3.log(rotations)
        assert np.allclose(np.linalg.norm(vectors, axis=1), angle, atol=1e-9)
        assert np.abs(so3.exp(vectors) - rotations).max() < 1e-9


def test_log_of_the_identity_is_zero():
    assert np.array_equal(so3.log(np.eye(3)), np.zeros(3))


def test_the_geodesic_angle_is_the_angle_of_the_relative_rotation():
    start = so3.exp(random_vectors(100, seed=4))
    turn = random_vectors(100, seed=5, max_angle=3.0)
    angles = so3.geodesic_angle(start, start @ so3.exp(turn))
    assert np.allclose(angles, np.linalg.norm(turn, axis=1), atol=1e-10)


def test_nearest_rotation_undoes_a_small_perturbation_and_keeps_a_rotation():
    rotations = so3.exp(random_vectors(50, seed=6))
    noisy = rotations + 1e-7 * np.random.default_rng(7).normal(size=rotations.shape)
    fixed = so3.nearest_rotation(noisy)
    assert np.abs(np.swapaxes(fixed, -1, -2) @ fixed - np.eye(3)).max() < 1e-14
    assert np.abs(fixed - rotations).max() < 1e-6
    assert np.abs(so3.nearest_rotation(rotations) - rotations).max() < 1e-14
    assert np.allclose(np.linalg.det(so3.nearest_rotation(-rotations)), 1.0)


def test_the_karcher_mean_of_rotations_symmetric_about_one_is_that_one():
    centre = so3.exp(np.array([0.3, -1.2, 2.0]))
    spread = random_vectors(60, seed=8, max_angle=1.2)
    rotations = centre @ so3.exp(np.concatenate([spread, -spread]))
    assert np.abs(so3.karcher_mean(rotations) - centre).max() < 1e-12


def test_the_karcher_mean_has_zero_mean_log_and_turns_with_the_data():
    rotations = so3.exp(random_vectors(300, seed=9, max_angle=1.5))
    mean = so3.karcher_mean(rotations)
    assert np.abs(so3.log(mean.T @ rotations).mean(axis=0)).max() < 1e-12
    turn = so3.exp(np.array([1.0, 2.0, -0.5]))
    assert np.abs(so3.karcher_mean(turn @ rotations) - turn @ mean).max() < 1e-11


def test_means_reduce_the_first_axis_only():
    rotations = so3.exp(random_vectors(40 * 3, seed=10, max_angle=1.0)).reshape(40, 3, 3, 3)
    means = so3.karcher_mean(rotations)
    assert means.shape == (3, 3, 3)
    for joint in range(3):
        assert np.abs(means[joint] - so3.karcher_mean(rotations[:, joint])).max() < 1e-13
    assert so3.chordal_mean(rotations).shape == (3, 3, 3)


def test_slerp_runs_along_the_shortest_arc_at_constant_speed():
    start = so3.exp(np.array([0.2, 0.1, -0.4]))
    turn = np.array([0.0, 1.1, 0.5])
    end = start @ so3.exp(turn)
    weights = np.linspace(0.0, 1.0, 11)
    path = so3.slerp(np.broadcast_to(start, (11, 3, 3)), np.broadcast_to(end, (11, 3, 3)), weights)
    assert np.abs(path[0] - start).max() < 1e-15 and np.abs(path[-1] - end).max() < 1e-14
    assert np.allclose(so3.geodesic_angle(start, path), weights * np.linalg.norm(turn), atol=1e-12)


def test_sampling_at_whole_frames_gives_the_frames_and_a_cyclic_clip_wraps_round():
    rotations = so3.exp(random_vectors(6, seed=11, max_angle=1.0))
    assert np.abs(so3.sample_rotations(rotations, np.arange(6.0)) - rotations).max() < 1e-14
    halfway = so3.sample_rotations(rotations, np.array([5.5]), cyclic=True)[0]
    expected = so3.slerp(rotations[5], rotations[0], 0.5)
    assert np.abs(halfway - expected).max() < 1e-14
    assert np.abs(so3.sample_rotations(rotations, np.array([7.0]), cyclic=True)[0] - rotations[1]).max() < 1e-14
    assert np.abs(so3.sample_rotations(rotations, np.array([7.0]))[0] - rotations[5]).max() < 1e-14


def test_quaternions_have_w_at_least_zero_and_rebuild_the_angle():
    vectors = random_vectors(100, seed=12)
    quaternions = so3.to_quaternions(so3.exp(vectors))
    assert np.all(quaternions[:, 0] >= -1e-15)
    assert np.allclose(np.linalg.norm(quaternions, axis=1), 1.0)
    assert np.allclose(2 * np.arccos(np.clip(quaternions[:, 0], -1, 1)), np.linalg.norm(vectors, axis=1), atol=1e-7)


def test_the_twist_about_an_axis_of_a_swing_then_twist_is_the_twist():
    axis = np.array([0.0, 0.6, 0.8])
    twists = np.linspace(-3.0, 3.0, 25)
    swing = so3.exp(np.array([0.5, -0.24, 0.18]))  # about an axis across the twist axis
    assert abs(np.dot([0.5, -0.24, 0.18], axis)) < 1e-12
    rotations = swing @ so3.exp(twists[:, None] * axis)
    assert np.allclose(so3.twist_angle(rotations, axis), twists, atol=1e-12)
