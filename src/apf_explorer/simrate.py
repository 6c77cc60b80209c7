"""Periodic loops in simulated time that do not lose ticks.

`rospy.Rate` drops the ticks it is late for (after two periods it resets), so a node
starved of CPU for a moment, which happens on a loaded 2-core machine while the
simulator runs as fast as it can, publishes fewer messages than its rate. A
`SimTicker` instead returns every tick boundary that has passed (phase-locked to
t = 0: a 200 Hz loop runs at t = 0.005 k exactly), so the caller runs one cycle per
tick with that tick's stamp and catches up after a stall. Beyond ``max_catch_up``
seconds of backlog it skips to the present and counts the skipped ticks.

`synchronous_publisher` makes the rospy publisher that high-rate loops want: rospy's
queued publisher (any queue_size) hands every message to one thread per subscriber,
a thread switch and two interpreter-lock transfers per message and subscriber, which
costs more CPU than serialising and sending it.
"""
import math
import socket
import warnings

import rospy


class TimeJumpedBack(Exception):
    """Simulated time moved backwards (e.g. /gazebo/reset_simulation)."""


class SimTicker:
    """``wait()`` blocks until the next tick and returns the list of due tick stamps."""

    def __init__(self, rate, max_catch_up=0.1):
        if not rate > 0:
            raise ValueError("rate must be > 0")
        self.period = 1.0 / rate
        self.max_ticks = max(1, int(round(max_catch_up * rate)))
        self.skipped = 0
        self._next = None      # index of the next tick to run
        self._last_now = None

    def reset(self):
        self._next = None
        self._last_now = None

    def _index_at(self, t):
        return int(math.floor(t / self.period + 1e-6))

    def wait(self):
        cond = rospy.rostime.get_rostime_cond()
        while True:
            now = rospy.get_time()
            if self._last_now is not None and now < self._last_now:
                before = self._last_now
                self.reset()
                raise TimeJumpedBack("simulated time moved back from %.3f to %.3f s"
                                     % (before, now))
            self._last_now = now
            if self._next is None:
                self._next = self._index_at(now) + 1
            if now + 1e-9 >= self._next * self.period or rospy.is_shutdown():
                break
            with cond:
                cond.wait(0.2)
        if rospy.is_shutdown():
            raise rospy.ROSInterruptException("shutdown")
        last_due = self._index_at(now)
        first = self._next
        if last_due - first + 1 > self.max_ticks:
            self.skipped += last_due - self.max_ticks + 1 - first
            first = last_due - self.max_ticks + 1
        self._next = last_due + 1
        return [rospy.Time.from_sec(i * self.period) for i in range(first, last_due + 1)]


class _NoDelay(rospy.SubscribeListener):
    """Sets TCP_NODELAY on every connection of a publisher as it is made.

    A subscriber asks for TCP_NODELAY or not in its connection header, and rospy's
    publisher does what it asks; rospy's own /clock subscriber and most subscribers
    do not ask. Without it the kernel's Nagle algorithm holds a small message back
    while an earlier one is unacknowledged, and the receiver's delayed ACK lets that
    last up to tens of milliseconds: a 200 Hz stream arrives in lumps, late. For the
    lockstep (the simulator holds time until /odom and the setpoints are in) every
    such delay is wall time lost."""

    def __init__(self):
        self.publisher = None

    def peer_subscribe(self, topic_name, topic_publish, peer_publish):
        impl = getattr(self.publisher, "impl", None)
        for conn in list(getattr(impl, "connections", ()) or ()):
            sock = getattr(conn, "socket", None)
            if sock is not None:
                try:
                    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                except OSError:
                    pass                  # closed meanwhile, or not TCP


def synchronous_publisher(name, data_class, **kwargs):
    """``rospy.Publisher`` without a queue: ``publish`` serialises once and writes to
    each subscriber's socket from the calling thread (rospy's queue_size=None mode; its
    warning about the missing queue_size is silenced), with TCP_NODELAY on every
    connection (:class:`_NoDelay`). Small messages at a few hundred hertz: a
    subscriber's socket buffer holds seconds of them, so a slow reader does not block
    the publisher; a stalled one would, once its buffer is full."""
    kwargs.pop("queue_size", None)
    nodelay = _NoDelay()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SyntaxWarning)
        pub = rospy.Publisher(name, data_class, queue_size=None, subscriber_listener=nodelay,
                              **kwargs)
    nodelay.publisher = pub
    return pub
