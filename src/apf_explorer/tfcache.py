"""A small tf buffer fed with raw /tf and /tf_static messages (rospy-free).

The ``slam_gmapping`` node needs tf at two places: ``odom_frame -> base_frame`` at each
scan's stamp and ``base_frame -> laser`` once. tf2_ros's Python listener deserialises
every /tf message into genpy objects and hands each transform to tf2's buffer; this
cache reads the bytes (rawmsg.iter_transforms) into plain tuples instead and answers
the same questions tf2 would, for any frames:

- the tree: every child frame has one parent (the last one it was sent with); a lookup
  ``target <- source`` walks both frames up to their closest common ancestor and
  composes the edges (3-D, translations and unit quaternions);
- dynamic edges (/tf) keep a history of ``cache_time`` [s] and are interpolated at the
  requested stamp (translation linearly, rotation by slerp), as tf2 does; a stamp
  outside an edge's history is an :class:`ExtrapolationError` (tf2's), so the caller
  waits for the data or gives up; ``stamp=None`` takes every edge's newest value;
- static edges (/tf_static) hold at every stamp; :meth:`clear` keeps them (a latched
  /tf_static is not sent again after a simulation reset);
- a transform older than an edge's whole history (simulated time jumped back) starts
  that edge's history anew.

Transforms are (translation (x, y, z), rotation (x, y, z, w)); stamps are integer
nanoseconds.
"""
import bisect
import math
import threading
import time

from apf_explorer.geometry import quaternion_multiply as quat_multiply


class TfLookupError(Exception):
    """No chain of frames connects the two frames (tf2's LookupException)."""


class ConnectivityError(TfLookupError):
    """The frames exist but are not in one tree (tf2's ConnectivityException)."""


class ExtrapolationError(TfLookupError):
    """The stamp lies outside the history of an edge of the chain (tf2's
    ExtrapolationException); ``newest`` [ns] is that edge's newest stamp (None if the
    stamp lies before its history)."""

    def __init__(self, message, newest=None):
        super().__init__(message)
        self.newest = newest


IDENTITY = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))


def quat_rotate(q, v):
    """The vector v rotated by the unit quaternion q."""
    x, y, z, w = q
    vx, vy, vz = v
    # t = 2 q_vec x v; v' = v + w t + q_vec x t
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (vx + w * tx + (y * tz - z * ty),
            vy + w * ty + (z * tx - x * tz),
            vz + w * tz + (x * ty - y * tx))


def compose(a, b):
    """a * b: the transform b expressed through a (parent <- mid <- child)."""
    (t, q), (u, r) = a, b
    ru = quat_rotate(q, u)
    return (t[0] + ru[0], t[1] + ru[1], t[2] + ru[2]), quat_multiply(q, r)


def invert(a):
    t, (x, y, z, w) = a
    qi = (-x, -y, -z, w)
    ti = quat_rotate(qi, t)
    return (-ti[0], -ti[1], -ti[2]), qi


def _normalised(q):
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if not n > 0:
        return (0.0, 0.0, 0.0, 1.0)
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def interpolate(a, b, f):
    """Transform a fraction f in [0, 1] of the way from a to b (lerp + slerp)."""
    (t0, q0), (t1, q1) = a, b
    t = (t0[0] + f * (t1[0] - t0[0]), t0[1] + f * (t1[1] - t0[1]), t0[2] + f * (t1[2] - t0[2]))
    dot = q0[0] * q1[0] + q0[1] * q1[1] + q0[2] * q1[2] + q0[3] * q1[3]
    if dot < 0.0:                                   # the shorter way round
        q1, dot = (-q1[0], -q1[1], -q1[2], -q1[3]), -dot
    if dot > 0.9995:                                # nearly equal: lerp is exact enough
        w0, w1 = 1.0 - f, f
    else:
        theta = math.acos(min(dot, 1.0))
        s = math.sin(theta)
        w0, w1 = math.sin((1.0 - f) * theta) / s, math.sin(f * theta) / s
    q = _normalised((w0 * q0[0] + w1 * q1[0], w0 * q0[1] + w1 * q1[1],
                     w0 * q0[2] + w1 * q1[2], w0 * q0[3] + w1 * q1[3]))
    return t, q


