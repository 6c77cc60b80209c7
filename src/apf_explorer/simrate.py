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

A subscriber that needs fewer messages than a topic carries may ask its publishers for
a rate: :func:`request_rates` puts ``{topic: Hz}`` in its private parameter
``~subscribe_rates`` (a JSON text; the mission supervisor does it for the ``rosbag
record`` it starts, with config/record.yaml's ``rates``). A synchronous publisher reads
that parameter of each subscriber as it connects, and sends that connection one
message per tick of the rate (:class:`Thinning`); every other subscriber gets every
message. rospy's subscribers read every message of a connection (a callback costs
tens of microseconds, its delivery as much again in the kernel), so a 200 Hz stream
that a node samples at 40 Hz is cheaper thinned at its source.
"""
import math
import socket
import struct
import warnings

import rospy

SUBSCRIBE_RATES = "subscribe_rates"   # a subscriber's private parameter: JSON {topic: Hz}
_STAMP = struct.Struct("<II")     # secs, nsecs of a Header, after the length and the seq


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

    def due(self, now):
        """The stamps (rospy.Time) of the ticks due at simulated time ``now`` [s] and not
        yet returned, oldest first, at most ``max_catch_up`` seconds of them (the rest
        counted in ``skipped``); [] before the next tick. Raises :class:`TimeJumpedBack`
        when ``now`` is earlier than the last call's (and starts again)."""
        if self._last_now is not None and now < self._last_now:
            before = self._last_now
            self.reset()
            raise TimeJumpedBack("simulated time moved back from %.3f to %.3f s"
                                 % (before, now))
        self._last_now = now
        if self._next is None:
            self._next = self._index_at(now) + 1
        if now + 1e-9 < self._next * self.period:
            return []
        last_due = self._index_at(now)
        first = self._next
        if last_due - first + 1 > self.max_ticks:
            self.skipped += last_due - self.max_ticks + 1 - first
            first = last_due - self.max_ticks + 1
        self._next = last_due + 1
        return [rospy.Time.from_sec(i * self.period) for i in range(first, last_due + 1)]

    def wait(self):
        """Block until the next tick; returns :meth:`due`'s stamps."""
        cond = rospy.rostime.get_rostime_cond()
        while True:
            stamps = self.due(rospy.get_time())
            if stamps:
                break
            if rospy.is_shutdown():
                raise rospy.ROSInterruptException("shutdown")
            with cond:
                cond.wait(0.2)
        if rospy.is_shutdown():
            raise rospy.ROSInterruptException("shutdown")
        return stamps


def _now_ns():
    """rospy's current time in integer nanoseconds, without building a Time object."""
    t = rospy.rostime.get_rostime()
    return t.secs * 1000000000 + t.nsecs


class SimRate:
    """``rospy.Rate`` with the same behaviour (the next wake-up one period after the
    last, a reset after two periods late, ROSTimeMovedBackwardsException and
    ROSInterruptException as rospy.sleep raises them), in integer nanoseconds: rospy's
    Rate builds and compares genpy Time and Duration objects at every wake-up of the
    time condition (every /clock message), a sixth of the navigation node's CPU in a
    profile of a mission. A SimTicker runs missed ticks; this, like rospy.Rate, skips
    them, for loops whose every cycle works on the latest inputs."""

    def __init__(self, hz):
        if not hz > 0:
            raise ValueError("rate must be > 0")
        self.period = int(1e9 / hz)
        self.last = _now_ns()

    @property
    def tick(self):
        """[s] simulated time of the cycle the last :meth:`sleep` woke for (before any,
        the time the rate was made): a whole number of periods after the first, also when
        the clock had moved on by the time the loop ran (the simulator runs ahead within
        its lockstep slack); only a reset after two periods late starts a new grid, at the
        time of that call. A loop that stamps its cycles with it sends one stamp a tick:
        stamped with the clock as it reads, a cycle that ran late and the one after it
        shared a stamp and the tick between had none."""
        return self.last * 1e-9

    def sleep(self):
        cond = rospy.rostime.get_rostime_cond()
        curr = now = _now_ns()
        if self.last > curr:
            self.last = curr
        remaining = self.last + self.period - curr
        if rospy.rostime.is_wallclock():          # no simulated time: rospy's own sleep
            rospy.sleep(remaining * 1e-9)
            self.last += self.period
            if curr - self.last > 2 * self.period:
                self.last = curr
            return
        while now == 0 and not rospy.is_shutdown():   # time not started (as rospy.sleep)
            with cond:
                cond.wait(0.3)
            now = _now_ns()
        start = now
        target = start + remaining
        while start <= now < target and not rospy.is_shutdown():
            with cond:
                cond.wait(0.5)
            now = _now_ns()
        if now < start:
            raise rospy.exceptions.ROSTimeMovedBackwardsException((start - now) * 1e-9)
        if rospy.is_shutdown():
            raise rospy.exceptions.ROSInterruptException("ROS shutdown request")
        self.last += self.period
        if curr - self.last > 2 * self.period:     # late by two periods: start again
            self.last = curr


