"""The navigation node's stale-input stop and one controller cycle, without ROS.

Issue 5, "Safety": odometry or lidar data older than ``stale_timeout`` (0.3 s of
simulated time) stops both wheels at once (the rate limiter of the controller is
bypassed), the node says so on ``mission/status`` and resumes when fresh data returns.
The controller tracks the setpoints of the planner's last step with the
I/O-linearization law of :mod:`apf_explorer.navigation.controller` (eqs. 36-45);
:func:`control_cycle` is one 100 Hz cycle of that thread: the stop decision, the
wheel speeds, the setpoint shown on ``navigation/setpoint`` and the scan-to-command
latency (now minus the header stamp of the scan that fed the planner step whose
setpoint the command tracks).

An input that stays away much longer than that (``give_up``, the node's
``~max_stale_time``, e.g. 30 s) is lost for good: :meth:`InputWatch.lost` gives the
reason the mission ends with ("no /odom for 30.0 s ..."), as the mission is not stepped
while the wheels are held (its own time limit would never come).

The age of an input is measured from the older of its receipt time and its header
stamp, both in simulated time: a message that arrives late (a stamp far behind) is as
stale as one that does not arrive, and a stamp in the future counts from its receipt.
An input without a header (the ArUco node's id list) counts from its receipt. An input
never received counts from the moment the watch started. Each input may have its own
stop limit (issue 15: the 10 Hz id list gets a longer one than the 200 Hz /odom).
"""
import time
from dataclasses import dataclass
from typing import Optional, Tuple