class _Edge:
    __slots__ = ("parent", "static", "stamps", "values")

    def __init__(self, parent, static):
        self.parent, self.static = parent, static
        self.stamps, self.values = [], []


class TfCache:
    """tf buffer over raw transforms; thread-safe (one lock, a condition for waiters).

    cache_time [s]: how much history a dynamic edge keeps (tf2's cache_time).
    """

    def __init__(self, cache_time=10.0):
        self.cache_ns = int(cache_time * 1e9)
        self._edges = {}                     # child frame -> _Edge
        self.condition = threading.Condition()

    # -- feeding ----------------------------------------------------------------------
    def insert(self, parent, child, stamp_ns, transform, static=False):
        """Add one transform parent <- child at stamp_ns [ns]; transform as
        (translation, rotation) or the flat 7-tuple of the wire format."""
        if len(transform) == 7:
            transform = (tuple(transform[:3]), tuple(transform[3:]))
        if not parent or not child or parent == child:
            return
        with self.condition:
            edge = self._edges.get(child)
            if edge is None or edge.parent != parent or edge.static != static:
                edge = self._edges[child] = _Edge(parent, static)
            if static:
                edge.stamps, edge.values = [stamp_ns], [transform]
            else:
                stamps = edge.stamps
                if not stamps or stamp_ns > stamps[-1]:
                    stamps.append(stamp_ns)
                    edge.values.append(transform)
                elif stamp_ns < stamps[0]:          # time jumped back: a new history
                    edge.stamps, edge.values = [stamp_ns], [transform]
                else:
                    k = bisect.bisect_left(stamps, stamp_ns)
                    if stamps[k] == stamp_ns:
                        edge.values[k] = transform
                    else:
                        stamps.insert(k, stamp_ns)
                        edge.values.insert(k, transform)
                if stamps[-1] - stamps[0] > self.cache_ns:     # drop old history in chunks
                    k = bisect.bisect_left(stamps, stamps[-1] - self.cache_ns)
                    if k > 64:
                        del stamps[:k]
                        del edge.values[:k]
            self.condition.notify_all()

    def insert_message(self, transforms, static=False):
        """Add every (parent, child, secs, nsecs, values) of rawmsg.iter_transforms."""
        for parent, child, secs, nsecs, values in transforms:
            self.insert(parent, child, secs * 1000000000 + nsecs, values, static)

    def clear(self):
        """Forget the dynamic edges (static ones stay, as they are not sent again)."""
        with self.condition:
            self._edges = {c: e for c, e in self._edges.items() if e.static}

    # -- reading ----------------------------------------------------------------------
    def frames(self):
        with self.condition:
            return set(self._edges) | {e.parent for e in self._edges.values()}

    def _edge_at(self, child, edge, stamp_ns):
        if edge.static or stamp_ns is None:
            return edge.values[-1]
        stamps = edge.stamps
        if stamp_ns > stamps[-1] or stamp_ns < stamps[0]:
            raise ExtrapolationError(
                "lookup of %s -> %s at %.4f s: its data span %.4f..%.4f s"
                % (edge.parent, child, stamp_ns * 1e-9, stamps[0] * 1e-9, stamps[-1] * 1e-9),
                newest=stamps[-1] if stamp_ns > stamps[-1] else None)
        k = bisect.bisect_left(stamps, stamp_ns)
        if stamps[k] == stamp_ns:
            return edge.values[k]
        t0, t1 = stamps[k - 1], stamps[k]
        return interpolate(edge.values[k - 1], edge.values[k], (stamp_ns - t0) / (t1 - t0))

    def _chain(self, frame):
        """[frame, parent, grandparent, ...] up to the root."""
        chain = [frame]
        seen = {frame}
        while True:
            edge = self._edges.get(chain[-1])
            if edge is None or edge.parent in seen:
                return chain
            chain.append(edge.parent)
            seen.add(edge.parent)

    def lookup(self, target, source, stamp_ns=None):
        """Transform target <- source (a point in ``source`` coordinates maps to
        ``target`` by it) at stamp_ns [ns] (None: the newest data of each edge).

        Raises TfLookupError (unknown frame), ConnectivityError, ExtrapolationError.
        """
        if target == source:
            return IDENTITY
        with self.condition:
            edges = self._edges
            if source not in edges and not any(e.parent == source for e in edges.values()):
                raise TfLookupError('frame "%s" does not exist' % source)
            if target not in edges and not any(e.parent == target for e in edges.values()):
                raise TfLookupError('frame "%s" does not exist' % target)
            up_source = self._chain(source)
            up_target = self._chain(target)
            on_target = {f: k for k, f in enumerate(up_target)}
            common = next((k for k, f in enumerate(up_source) if f in on_target), None)
            if common is None:
                raise ConnectivityError('frames "%s" and "%s" are not in one tree'
                                        % (target, source))
            # ancestor <- source and ancestor <- target, composed edge by edge upwards
            from_source = IDENTITY
            for frame in up_source[:common]:
                from_source = compose(self._edge_at(frame, edges[frame], stamp_ns),
                                      from_source)
            from_target = IDENTITY
            for frame in up_target[:on_target[up_source[common]]]:
                from_target = compose(self._edge_at(frame, edges[frame], stamp_ns),
                                      from_target)
            return compose(invert(from_target), from_source)

    def wait_lookup(self, target, source, stamp_ns, timeout, clock=time.monotonic,
                    is_shutdown=lambda: False, poll=0.05):
        """:meth:`lookup`, waiting up to ``timeout`` (in the units of ``clock()``, e.g.
        simulated seconds with rospy.get_time) for the data to arrive; re-tried on every
        insert and at least every ``poll`` [s wall]. Raises what lookup raises once the
        time is up, when ``clock()`` goes back (a simulation reset: a deadline on the old
        time line would hold the caller until the new one reached it) or
        ``is_shutdown()``."""
        start = clock()
        deadline = start + timeout
        with self.condition:                 # re-entrant: lookup takes it again
            while True:
                try:
                    return self.lookup(target, source, stamp_ns)
                except TfLookupError:
                    now = clock()
                    if now >= deadline or now < start or is_shutdown():
                        raise
                self.condition.wait(poll)


