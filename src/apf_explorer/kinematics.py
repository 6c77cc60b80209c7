"""Differential-drive <-> unicycle mappings (technical report eqs. 1, 2, 44, 45).

Pure functions on floats or numpy arrays; no ROS imports.
"""


def wheels_to_unicycle(w_left, w_right, wheel_radius, wheel_separation):
    """Wheel speeds [rad/s] -> (v [m/s], w [rad/s]), report eqs. (1) and (2)."""
    v = wheel_radius * (w_right + w_left) / 2.0
    w = wheel_radius * (w_right - w_left) / wheel_separation
    return v, w


def unicycle_to_wheels(v, w, wheel_radius, wheel_separation):
    """(v [m/s], w [rad/s]) -> (w_left, w_right) [rad/s], report eqs. (44) and (45)."""
    w_left = v / wheel_radius - wheel_separation * w / (2.0 * wheel_radius)
    w_right = v / wheel_radius + wheel_separation * w / (2.0 * wheel_radius)
    return w_left, w_right