class Thinning:
    """Which messages of a stream go to a subscriber that asked for ``rate`` [Hz]: the
    first message of each tick of that rate in simulated time (phase-locked to t = 0,
    as SimTicker), so a 200 Hz stream thinned to 50 Hz keeps t = 0, 0.02, ...
    Time going backwards (a simulation reset) starts the count again. rospy-free."""

    def __init__(self, rate):
        if not rate > 0:
            raise ValueError("rate must be > 0")
        self.period = 1.0 / rate
        self._last = None          # tick index of the last message let through

    def due(self, t):
        """Whether the message of simulated time ``t`` [s] goes through."""
        index = int(math.floor(t / self.period + 1e-6))
        if self._last is not None and index == self._last:
            return False
        self._last = index         # a later tick, or an earlier one after a reset
        return True

    def would_take(self, t):
        """What :meth:`due` would answer for ``t``, without counting the message."""
        return self._last is None or int(math.floor(t / self.period + 1e-6)) != self._last


class _ThinnedConnection:
    """A publisher's connection to a subscriber that asked for a lower rate: forwards
    one message per tick of a :class:`Thinning`, on the message's header stamp (read
    from its bytes) when it has one, else on the node's simulated time. Everything else
    is the connection's own (rospy's QueuedConnection wraps connections the same way)."""

    def __init__(self, connection, rate, has_header, clock=None):
        self._connection = connection
        self._thinning = Thinning(rate)
        self._has_header = has_header
        self._clock = clock or rospy.get_time
        self.forwarded = self.dropped = 0

    def write_data(self, data):
        if self._has_header:       # uint32 length, uint32 seq, then the stamp
            secs, nsecs = _STAMP.unpack_from(data, 8)
            t = secs + 1e-9 * nsecs
        else:
            t = self._clock()
        if not self._thinning.due(t):
            self.dropped += 1
            return True
        self.forwarded += 1
        return self._connection.write_data(data)

    def takes(self, stamp):
        """Whether a message would be forwarded now: one stamped ``stamp`` [s] (its
        header's), or, for a message without a header (``stamp`` None), one at this
        connection's clock, as :meth:`write_data` reads them."""
        return self._thinning.would_take(self._clock() if stamp is None else stamp)

    def __getattr__(self, name):
        return getattr(self._connection, name)

    def __eq__(self, other):
        if isinstance(other, _ThinnedConnection):
            other = other._connection
        return self._connection is other

    def __hash__(self):
        return id(self._connection)


def requested_rate(topic, rates):
    """The rate [Hz] a subscriber asked for ``topic`` in its {topic: Hz} table (names
    with or without the leading '/'), or None: every message."""
    if not isinstance(rates, dict):
        return None
    for name in (topic, topic.lstrip("/"), "/" + topic.lstrip("/")):
        rate = rates.get(name)
        if isinstance(rate, (int, float)) and not isinstance(rate, bool) and rate > 0:
            return float(rate)
    return None


def _subscriber_rates(caller_id):
    """A subscriber's ~subscribe_rates table, or None (also when it is not a JSON
    object: the subscriber then gets every message)."""
    import json
    text = rospy.get_param(rospy.names.ns_join(caller_id, SUBSCRIBE_RATES), None)
    try:
        table = json.loads(text) if isinstance(text, str) else None
    except ValueError:
        return None
    return table if isinstance(table, dict) else None


def set_sim_time(stamp):
    """Set this process's simulated time to ``stamp`` (a rospy.Time): what rospy's own
    /clock callback does with each message. rospy has no public call for it, so this is
    the one place the package uses its private ``rospy.rostime._set_rostime``: the
    simulator node keeps its own time without subscribing to its /clock, and a test
    process forgets the previous simulator's time before starting a new one."""
    from rospy.rostime import _set_rostime
    _set_rostime(stamp)


def request_rates(rates, node=None, replace=False):
    """Ask the synchronous publishers of these topics for fewer messages: ``rates``
    {topic: Hz} merged into ``node``'s (default this node's) ~subscribe_rates, or in
    place of it with ``replace`` (another node's table, e.g. the recorder's, must not keep
    an earlier run's topics). Call it before subscribing: a publisher reads the table as
    the subscriber connects."""
    import json
    name = rospy.names.ns_join(node or rospy.get_name(), SUBSCRIBE_RATES)
    table = {}
    if not replace:
        try:
            old = json.loads(rospy.get_param(name, "{}"))
            table = old if isinstance(old, dict) else {}
        except (ValueError, TypeError):
            pass
    table.update({t: float(r) for t, r in rates.items()})
    rospy.set_param(name, json.dumps(table, sort_keys=True))


