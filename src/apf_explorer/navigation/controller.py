"""Input-output linearization tracking controller, technical report section 6.2.2.

Rospy-free. The point B at a distance b ahead of the wheel-axle centre C along the
robot's sagittal axis is driven along the planner's setpoints::

    y1 = x + b cos(theta),       y2 = y + b sin(theta)             (36), (37)
    y1g = sp_x + b cos(theta),   y2g = sp_y + b sin(theta)         (38), (39)
    u1 = sp_vx + k1 (y1g - y1),  u2 = sp_vy + k2 (y2g - y2)        (40), (41)
    v = cos(theta) u1 + sin(theta) u2                              (42)
    w = -sin(theta) / b u1 + cos(theta) / b u2                     (43)

then mapped to wheel speeds with eqs. (44), (45)
(:func:`apf_explorer.kinematics.unicycle_to_wheels`). The tracking error of eq. (46)
is the position error on B, y_g - y (which (38)-(39) make equal to sp_q - q on C).

Rotation mode (the report's ``rotate()``): v = 0 and w fixed (0.5 rad/s), no angle
setpoint; the mission decides when the turn is complete.

Two output stages the report did not have, both optional:

* ``max_wheel_speed`` [rad/s]: if either wheel exceeds it, both are scaled by the same
  factor, so the path's curvature is kept and only the speed drops (0 = no limit);
* ``max_wheel_accel`` [rad/s^2]: a rate limiter on each wheel command, the "velocity
  filter" the report proposes as future work against the discontinuities of its
  Fig. 21 (0 = off, as in the report).
"""
import math
from dataclasses import dataclass

from apf_explorer.kinematics import unicycle_to_wheels, wheels_to_unicycle
from apf_explorer.robotgeometry import NOMINAL


@dataclass
class ControlOutput:
    v: float                 # heading velocity after limiting [m/s]
    w: float                 # steering velocity after limiting [rad/s]
    w_left: float            # wheel commands [rad/s]
    w_right: float
    tracking_error: float    # |y_g - y| on B, eq. (46) [m] (0 in rotation mode)


class IoLinController:
    """I/O linearization on the point B, with the report's b = 0.1 m, k1 = k2 = 0.1."""

    def __init__(self, b=0.1, k1=0.1, k2=0.1, wheel_radius=NOMINAL.radius,
                 wheel_separation=NOMINAL.separation,
                 max_wheel_speed=0.0, max_wheel_accel=0.0):
        if b <= 0.0:
            raise ValueError("b must be > 0 (the point B must lie ahead of C)")
        self.b = b
        self.k1 = k1
        self.k2 = k2
        self.wheel_radius = wheel_radius
        self.wheel_separation = wheel_separation
        self.max_wheel_speed = max_wheel_speed
        self.max_wheel_accel = max_wheel_accel
        self._last = (0.0, 0.0)          # last wheel commands, for the rate limiter

    def reset(self, w_left=0.0, w_right=0.0):
        """Forget the rate limiter's memory (e.g. after an emergency stop)."""
        self._last = (w_left, w_right)

    def unicycle(self, x, y, yaw, sp_q, sp_v):
        """(v, w, tracking error) from the pose and the setpoints, eqs. (36)-(43), (46)."""
        b, c, s = self.b, math.cos(yaw), math.sin(yaw)
        y1, y2 = x + b * c, y + b * s                          # (36), (37)
        y1g, y2g = sp_q[0] + b * c, sp_q[1] + b * s            # (38), (39)
        e1, e2 = y1g - y1, y2g - y2                            # (46)
        u1 = sp_v[0] + self.k1 * e1                            # (40)
        u2 = sp_v[1] + self.k2 * e2                            # (41)
        v = c * u1 + s * u2                                    # (42)
        w = (-s * u1 + c * u2) / b                             # (43)
        return v, w, math.hypot(e1, e2)

    def track(self, x, y, yaw, sp_q, sp_v, dt):
        """Wheel commands tracking the setpoints; ``dt`` [s] since the previous command."""
        v, w, err = self.unicycle(x, y, yaw, sp_q, sp_v)
        return self._output(v, w, err, dt)

    def rotate(self, w, dt):
        """Rotation mode: v = 0 and the given w [rad/s]."""
        return self._output(0.0, w, 0.0, dt)

    def stop(self):
        """Both wheels to zero at once (safety stop: the rate limiter is bypassed)."""
        self._last = (0.0, 0.0)
        return ControlOutput(0.0, 0.0, 0.0, 0.0, 0.0)

    def _output(self, v, w, err, dt):
        wl, wr = unicycle_to_wheels(v, w, self.wheel_radius, self.wheel_separation)  # (44), (45)
        wl, wr = self.limit(wl, wr, dt)
        v, w = wheels_to_unicycle(wl, wr, self.wheel_radius, self.wheel_separation)  # (1), (2)
        return ControlOutput(v, w, wl, wr, err)

    def limit(self, wl, wr, dt):
        """Speed limit (common scaling) then rate limit, on wheel speeds [rad/s]."""
        top = max(abs(wl), abs(wr))
        if self.max_wheel_speed > 0.0 and top > self.max_wheel_speed:
            scale = self.max_wheel_speed / top
            wl, wr = wl * scale, wr * scale
        if self.max_wheel_accel > 0.0 and dt > 0.0:
            step = self.max_wheel_accel * dt
            lwl, lwr = self._last
            wl = min(max(wl, lwl - step), lwl + step)
            wr = min(max(wr, lwr - step), lwr + step)
        self._last = (wl, wr)
        return wl, wr
