import numpy as np

from sqfit.geometry.rotations import (
    axis_angle_from_matrix,
    matrix_from_axis_angle,
    matrix_from_euler_xyz,
    matrix_from_quaternion,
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
