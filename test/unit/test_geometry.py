"""apf_explorer.geometry: one convention for angles, SE(2) poses and quaternions; the
quaternion helpers agree with each other; apf_explorer.transforms re-exports them."""
import math

import numpy as np
import pytest

from apf_explorer import geometry as T
from apf_explorer import transforms
from apf_explorer.geometry import mean_angle, se2_compose, se2_inverse, wrap_angle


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


# -- wrap_angle: [-pi, pi), scalars and arrays alike ------------------------------------
PI = math.pi


@pytest.mark.parametrize("angle,wrapped", [
    (PI, -PI), (-PI, -PI), (3 * PI, -PI), (-3 * PI, -PI),     # the seam: always -pi
    (0.0, 0.0), (1.5 * PI, -0.5 * PI), (-1.5 * PI, 0.5 * PI), (0.3 + 6 * PI, 0.3)])
def test_wrap_angle_edges(angle, wrapped):
    assert wrap_angle(angle) == pytest.approx(wrapped, abs=1e-12)


def test_wrap_angle_range_just_below_pi_and_above_minus_pi():
    below = math.nextafter(PI, 0.0)
    assert -PI <= wrap_angle(below) < PI
    assert wrap_angle(-below) == pytest.approx(-below, abs=1e-15)
    for k in range(-200, 200):
        a = wrap_angle(0.37 * k)
        assert -PI <= a < PI
        assert math.isclose(math.cos(a), math.cos(0.37 * k), abs_tol=1e-9)
        assert math.isclose(math.sin(a), math.sin(0.37 * k), abs_tol=1e-9)


def test_wrap_angle_of_an_array_is_elementwise_and_bit_identical():
    angles = np.linspace(-20.0, 20.0, 1001)
    wrapped = wrap_angle(angles)
    assert isinstance(wrapped, np.ndarray)
    assert np.all((wrapped >= -PI) & (wrapped < PI))
    assert [wrap_angle(float(a)) for a in angles] == wrapped.tolist()


def test_mean_angle_takes_the_shorter_arc_across_the_seam():
    assert mean_angle(0.1, 0.3) == pytest.approx(0.2)
    assert abs(wrap_angle(mean_angle(3.1, -3.1) - PI)) < 1e-12
    assert mean_angle(-0.2, 0.2) == pytest.approx(0.0, abs=1e-15)


# -- SE(2) -------------------------------------------------------------------------------
def test_se2_compose_and_inverse():
    a, b = (1.0, 2.0, 0.5), (-0.3, 0.7, 2.9)
    ab = se2_compose(a, b)
    # b's origin seen from a's parent: a's origin plus b's offset turned by a's angle
    c, s = math.cos(0.5), math.sin(0.5)
    assert ab[:2] == pytest.approx((1.0 + c * -0.3 - s * 0.7, 2.0 + s * -0.3 + c * 0.7))
    assert ab[2] == pytest.approx(wrap_angle(3.4))              # wrapped past +pi
    assert se2_compose(se2_inverse(a), ab) == pytest.approx(b, abs=1e-12)
    assert se2_compose(a, se2_inverse(a)) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    assert se2_inverse((0.0, 0.0, PI))[2] == -PI


# -- quaternion yaw ------------------------------------------------------------------------
@pytest.mark.parametrize("yaw", [PI, -PI + 1e-9, PI / 2, -3.1])
def test_quaternion_yaw_of_unnormalised_quaternions(yaw):
    q = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    for scale in (1.0, 2.0, 1e-3):
        got = T.quaternion_yaw(tuple(scale * c for c in q))
        assert abs(wrap_angle(got - yaw)) < 1e-12
    # -q is the same rotation
    assert abs(wrap_angle(T.quaternion_yaw(tuple(-c for c in q)) - yaw)) < 1e-12


def test_transforms_is_a_re_export_of_geometry():
    for name in ("compose", "quat_to_matrix", "quaternion_from_matrix", "quaternion_multiply",
                 "quaternion_yaw", "rotate"):
        assert getattr(transforms, name) is getattr(T, name)


def test_yaw_and_wrap_are_written_only_in_geometry():
    """No other module of src/ or bench/ writes its own yaw-of-a-quaternion or angle wrap."""
    import os
    import re
    root = os.path.realpath(os.path.join(os.path.dirname(__file__), "..", ".."))
    patterns = [re.compile(p) for p in (
        r"atan2\(\s*2(\.0)?\s*\*",                       # yaw of a quaternion
        r"\+\s*(math|np)\.pi\)\s*%\s*\(?2(\.0)?\s*\*",   # (a + pi) % (2 pi) - pi
        r"np\.mod\(\s*np\.pi\s*-",                       # pi - mod(pi - a, 2 pi)
        r"atan2\(\s*math\.sin\(.*math\.cos\(")]          # atan2(sin a, cos a)
    offenders = []
    for top in ("src", "bench"):
        for base, _, files in os.walk(os.path.join(root, top)):
            for name in files:
                path = os.path.join(base, name)
                if path == os.path.realpath(T.__file__) or name.endswith((".pyc", ".c", ".so")):
                    continue
                try:
                    text = open(path).read()
                except (UnicodeDecodeError, IsADirectoryError):
                    continue
                offenders += ["%s: %s" % (os.path.relpath(path, root), p.pattern)
                              for p in patterns if p.search(text)]
    assert not offenders
