"""Square-path driver for UMBmark runs (Borenstein & Feng 1996), rospy-free.

The robot drives an L x L square clockwise or counter-clockwise, steering on its own
odometry (as UMBmark prescribes: the odometry believes it returned to the start, the
ground truth shows where it really is). Legs are driven at constant speed with a
heading correction toward the next corner; corners are on-the-spot turns to the leg's
nominal heading. `SquarePath.command(x, y, yaw)` returns (v [m/s], w [rad/s]).
"""
import math

from apf_explorer.geometry import wrap_angle

CCW, CW = 1, -1


class SquarePath:
    """State machine over 4 legs and 3 turns (the last corner is the start: no turn).

    side [m], direction CCW (+1, left turns) or CW (-1); speed [m/s]; turn_rate [rad/s];
    heading_gain [1/s]; the start pose (x0, y0, yaw0) is taken from the first call.
    """

    def __init__(self, side=4.0, direction=CCW, speed=0.5, turn_rate=1.0,
                 heading_gain=2.0, slow_radius=0.4, angle_tolerance=0.002):
        if direction not in (CCW, CW) or side <= 0 or speed <= 0 or turn_rate <= 0:
            raise ValueError("square: side, speed, turn_rate > 0 and direction +-1")
        self.side, self.direction = float(side), direction
        self.speed, self.turn_rate = float(speed), float(turn_rate)
        self.heading_gain = float(heading_gain)
        self.slow_radius = float(slow_radius)
        self.angle_tolerance = float(angle_tolerance)
        self.start = None
        self.leg = 0
        self.turning = False
        self.done = False

    def _heading(self, leg):
        return wrap_angle(self.start[2] + self.direction * leg * math.pi / 2.0)

    def _corner(self, k):
        """Corner k (0 = start) of the square in the odom frame."""
        x, y, yaw = self.start
        for i in range(k):
            h = yaw + self.direction * i * math.pi / 2.0
            x += self.side * math.cos(h)
            y += self.side * math.sin(h)
        return x, y

    def command(self, x, y, yaw):
        if self.start is None:
            self.start = (x, y, yaw)
        if self.done:
            return 0.0, 0.0
        heading = self._heading(self.leg)
        if self.turning:
            err = wrap_angle(heading - yaw)
            if abs(err) < self.angle_tolerance:
                self.turning = False
                return 0.0, 0.0
            # proportional near the target, at least 0.05 rad/s so it always finishes
            w = max(min(3.0 * err, self.turn_rate), -self.turn_rate)
            if abs(w) < 0.05:
                w = math.copysign(0.05, err)
            return 0.0, w
        tx, ty = self._corner(self.leg + 1)
        along = (tx - x) * math.cos(heading) + (ty - y) * math.sin(heading)
        if along <= 0.0:                       # reached the corner (by odometry)
            self.leg += 1
            if self.leg == 4:
                self.done = True
            else:
                self.turning = True
            return 0.0, 0.0
        cross = -(tx - x) * math.sin(heading) + (ty - y) * math.cos(heading)
        # steer back onto the leg: heading error plus a term for the cross-track offset
        err = wrap_angle(heading - yaw) + math.atan2(cross, max(along, 1.0))
        v = self.speed * min(1.0, max(along / self.slow_radius, 0.1))
        return v, self.heading_gain * err
