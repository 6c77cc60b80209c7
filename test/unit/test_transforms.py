"""apf_explorer.transforms: the quaternion helpers agree with each other."""
import math

import numpy as np
import pytest

from apf_explorer import transforms as T


def _axis_angle(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    s = math.sin(angle / 2)
    return (axis[0] * s, axis[1] * s, axis[2] * s, math.cos(angle / 2))


@pytest.mark.parametrize("axis,angle", [((0, 0, 1), 0.7), ((1, 0, 0), -2.0), ((1, 2, 3), 3.0),
                                        ((0, 1, 0), math.pi)])
def test_matrix_round_trip_and_rotate(axis, angle):
    q = _axis_angle(axis, angle)
    m = T.quat_to_matrix(q)
    assert np.allclose(m @ m.T, np.eye(3), atol=1e-12)
    back = T.quaternion_from_matrix(m)
    assert np.allclose(back, q, atol=1e-9) or np.allclose(back, [-c for c in q], atol=1e-9)
    v = (0.3, -1.2, 0.5)
    assert np.allclose(T.rotate(q, v), m @ v, atol=1e-12)


def test_multiply_composes_rotations_and_compose_poses():
    a, b = _axis_angle((0, 0, 1), 0.5), _axis_angle((0, 1, 0), -0.4)
    ab = T.quaternion_multiply(a, b)
    assert np.allclose(T.quat_to_matrix(ab), T.quat_to_matrix(a) @ T.quat_to_matrix(b), atol=1e-12)
    # a point 1 m ahead in B, B at (1, 2, 0) turned 90 degrees about z in A
    p, q = T.compose((1.0, 2.0, 0.0), _axis_angle((0, 0, 1), math.pi / 2), (1.0, 0.0, 0.0),
                     (0.0, 0.0, 0.0, 1.0))
    assert np.allclose(p, (1.0, 3.0, 0.0), atol=1e-12)
    assert np.allclose(q, _axis_angle((0, 0, 1), math.pi / 2), atol=1e-12)


@pytest.mark.parametrize("yaw", [0.0, 0.3, -2.5, math.pi - 1e-6, 1.0])
def test_quaternion_yaw_inverts_a_rotation_about_z(yaw):
    q = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    assert T.quaternion_yaw(q) == pytest.approx(yaw, abs=1e-9)
    # a roll does not change the yaw of z-y-x Euler angles
    roll = T.quaternion_multiply(q, (math.sin(0.2), 0.0, 0.0, math.cos(0.2)))
    assert T.quaternion_yaw(roll) == pytest.approx(yaw, abs=1e-9)
