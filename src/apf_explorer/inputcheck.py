"""Refusing non-finite and absurd input messages, without ROS (issue 15, item 5).

Every node checks each message it reads with one of the functions below before using
it. A check returns None for a usable message, else a one-line reason; the node then
drops the message as if it had not arrived (so its staleness watch sees missing data,
never a fresh NaN), counts it in :class:`Refusals` and logs it once per warning period
(rospy's ``logwarn_throttle``).

What counts as absurd (the limits are each node's parameters):

- a pose: a non-finite position, orientation or velocity; a zero quaternion (no
  rotation); a position farther than ``max_abs_position`` from the origin or a speed
  above ``max_speed``;
- a laser scan (REP 117): non-finite or inconsistent header fields (angle increment 0,
  range_min < 0, range_max <= range_min), no ranges, or fewer than ``min_valid_fraction``
  of them that are not NaN. +inf ("no return within range_max") and -inf ("closer than
  range_min") are measurements; NaN is "no measurement", so an all-NaN scan is missing
  data while an all-inf one (open space) is a valid scan;
- marker ids above the dictionary's largest id;
- wheel speeds that are not finite or above ``max_abs`` (rad/s);
- an IMU orientation that is not finite or whose norm is more than ``tolerance`` away
  from 1 (a unit quaternion, REP 103).
"""
import math

import numpy as np


class Refusals:
    """How many messages of each input were refused, and the warning line for one."""

    def __init__(self):
        self.counts = {}

    def refuse(self, name, reason):
        """Count a refused message of input ``name``; returns the warning line."""
        n = self.counts.get(name, 0) + 1
        self.counts[name] = n
        return "refused a %s message (%d so far), treated as missing: %s" % (name, n, reason)

    @property
    def total(self):
        return sum(self.counts.values())


def _finite(values):
    return all(map(math.isfinite, values))     # map of a builtin: no generator frames


def pose_problem(position, orientation, linear=None, max_abs_position=1000.0,
                 max_speed=10.0):
    """Why a pose (position (x, y, z) [m], quaternion (x, y, z, w), optional linear
    velocity [m/s]) cannot be used, or None."""
    if not _finite(position):
        return "non-finite position %r" % (tuple(position),)
    if not _finite(orientation):
        return "non-finite orientation %r" % (tuple(orientation),)
    if math.hypot(*orientation) < 1e-6:
        return "zero quaternion (no rotation)"
    if linear is not None and not _finite(linear):
        return "non-finite velocity %r" % (tuple(linear),)
    far = max(map(abs, position))
    if far > max_abs_position:
        return "position %r beyond %.0f m of the origin" % (tuple(position), max_abs_position)
    if linear is not None:
        speed = math.hypot(*linear)
        if speed > max_speed:
            return "speed %.3g m/s above %.3g m/s" % (speed, max_speed)
    return None


def scan_problem(ranges, angle_min, angle_increment, range_min, range_max,
                 min_valid_fraction=0.5):
    """Why a sensor_msgs/LaserScan (its fields) cannot be used, or None."""
    head = (angle_min, angle_increment, range_min, range_max)
    if not _finite(head):
        return "non-finite angle_min, angle_increment, range_min or range_max %r" % (head,)
    if angle_increment == 0.0:
        return "angle_increment 0"
    if range_min < 0.0 or range_max <= range_min:
        return "range_min %.3g, range_max %.3g: expected 0 <= range_min < range_max" % (
            range_min, range_max)
    r = np.asarray(ranges, dtype=float)
    if r.size == 0:
        return "no ranges"
    valid = int(np.count_nonzero(~np.isnan(r)))
    if valid == 0 or valid < min_valid_fraction * r.size:
        return "%d of %d ranges NaN (no measurement)" % (r.size - valid, r.size)
    return None


def ids_problem(ids, max_id):
    """Why a list of marker ids cannot be used (an id above ``max_id``), or None."""
    bad = [int(i) for i in ids if not 0 <= int(i) <= max_id]
    if bad:
        return "marker id %d outside 0..%d" % (bad[0], max_id)
    return None


def wheels_problem(left, right, max_abs):
    """Why a pair of wheel speeds [rad/s] cannot be used, or None."""
    if not (math.isfinite(left) and math.isfinite(right)):
        return "non-finite wheel speeds (%r, %r)" % (left, right)
    if max(abs(left), abs(right)) > max_abs:
        return "wheel speeds (%.3g, %.3g) rad/s beyond %.3g rad/s" % (left, right, max_abs)
    return None


def quaternion_problem(q, tolerance):
    """Why an orientation quaternion (x, y, z, w) cannot be used, or None."""
    if not _finite(q):
        return "non-finite orientation %r" % (tuple(q),)
    norm = math.sqrt(sum(v * v for v in q))
    if abs(norm - 1.0) > tolerance:
        return "orientation quaternion of norm %.3g (expected 1 within %.3g)" % (norm,
                                                                                  tolerance)
    return None