class RawTfListener:
    """tf2_ros.TransformListener's role for a :class:`TfCache`: subscribes to /tf and
    /tf_static with ``rospy.AnyMsg`` and inserts their transforms read from the bytes
    (apf_explorer.rawmsg.iter_transforms). ``on_insert()`` (optional) runs after every
    message; a malformed one is dropped with a throttled warning naming ``node``. The
    only part of this module that needs rospy (imported here)."""

    def __init__(self, cache, node, on_insert=None, warn_period=5.0):
        import rospy
        self.rospy, self.cache, self.node = rospy, cache, node
        self.on_insert, self.warn_period = on_insert, warn_period
        self.subs = [rospy.Subscriber(topic, rospy.AnyMsg, self._on_tf, static,
                                      queue_size=100)
                     for topic, static in (("/tf", False), ("/tf_static", True))]

    def _on_tf(self, msg, static):
        from apf_explorer import rawmsg
        try:
            self.cache.insert_message(rawmsg.iter_transforms(msg._buff), static)
        except rawmsg.RawMessageError as err:
            self.rospy.logwarn_throttle(self.warn_period, "%s: a malformed %s message (%s)"
                                        % (self.node, "/tf_static" if static else "/tf", err))
        if self.on_insert is not None:
            self.on_insert()

    def unregister(self):
        for s in self.subs:
            s.unregister()
