import numpy as np
import pytest

from sqfit.geometry.rotations import (
    axis_angle_from_matrix,
    log_haar_density,
    matrix_from_axis_angle,
    matrix_from_euler_xyz,
    matrix_from_quaternion,
    matrix_turning,
    quaternion_from_matrix,
    quaternion_multiply,
    random_rotation,
    rotation_angle_between,
)


def test_round_trips(rng):
    for _ in range(50):
        R = random_rotation(rng)
        assert np.allclose(R @ R.T, np.eye(3)) and np.isclose(np.linalg.det(R), 1)
        assert np.allclose(matrix_from_quaternion(quaternion_from_matrix(R)), R)
        assert np.allclose(matrix_from_axis_angle(axis_angle_from_matrix(R)), R, atol=1e-7)


def test_composition_and_angles(rng):
    q1, q2 = rng.normal(size=4), rng.normal(size=4)
    q1, q2 = q1 / np.linalg.norm(q1), q2 / np.linalg.norm(q2)
    assert np.allclose(matrix_from_quaternion(quaternion_multiply(q1, q2)),
                       matrix_from_quaternion(q1) @ matrix_from_quaternion(q2))
    R = matrix_from_axis_angle([0, 0.7, 0])
    assert np.isclose(rotation_angle_between(np.eye(3), R), 0.7)
    a, b, c = 0.3, -0.4, 1.1
    assert np.allclose(matrix_from_euler_xyz([a, b, c]),
                       matrix_from_axis_angle([a, 0, 0]) @ matrix_from_axis_angle([0, b, 0])
                       @ matrix_from_axis_angle([0, 0, c]))


def test_haar_density_makes_rotation_vectors_uniform_over_rotations(rng):
    """Rotation vectors uniform in the ball of radius 2 pi, weighted by the
    Haar density, are uniform rotations: their angle has the Haar density
    (1 - cos t) / pi on [0, pi], so E[cos t] = -1/2 and E[t] = pi/2 + 2/pi.
    Unweighted they are not."""
    n = 400_000
    v = rng.normal(size=(n, 3))
    v *= (2 * np.pi * rng.random(n) ** (1 / 3) / np.linalg.norm(v, axis=1))[:, None]
    w = np.exp(log_haar_density(v))
    angle = rotation_angle_between(np.eye(3), matrix_from_axis_angle(v))
    assert np.average(np.cos(angle), weights=w) == pytest.approx(-0.5, abs=0.01)
    assert np.average(angle, weights=w) == pytest.approx(np.pi / 2 + 2 / np.pi, abs=0.01)
    assert abs(np.mean(np.cos(angle)) + 0.5) > 0.1  # the flat density over vectors is not uniform
    assert np.isneginf(log_haar_density([2 * np.pi, 0.0, 0.0])) and log_haar_density(np.zeros(3)) == 0.0


def test_matrix_turning_turns_one_direction_onto_another(rng):
    """The rotation turns ``a`` onto ``b``, leaves ``a x b`` where it is, and
    handles equal and opposite directions."""
    for a, b in [rng.normal(size=(2, 3)) for _ in range(20)] + [((0, 2, 0), (0, 1, 0)), ((0, -1, 0), (0, 3, 0))]:
        R = matrix_turning(a, b)
        assert np.allclose(R @ R.T, np.eye(3)) and np.isclose(np.linalg.det(R), 1)
        assert np.allclose(R @ (np.asarray(a) / np.linalg.norm(a)), np.asarray(b) / np.linalg.norm(b))
        n = np.cross(a, b)
        if np.linalg.norm(n) > 1e-6:
            assert np.allclose(R @ n, n)
    assert np.allclose(matrix_turning((1, 0, 0), (1, 0, 0)), np.eye(3))
