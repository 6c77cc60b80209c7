"""The wheel-command timeout of the simulator, without ROS (issue 15, item 5).

As diff_drive_controller's ``cmd_vel_timeout`` (0.5 s): a wheel whose last finite
command is older than ``timeout`` seconds of simulated time is commanded to 0, so a
robot whose commander died, or sends only NaN or inf, stops instead of driving on with
its last command. Each wheel has its own command topic, so each has its own clock; a
non-finite command is dropped and does not count as a command.
"""
import math


class CommandTimeout:
    """``timeout`` [s, simulated] (0: never); :meth:`command` on every command message,
    :meth:`apply` from the simulation loop."""

    def __init__(self, timeout, wheels=2):
        self.timeout = float(timeout)
        self.last = [None] * wheels     # [s] time of each wheel's last finite command
        self.expired = [False] * wheels  # the wheel was stopped by the timeout

    def command(self, wheel, value, now):
        """A command ``value`` [rad/s] for ``wheel`` at ``now`` [s]: True if it is to be
        used (finite), False if it is dropped."""
        if not math.isfinite(value):
            return False
        self.last[wheel] = now
        self.expired[wheel] = False
        return True

    def next_check(self):
        """The earliest simulated time [s] at which :meth:`apply` can change anything
        (-inf: at once; inf: never, until a command comes). A command coming later only
        moves it later, so a loop may skip :meth:`apply` until then."""
        if self.timeout <= 0.0:
            return math.inf
        due = math.inf
        for wheel, last in enumerate(self.last):
            if not self.expired[wheel]:
                if last is None:
                    return -math.inf
                due = min(due, last + self.timeout)
        return due

    def apply(self, now, command):
        """Zero the entries of ``command`` (a mutable [left, right]) whose last finite
        command is older than the timeout at ``now`` [s]; returns the wheels stopped by
        this call (each once per silence), [] most of the time."""
        if self.timeout <= 0.0:
            return []
        stopped = []
        for wheel, last in enumerate(self.last):
            if self.expired[wheel]:
                continue
            # simulated time moved back (a reset): the age counts from the new time line
            if last is not None and now < last:
                self.last[wheel] = last = now
            if last is None or now - last > self.timeout:
                self.expired[wheel] = True
                if command[wheel] != 0.0:
                    command[wheel] = 0.0
                    stopped.append(wheel)
        return stopped