class _NoDelay(rospy.SubscribeListener):
    """Sets TCP_NODELAY on every connection of a publisher as it is made.

    A subscriber asks for TCP_NODELAY or not in its connection header, and rospy's
    publisher does what it asks; rospy's own /clock subscriber and most subscribers
    do not ask. Without it the kernel's Nagle algorithm holds a small message back
    while an earlier one is unacknowledged, and the receiver's delayed ACK lets that
    last up to tens of milliseconds: a 200 Hz stream arrives in lumps, late. For the
    lockstep (the simulator holds time until /odom and the setpoints are in) every
    such delay is wall time lost."""

    def __init__(self, get_rates=None):
        self.publisher = None
        self._get_rates = get_rates or _subscriber_rates   # caller id -> table or None

    def peer_subscribe(self, topic_name, topic_publish, peer_publish):
        impl = getattr(self.publisher, "impl", None)
        for conn in list(getattr(impl, "connections", ()) or ()):
            sock = getattr(conn, "socket", None)
            if sock is not None:
                try:
                    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                except OSError:
                    pass                  # closed meanwhile, or not TCP
            if not isinstance(conn, _ThinnedConnection) and \
                    not getattr(conn, "_apf_rate_checked", False):
                self._thin(impl, conn, topic_name)

    def _thin(self, impl, conn, topic_name):
        try:
            conn._apf_rate_checked = True     # one parameter read per connection
        except AttributeError:
            pass
        caller = getattr(conn, "endpoint_id", None)
        if not caller:
            return
        try:
            rate = requested_rate(topic_name, self._get_rates(caller))
        except Exception:             # no master (shutting down): every message
            rate = None
        if rate is None:
            return
        has_header = getattr(getattr(self.publisher, "data_class", None), "_has_header",
                             False)
        thinned = _ThinnedConnection(conn, rate, has_header)
        lock = getattr(impl, "c_lock", None)
        if lock is None:
            return
        with lock:                    # rospy replaces the list, never edits it in place
            impl.connections = [thinned if c is conn else c for c in impl.connections]


def _publish_only_wanted(pub):
    """Make ``pub.publish`` leave out, without serialising, a message that none of its
    connections would forward: when every subscriber asked for a lower rate (the
    odometry's 200 Hz /tf, which the mapper takes at 40 Hz and the navigation at 5) and
    none is due at the message's time. The time is the header stamp, as the thinned
    connections read it, or for a message without a header the connections' clock
    (this node's). The decision is taken under the publisher's lock, as rospy writes,
    and a left-out message still takes its sequence number, so the subscribers get the
    same messages with the same header.seq. A latched publisher, a call with anything
    but one message, and a message whose stamp is not a rospy.Time publish as rospy
    does (and raise as it would). Returns ``pub``."""
    publish = pub.publish
    has_header = bool(getattr(getattr(pub, "data_class", None), "_has_header", False))

    def publish_wanted(*args, **kwds):
        impl = getattr(pub, "impl", None)
        conns = getattr(impl, "connections", None)
        # the common case first, at the cost of one look at the list: a subscriber that
        # takes every message (checked again under the lock below)
        if not conns or not all(type(c) is _ThinnedConnection for c in conns) \
                or getattr(impl, "is_latch", True) or len(args) != 1 or kwds \
                or not isinstance(args[0], getattr(pub, "data_class", ())):
            return publish(*args, **kwds)
        stamp = None
        if has_header:
            stamp = getattr(getattr(args[0], "header", None), "stamp", None)
            if not isinstance(stamp, rospy.Time):
                return publish(*args, **kwds)
            stamp = stamp.secs + 1e-9 * stamp.nsecs
        impl.acquire()                   # rospy's publish lock (re-entrant)
        try:
            conns = impl.connections     # rospy replaces the list, never edits it
            if conns and all(type(c) is _ThinnedConnection for c in conns) \
                    and not any(c.takes(stamp) for c in conns):
                impl.seq += 1            # the number rospy would have given it
                return None
            return publish(*args, **kwds)
        finally:
            impl.release()

    pub.publish = publish_wanted
    return pub


def synchronous_publisher(name, data_class, **kwargs):
    """``rospy.Publisher`` without a queue: ``publish`` serialises once and writes to
    each subscriber's socket from the calling thread (rospy's queue_size=None mode; its
    warning about the missing queue_size is silenced), with TCP_NODELAY on every
    connection (:class:`_NoDelay`). Small messages at a few hundred hertz: a
    subscriber's socket buffer holds seconds of them, so a slow reader does not block
    the publisher; a stalled one would, once its buffer is full. A subscriber that
    asked for a rate for this topic (:func:`request_rates`) gets that rate, and a
    message that no subscriber would take is not serialised (:func:`_publish_only_wanted`)."""
    kwargs.pop("queue_size", None)
    nodelay = _NoDelay()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SyntaxWarning)
        pub = rospy.Publisher(name, data_class, queue_size=None, subscriber_listener=nodelay,
                              **kwargs)
    nodelay.publisher = pub
    return _publish_only_wanted(pub)