class InputWatch:
    """Ages of the node's inputs and the stop state.

    ``limit`` [s]: an input older than this stops the wheels; ``names``: the inputs,
    in the order they are checked, with the label used in messages (e.g. '/odom');
    ``report_period`` [s]: while stopped, :meth:`status_detail` refreshes the age it
    shows this often (so that the latched status does not change every cycle);
    ``give_up`` [s] (> every limit, or None: never): an input older than this is lost,
    see :meth:`lost`; ``limits``: {name: limit [s]} for the inputs whose stop limit is
    not ``limit``; ``wall_limits``: {name: [s wall]} for the inputs that no lockstep
    holds the simulator for (the ArUco id list): such an input is stale, and lost, only
    when it is also older than that in wall time (``wall_clock``), since a node that
    merely lags a simulator running several times faster than real time falls behind
    by seconds of simulated time in a fraction of a second, while a dead one falls
    behind in both.
    """

    def __init__(self, limit, names=('/odom', '/scan'), report_period=2.0, give_up=None,
                 limits=None, wall_limits=None, wall_clock=time.monotonic):
        self.limit = float(limit)
        self.names = tuple(names)
        self.limits = {n: float((limits or {}).get(n, limit)) for n in self.names}
        self.wall_limits = {n: float(v) for n, v in (wall_limits or {}).items()}
        self._wall_clock = wall_clock
        self._wall_last = {n: None for n in self.names}   # [s wall] last receipt
        self.give_up = None if give_up is None else float(give_up)
        if self.give_up is not None and self.give_up <= max(self.limits.values()):
            raise ValueError("give_up=%r must exceed every limit %r" % (give_up, self.limits))
        self.report_period = float(report_period)
        self._last = {n: None for n in self.names}   # name -> time it counts from [s]
        self._stamp = {n: None for n in self.names}  # name -> newest stamp (or receipt)
        self.start = None
        self._wall_start = None
        self.active = False          # the wheels are held at zero
        self.stale_input = None      # name of the input that stopped them
        self.since = None            # [s] when the stop began
        self.stops = 0               # how many stops so far
        self._shown = None           # (input, age) shown in the status

    def seen(self, name, receipt, stamp=None):
        """A message of input ``name`` was received at ``receipt`` [s] with header
        stamp ``stamp`` [s] (None: no header)."""
        t = receipt if stamp is None else min(receipt, stamp)
        prev = self._last[name]
        self._last[name] = t if prev is None else max(prev, t)
        newest = receipt if stamp is None else stamp
        prev = self._stamp[name]
        self._stamp[name] = newest if prev is None else max(prev, newest)
        if name in self.wall_limits:
            self._wall_last[name] = self._wall_clock()

    def received(self, name):
        """Whether a message of ``name`` has been received."""
        return self._last[name] is not None

    def _wall_stale(self, name):
        """True unless ``name`` has a wall limit and came within it (see the class)."""
        limit = self.wall_limits.get(name)
        if limit is None:
            return True
        if self._wall_last[name] is None:      # never received: since the watch started
            return self._wall_clock() - self._wall_start > limit
        return self._wall_clock() - self._wall_last[name] > limit

    def age(self, name, now):
        """Age [s] of input ``name`` at ``now``; since the start if never received."""
        last = self._last[name]
        if last is None:
            return now - (self.start if self.start is not None else now)
        return now - last

    def stamp_age(self, name, now):
        """``now`` less the newest stamp of ``name`` [s] as sent (a stamp ahead of this
        node's clock is not clamped to its receipt, unlike :meth:`age`); None if never
        received. What :class:`CatchUp` asks: has the message of this time arrived?"""
        stamp = self._stamp[name]
        return None if stamp is None else now - stamp

    def stale(self, now):
        """(name, age) of the first input older than the limit, or None (no side effect
        but fixing the start time)."""
        if self.start is None:
            self.start, self._wall_start = now, self._wall_clock()
        for name in self.names:
            age = self.age(name, now)
            if age > self.limits[name] and self._wall_stale(name):
                return name, age
        return None

    def lost(self, now):
        """The reason to end the mission at ``now`` [s] when an input has been older than
        ``give_up`` (e.g. 'no /odom for 30.0 s (simulated) ...'), else None (no side
        effect but fixing the start time)."""
        if self.give_up is None:
            return None
        if self.start is None:
            self.start, self._wall_start = now, self._wall_clock()
        for name in self.names:
            age = self.age(name, now)
            if age > self.give_up and self._wall_stale(name):
                what = "yet" if self._last[name] is None else "for %.1f s" % age
                return ("no %s %s (simulated; limit %.1f s): input lost, robot stopped"
                        % (name, what, self.give_up))
        return None

    def check(self, now):
        """Update the stop state at ``now``; returns 'stop', 'resume' or None."""
        found = self.stale(now)
        if found is not None and not self.active:
            self.active, self.since = True, now
            self.stale_input = found[0]
            self.stops += 1
            self._shown = (found[0], found[1], now)
            return 'stop'
        if found is None and self.active:
            self.active, self.stale_input, self._shown = False, None, None
            return 'resume'
        if found is not None and (found[0] != self.stale_input
                                  or now - self._shown[2] >= self.report_period):
            self.stale_input = found[0]
            self._shown = (found[0], found[1], now)
        return None

    def status_detail(self):
        """What the status line says while stopped, e.g. 'no /scan for 0.3 s ...'."""
        if not self.active:
            return None
        name, age, _ = self._shown
        if self._last[name] is None:
            return "no %s yet (%.1f s, simulated): wheels stopped until it comes" % (name, age)
        return ("no %s for %.1f s (simulated; limit %.1f s): wheels stopped until it returns"
                % (name, age, self.limits[name]))


