"""rospy helpers for tests, the demo and benchmarks: record topics in simulated time,
wait for simulated durations with a wall-clock limit.

Waits never use rospy.sleep (which raises when simulated time jumps back); they poll
rospy.get_time() against a wall-clock deadline, so a stalled simulator fails the caller
with a clear message instead of hanging.
"""
import threading
import time

import rospy


class TopicLog:
    """Keeps (receipt sim time [s], message) for every message on ``topic``."""

    def __init__(self, topic, msg_type, keep=True, queue_size=200):
        self.topic = topic
        self.keep = keep
        self.items = []
        self.count = 0
        self.last = None
        self._lock = threading.Lock()
        self.sub = rospy.Subscriber(topic, msg_type, self._cb, queue_size=queue_size)

    def _cb(self, msg):
        t = rospy.get_time()
        with self._lock:
            self.count += 1
            self.last = msg
            if self.keep:
                self.items.append((t, msg))

    def clear(self):
        with self._lock:
            self.items = []
            self.count = 0
            self.last = None

    def stamps(self):
        """Header stamps [s] of the kept messages that have a header."""
        with self._lock:
            return [m.header.stamp.to_sec() for _, m in self.items]

    def times(self):
        with self._lock:
            return [t for t, _ in self.items]

    def messages(self):
        with self._lock:
            return [m for _, m in self.items]

    def unregister(self):
        self.sub.unregister()


def wait_until(predicate, wall_timeout, what):
    """Poll ``predicate()`` until true; raise TimeoutError naming ``what`` after the limit."""
    deadline = time.monotonic() + wall_timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.01)
    raise TimeoutError("timed out after %.0f s (wall) waiting for %s" % (wall_timeout, what))


def wait_sim(duration, wall_timeout=None):
    """Wait ``duration`` seconds of simulated time (wall limit: 20 s + 10 x duration)."""
    start = rospy.get_time()
    wait_until(lambda: rospy.get_time() >= start + duration,
               wall_timeout or 20.0 + 10.0 * duration,
               "%.2f s of simulated time (clock at %.3f)" % (duration, rospy.get_time()))


class PausedSpan:
    """Counts of messages with no header, exact in simulated time.

    Receipt times run behind /clock by however far this process lags a simulator that
    runs faster than real time, so they cannot time a header-less topic. Instead the
    simulator is paused on entering and on leaving (it publishes nothing while paused),
    each time until ``logs`` and this process's clock are still for ``quiet`` s of wall
    time; ``duration`` is the simulated time between the two pauses, and ``rate(log)``
    the count ``log`` received in between divided by it. Simulation runs on afterwards.
    """

    def __init__(self, logs, quiet=0.5, service_timeout=30.0):
        self.logs = list(logs)
        self.quiet = quiet
        self.service_timeout = service_timeout
        self.duration = None
        self._t0 = None

    def _call(self, name):
        from std_srvs.srv import Empty
        rospy.wait_for_service(name, timeout=self.service_timeout)
        rospy.ServiceProxy(name, Empty)()

    def _drain(self):
        last, still = None, time.monotonic()
        while time.monotonic() - still < self.quiet:
            now = (tuple(log.count for log in self.logs), rospy.get_time())
            if now != last:
                last, still = now, time.monotonic()
            time.sleep(0.02)

    def __enter__(self):
        self._call("/gazebo/pause_physics")
        self._drain()
        self._t0 = rospy.get_time()
        for log in self.logs:
            log.clear()
        self._call("/gazebo/unpause_physics")
        return self

    def __exit__(self, *exc):
        self._call("/gazebo/pause_physics")
        try:
            self._drain()
            self.duration = rospy.get_time() - self._t0
        finally:
            self._call("/gazebo/unpause_physics")
        return False

    def rate(self, log):
        """Messages per simulated second that ``log`` received inside the span."""
        return log.count / self.duration if self.duration and self.duration > 0 else None


def rate_of(stamps):
    """Mean rate [Hz] of a sequence of times [s] (None if fewer than 2)."""
    if len(stamps) < 2 or stamps[-1] <= stamps[0]:
        return None
    return (len(stamps) - 1) / (stamps[-1] - stamps[0])


class WheelCommander:
    """Publishes wheel velocity commands [rad/s] like the navigation node does."""

    def __init__(self, left_topic="/left_wheel_velocity_controller/command",
                 right_topic="/right_wheel_velocity_controller/command"):
        from std_msgs.msg import Float64
        self._msg = Float64
        self.left = rospy.Publisher(left_topic, Float64, queue_size=1)
        self.right = rospy.Publisher(right_topic, Float64, queue_size=1)

    def connected(self):
        return self.left.get_num_connections() > 0 and self.right.get_num_connections() > 0

    def send(self, left, right):
        self.left.publish(self._msg(left))
        self.right.publish(self._msg(right))

    def hold(self, left, right, duration, wall_timeout=None):
        """Command (left, right) for ``duration`` s of simulated time, re-sent every 10 ms
        of simulated time (as a 100 Hz controller would)."""
        start = rospy.get_time()
        deadline = time.monotonic() + (wall_timeout or 20.0 + 10.0 * duration)
        next_send = start
        while True:
            now = rospy.get_time()
            if now >= start + duration:
                return
            if now >= next_send:
                self.send(left, right)
                next_send = now + 0.01
            if time.monotonic() > deadline:
                raise TimeoutError("simulated time stalled at %.3f while driving" % now)
            time.sleep(0.001)
