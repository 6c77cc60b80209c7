"""The package's one geometry module: angles, planar (SE(2)) poses, quaternions.

Free of ROS; every module that needs one of these imports it from here (issue 16,
item 5), so there is one convention for each:

* angles [rad] are wrapped to **[-pi, pi)** by :func:`wrap_angle` (+pi maps to -pi),
  scalars and numpy arrays alike;
* planar poses are (x [m], y [m], theta [rad]); :func:`se2_compose` and
  :func:`se2_inverse` are the group product and inverse, theta wrapped as above;
* quaternions are (x, y, z, w), as in geometry_msgs and tf2; :func:`quaternion_yaw` is
  tf2's ``getYaw`` (the z angle of the z-y-x Euler angles), exact for a quaternion that
  is not normalised too.

``apf_explorer.transforms`` re-exports the quaternion helpers under their old names.
"""
import math

import numpy as np

TWO_PI = 2.0 * math.pi


# -- angles ----------------------------------------------------------------------------
def wrap_angle(angle):
    """``angle`` [rad] (a float or a numpy array) wrapped to [-pi, pi)."""
    return (angle + math.pi) % TWO_PI - math.pi


def mean_angle(a, b):
    """Mean of two angles on the circle (the midpoint of the shorter arc from a to b)."""
    return wrap_angle(a + 0.5 * wrap_angle(b - a))


# -- planar poses ----------------------------------------------------------------------
def se2_compose(a, b):
    """SE(2) product a * b of poses (x, y, theta): b given in the frame of a, in a's
    parent frame."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], wrap_angle(a[2] + b[2]))


def se2_inverse(a):
    """SE(2) inverse of the pose a (x, y, theta): se2_compose(a, se2_inverse(a)) = 0."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], wrap_angle(-a[2]))


# -- quaternions -----------------------------------------------------------------------


def quat_to_matrix(q):
    """3x3 rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def quaternion_yaw(q):
    """Yaw [rad] in [-pi, pi] of a quaternion (x, y, z, w): the rotation about z of its
    z-y-x Euler angles, as tf2's ``getYaw``. The quaternion need not be normalised:
    w^2 + x^2 - y^2 - z^2 equals 1 - 2 (y^2 + z^2) for a unit quaternion and scales with
    the numerator otherwise. Roll and pitch are ignored."""
    x, y, z, w = q
    return math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)


def quaternion_from_matrix(rotation):
    """(x, y, z, w) unit quaternion of a 3x3 rotation matrix, w >= 0."""
    m = np.asarray(rotation, dtype=float)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4)
    elif m[0, 0] >= m[1, 1] and m[0, 0] >= m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = (s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s)
    elif m[1, 1] >= m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = ((m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = ((m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s)
    q = np.array(q)
    q /= np.linalg.norm(q)
    if q[3] < 0.0:
        q = -q
    return tuple(float(v) for v in q)


def quaternion_multiply(a, b):
    """Hamilton product a * b of quaternions (x, y, z, w)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def rotate(q, v):
    """Vector ``v`` rotated by the unit quaternion ``q`` (x, y, z, w)."""
    x, y, z, _ = quaternion_multiply(quaternion_multiply(q, (v[0], v[1], v[2], 0.0)),
                                     (-q[0], -q[1], -q[2], q[3]))
    return (x, y, z)


def compose(translation, rotation, position, orientation):
    """A pose given in frame B expressed in frame A, where (translation, rotation) is the
    pose of B in A (what tf2 returns for lookup_transform(A, B)): returns (position,
    orientation) in A."""
    p = rotate(rotation, position)
    return ((translation[0] + p[0], translation[1] + p[1], translation[2] + p[2]),
            quaternion_multiply(rotation, orientation))