class CatchUp:
    """The controller's wait for inputs whose messages are on their way (issue 15).

    The simulator's lockstep holds simulated time for the controller's setpoint and the
    odometry's /odom, which proves that those were *published*, not that this node's
    receiving threads have read /odom and /scan: on a loaded machine a receiving thread
    can fall behind the node's /clock by more than ``stale_timeout`` (0.3 s simulated is
    0.1 s of wall time at a real-time factor of 3) while its messages wait in the
    socket, and the stale-input stop then fired on a healthy run. So before a cycle the
    controller waits, in wall time and before it publishes the setpoint that lets the
    simulator go on, for each input older than ``hold_age`` [s simulated] (below its
    stop limit), until it arrives, its age reaches the stop limit (simulated time goes on
    when no lockstep holds it) or ``wall_limit`` [s wall] has passed. An input given up
    on is not waited for again until it is received again: a dead sensor costs one
    ``wall_limit``, and its stop still comes ``stale_timeout`` of simulated time after
    its last message. ``names``: the inputs waited for (those the lockstep covers by
    way of the controller: /odom, /scan), a subset of ``watch``'s; ``hold_age``: one
    age for all or {name: age}. With a tight age for /odom (1 ms: the odometry of the
    cycle's own time) this is also the lockstep's hold on the odometry: the simulator, held for the setpoint, cannot run
    ahead of the odometry the controller used, so /odom need not be a lockstep topic
    of its own (100 messages a simulated second fewer for both processes).

    Whether a message is late is judged on its stamp (:meth:`InputWatch.stamp_age`), not
    on the stop's receipt-clamped age: /odom of 48.00 .. 48.03 received while this
    node's clock still read 47.99 is not late when the clock jumps to 48.03, and waiting
    for a newer one would wait for what the held simulator cannot make (a 1 s give-up
    of the whole stack, seen several times a minute in bench/rtf).
    """

    def __init__(self, watch, names, hold_age, wall_limit, wall_clock=time.monotonic):
        self.watch = watch
        self.names = tuple(names)
        if not isinstance(hold_age, dict):
            hold_age = {n: hold_age for n in self.names}
        self.hold_age = {n: float(hold_age[n]) for n in self.names}
        self.wall_limit = float(wall_limit)
        self._wall_clock = wall_clock
        self._given_up = set()
        self.waits = 0               # cycles that waited
        self.waited = 0.0            # [s wall] in all
        self.gave_up = 0             # waits that ended at wall_limit
        self.given_up = {}           # input -> times a wait for it ended at wall_limit
        self.last_given_up = ()      # the inputs of the last wait that ended so

    def seen(self, name):
        """A message of ``name`` was received (call under the same lock as the wait)."""
        self._given_up.discard(name)

    def lagging(self, now):
        """The inputs to wait for at ``now`` [s simulated]."""
        watch = self.watch
        return [n for n in self.names if n not in self._given_up
                and watch.received(n)
                and self.hold_age[n] < watch.stamp_age(n, now)
                and watch.age(n, now) <= watch.limits[n]]

    def wait(self, cond, clock, is_shutdown, poll=0.005):
        """Wait while an input lags (see the class); ``cond``: a threading.Condition held
        by the caller and notified on every input message; ``clock``: simulated time.
        Returns the wall time waited [s]."""
        start = None
        while not is_shutdown():
            lag = self.lagging(clock())
            if not lag:
                break
            wall = self._wall_clock()
            if start is None:
                start = wall
                self.waits += 1
            elif wall - start >= self.wall_limit:
                self._given_up.update(lag)
                self.gave_up += 1
                for name in lag:
                    self.given_up[name] = self.given_up.get(name, 0) + 1
                self.last_given_up = tuple(lag)
                break
            cond.wait(poll)
        if start is None:
            return 0.0
        spent = self._wall_clock() - start
        self.waited += spent
        return spent


@dataclass
class CycleOutput:
    """What one controller cycle publishes."""
    w_left: float                     # [rad/s] wheel commands
    w_right: float
    sp_q: Tuple[float, float]         # setpoint shown (the robot itself when not tracking)
    sp_v: Tuple[float, float]
    tracking_error: float             # [m] norm of eq. 46 on B (0 when not tracking)
    latency: Optional[float]          # [s] now - stamp of the scan behind the command
                                      # (None: the command comes from no scan)
    event: Optional[str]              # 'stop' / 'resume' from the watch, or None


def control_cycle(now, dt, watch, controller, command, pose):
    """One controller cycle at ``now`` [s].

    ``command``: None (no planner step yet) or (mission Command, scan stamp [s] of the
    planner step that made it, or None); ``pose``: (x, y, yaw) from the odometry;
    ``controller``: an :class:`~apf_explorer.navigation.controller.IoLinController`.
    While an input is stale the wheels are zero at once (``controller.stop()``) and no
    latency is given: that command comes from no scan.
    """
    event = watch.check(now)
    x, y, yaw = pose
    sp_q, sp_v = (x, y), (0.0, 0.0)
    latency = None
    if watch.active or command is None:
        out = controller.stop()
    else:
        cmd, scan_stamp = command
        if cmd.mode == 'track':
            out = controller.track(x, y, yaw, cmd.sp_q, cmd.sp_v, dt)
            sp_q, sp_v = tuple(cmd.sp_q), tuple(cmd.sp_v)
        elif cmd.mode == 'rotate':
            out = controller.rotate(cmd.w, dt)
        else:
            out = controller.stop()
        if scan_stamp is not None:
            latency = now - scan_stamp
    return CycleOutput(out.w_left, out.w_right, sp_q, sp_v, out.tracking_error, latency,
                       event)
