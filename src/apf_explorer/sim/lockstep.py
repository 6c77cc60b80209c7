"""Lockstep: the simulator does not run ahead of the nodes that close the loop.

Gazebo (and this simulator by default) advance time whatever the other nodes do; on a
loaded 2-core machine a starved node then reads stale inputs, misses ticks or lets the
robot drive on an old command, and the run depends on the machine's load. With lockstep
topics set, the simulator holds time at each /clock tick while any of those topics'
latest header stamp is more than ``slack`` seconds behind it (e.g. /odom from the
odometry, the navigation node's setpoints), so every node sees every tick in time and a
run gives the same result fast or slow. A topic published once per camera frame (a
vision node's "frame processed" stamp) gets a slack of its own, one frame period more
than the others': while the node works on a frame, its latest stamp is the frame before,
so time is held ``slack`` past the frame it is working on; the simulator never publishes
a frame while the node is still working on the one before, and a node with a one-frame
queue is handed every frame, however slow the machine. A topic counts once it has published; one that
stays silent for ``timeout`` seconds of wall time is released (a dead or stopped node
must not freeze the simulation) until it publishes again.

The stamps are read from the raw message (rospy.AnyMsg): every message with a Header
starts with uint32 seq, uint32 secs, uint32 nsecs, so nothing is deserialised.
"""
import struct
import threading
import time

_STAMP = struct.Struct("<II")


def header_stamp(buff):
    """Stamp [s] of a serialised message that starts with a std_msgs/Header."""
    secs, nsecs = _STAMP.unpack_from(buff, 4)
    return secs + nsecs * 1e-9


class Lockstep:
    """Tracks the latest stamps of some topics; ``wait(t)`` blocks while one lags."""

    def __init__(self, topics, slack=0.02, timeout=2.0, slacks=None):
        """``slacks``: {topic: slack [s sim]} for the topics whose slack is not ``slack``
        (a topic only there is not waited for)."""
        self.topics = list(topics)
        self.slack, self.timeout = float(slack), float(timeout)
        self._slacks = {t: float((slacks or {}).get(t, slack)) for t in self.topics}
        self.latest = {}          # topic -> (stamp [s], wall time of arrival)
        self.released = set()
        self._cond = threading.Condition()
        self.waited = 0.0         # [s wall] spent holding time, for the record
        self.holds = {}           # topic -> times it held the simulation

    def update(self, topic, stamp, now=None):
        """``topic`` published ``stamp`` [s]. With ``now``, the simulator's time [s], a
        stamp later than it is ignored (returns False): it was sent before simulated time
        went back (a reset), by a node still working on the old time line, and would
        release the topic from the lockstep until the new time caught up with it."""
        if now is not None and stamp > now + 1e-6:
            return False
        with self._cond:
            self.latest[topic] = (stamp, time.monotonic())
            self.released.discard(topic)
            self._cond.notify_all()
        return True

    def count_from(self, topics, stamp):
        """These topics count from now as if they had published ``stamp`` [s] (a frame
        topic whose node is connected as time starts: its first frame is waited for
        too, not only those after its first result)."""
        with self._cond:
            now = time.monotonic()
            for topic in topics:
                if topic in self._slacks and topic not in self.latest:
                    self.latest[topic] = (stamp, now)

    def reset(self):
        """Simulated time went back: forget the stamps of the old time line."""
        with self._cond:
            self.latest.clear()
            self.released.clear()

    def lagging(self, t, now):
        for topic, (stamp, arrival) in self.latest.items():
            if topic in self.released or stamp >= t - self._slacks[topic]:
                continue
            if now - arrival > self.timeout:
                self.released.add(topic)
                continue
            return topic
        return None

    def wait(self, t, should_stop=lambda: False):
        """Block until every active topic is within ``slack`` of time ``t``."""
        start = time.monotonic()
        with self._cond:
            topic = self.lagging(t, start)
            if topic is not None:
                self.holds[topic] = self.holds.get(topic, 0) + 1
            while topic is not None and not should_stop():
                self._cond.wait(0.05)
                topic = self.lagging(t, time.monotonic())
        self.waited += time.monotonic() - start

    def wait_summary(self):
        """'/odom held 12 times, ...' (the topic that lagged first at each hold)."""
        return ", ".join("%s held %d times" % kv for kv in sorted(self.holds.items())) \
            or "never held"

