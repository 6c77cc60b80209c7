"""ROS 1 bags read with the pip ``rosbags`` package: per-topic time series as numpy arrays.

Report chapter 8 opened the mission's rosbag in MATLAB and collected every topic of
interest into arrays before plotting; :func:`read_bag` does the same without ROS
installed. Each topic becomes a :class:`Series`: its time axis ``t`` in simulated
seconds (the header stamp when the message type starts with a ``Header``, else the
bag's receive time, which ``rosbag record`` takes from /clock under /use_sim_time) and
a dict of numpy arrays, one per extracted field, aligned with ``t``:

=============================  ==========================================================
nav_msgs/Odometry              x, y, z [m], yaw [rad] (from the quaternion), v [m/s]
                               (twist.linear.x), w [rad/s] (twist.angular.z)
sensor_msgs/Imu                yaw [rad], wz [rad/s]
sensor_msgs/JointState         ``position:<joint>``, ``velocity:<joint>`` per joint name
std_msgs/Float32MultiArray     data (n x k, NaN-padded)
std_msgs/Float64, UInt32       data
geometry_msgs/PointStamped     x, y, z
std_msgs/UInt32MultiArray      data (object array of tuples)
std_msgs/String                data (object array of str)
nav_msgs/OccupancyGrid         the last message only, in ``Series.last``
=============================  ==========================================================

Any other type gives its times only (no deserialisation, so raw images cost little).
The hot types (Odometry, Imu, Float64, UInt32, Float32MultiArray, PointStamped) are
decoded with ``struct`` from the ROS 1 wire format (rosbags' generic deserialisation
takes about 88 us per Odometry, this about 3 us; the unit tests check both agree); the
others go through ``rosbags.typesys`` with the Noetic type store, extended from the
bag's own message definitions for types it lacks.

Messages come from one pass over each decompressed chunk (:func:`records`), using the
rosbags Reader's chunk table; without those internals (another rosbags version) it
falls back to ``Reader.messages``. A 300 s mission (about 320 000 messages, 140 MB)
reads in about 6 s of CPU.

Simulation resets (``/gazebo/reset_simulation`` sends time back to 0): a series whose
time axis steps back by more than :data:`RESET_JUMP` keeps only its last segment, and
``Series.resets`` counts the cuts.

A file that cannot be read as an indexed ROS 1 bag raises :class:`BagError` (a
UserError: one line).
"""
import math
import os
import struct
from dataclasses import dataclass, field
from typing import Dict, Optional

import numpy as np

from apf_explorer.errors import UserError
from apf_explorer.geometry import quaternion_yaw

RESET_JUMP = 0.5    # [s] a time step backwards larger than this is a simulation reset


class BagError(UserError):
    """A bag that cannot be read: one line naming the file."""


@dataclass
class Series:
    """One topic of a bag. ``t`` [s] is the header stamp (``stamped``) or receive time."""
    topic: str
    msgtype: str                      # ROS 1 spelling, e.g. 'nav_msgs/Odometry'
    t: np.ndarray
    t_recv: np.ndarray
    stamped: bool
    fields: Dict[str, np.ndarray] = field(default_factory=dict)
    last: Optional[dict] = None       # OccupancyGrid: the last map
    resets: int = 0                   # segments dropped before the last simulation reset
    total: int = 0                    # messages in the bag, before dropping segments
    malformed: int = 0                # messages that could not be decoded (skipped)

    @property
    def count(self):
        return len(self.t)

    def __getitem__(self, name):
        return self.fields[name]


@dataclass
class Bag:
    """What :func:`read_bag` found: ``series`` by topic, ``types`` of every topic."""
    path: str
    series: Dict[str, Series]
    types: Dict[str, str]
    start: float                      # [s] first receive time (simulated)
    end: float                        # [s] last receive time (simulated)

    @property
    def name(self):
        return os.path.splitext(os.path.basename(self.path))[0]

    @property
    def duration(self):
        return max(0.0, self.end - self.start)

    def get(self, topic):
        """The :class:`Series` of ``topic``, or None when absent or empty."""
        s = self.series.get(topic)
        return s if s is not None and s.count > 0 else None

    def has(self, topic):
        return self.get(topic) is not None


def ros1_name(msgtype):
    """'nav_msgs/msg/Odometry' -> 'nav_msgs/Odometry'."""
    parts = msgtype.split("/")
    return "%s/%s" % (parts[0], parts[-1]) if len(parts) == 3 else msgtype


def starts_with_header(msgdef):
    """True when a ROS 1 message definition's first field is a std_msgs/Header."""
    for line in msgdef.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        if line.startswith("MSG:") or line.startswith("==="):
            return False
        words = line.split()
        if "=" in line and len(words) >= 2 and "=" in line.split(None, 1)[1]:
            continue                              # a constant, not a field
        return len(words) >= 2 and words[0] in ("Header", "std_msgs/Header")
    return False


# ------------------------------------------------------------------ wire-format decoders

_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<II")
_D3 = struct.Struct("<3d")
_D4 = struct.Struct("<4d")
_D = struct.Struct("<d")


def _skip_string(raw, pos):
    return pos + 4 + _U32.unpack_from(raw, pos)[0]


def header_stamp(raw):
    """(stamp [s], offset after the Header) of a message that starts with a Header."""
    sec, nsec = _STAMP.unpack_from(raw, 4)
    return sec + nsec * 1e-9, _skip_string(raw, 12)


def decode_odometry(raw):
    pos = _skip_string(raw, header_stamp(raw)[1])          # child_frame_id
    x, y, z = _D3.unpack_from(raw, pos)
    qx, qy, qz, qw = _D4.unpack_from(raw, pos + 24)
    twist = pos + 56 + 36 * 8
    v = _D.unpack_from(raw, twist)[0]
    w = _D.unpack_from(raw, twist + 40)[0]
    return x, y, z, quaternion_yaw((qx, qy, qz, qw)), v, w


def decode_imu(raw):
    pos = header_stamp(raw)[1]
    qx, qy, qz, qw = _D4.unpack_from(raw, pos)
    wz = _D.unpack_from(raw, pos + 32 + 72 + 16)[0]
    return quaternion_yaw((qx, qy, qz, qw)), wz


def decode_point_stamped(raw):
    return _D3.unpack_from(raw, header_stamp(raw)[1])


def decode_float64(raw):
    return _D.unpack_from(raw, 0)


def decode_uint32(raw):
    return _U32.unpack_from(raw, 0)


def decode_float32_multiarray(raw):
    ndim = _U32.unpack_from(raw, 0)[0]
    pos = 4
    for _ in range(ndim):
        pos = _skip_string(raw, pos) + 8                    # label, size, stride
    pos += 4                                                # data_offset
    n = _U32.unpack_from(raw, pos)[0]
    return struct.unpack_from("<%df" % n, raw, pos + 4)


# msgtype -> (field names, decoder returning a tuple of numbers aligned with them); the
# names None: the decoder returns a variable-length tuple, stored as the 2-D field 'data'
FAST_DECODERS = {
    "nav_msgs/msg/Odometry": (("x", "y", "z", "yaw", "v", "w"), decode_odometry),
    "sensor_msgs/msg/Imu": (("yaw", "wz"), decode_imu),
    "geometry_msgs/msg/PointStamped": (("x", "y", "z"), decode_point_stamped),
    "geometry_msgs/msg/Vector3Stamped": (("x", "y", "z"), decode_point_stamped),  # same layout
    "std_msgs/msg/Float64": (("data",), decode_float64),
    "std_msgs/msg/UInt32": (("data",), decode_uint32),
    "std_msgs/msg/Float32MultiArray": (None, decode_float32_multiarray),
}


def fast_decode(msgtype, raw):
    """dict of the fields FAST_DECODERS extracts from one serialised message."""
    names, decode = FAST_DECODERS[msgtype]
    values = decode(raw)
    return {"data": tuple(values)} if names is None else dict(zip(names, values))


def _from_joint_state(msg):
    out = {}
    for values, kind in ((msg.position, "position"), (msg.velocity, "velocity")):
        for name, value in zip(msg.name, values):
            out["%s:%s" % (kind, name)] = float(value)
    return out


def _from_uint32_multiarray(msg):
    return {"data": tuple(int(v) for v in msg.data)}


def _from_string(msg):
    return {"data": str(msg.data)}


def _from_occupancy_grid(msg):
    info = msg.info
    q = info.origin.orientation
    return {"width": int(info.width), "height": int(info.height),
            "resolution": float(info.resolution),
            "origin": (float(info.origin.position.x), float(info.origin.position.y),
                       quaternion_yaw((q.x, q.y, q.z, q.w))),
            "data": np.asarray(msg.data, dtype=np.int8).copy()}


GENERIC_DECODERS = {    # deserialised by rosbags, then reduced to fields
    "sensor_msgs/msg/JointState": _from_joint_state,
    "std_msgs/msg/UInt32MultiArray": _from_uint32_multiarray,
    "std_msgs/msg/String": _from_string,
}
LAST_ONLY = {"nav_msgs/msg/OccupancyGrid": _from_occupancy_grid}


# ------------------------------------------------------------------------------- reading


def _typestore():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS1_NOETIC)


def _ensure_type(store, connection):
    """Register the connection's type from its definition when the store lacks it."""
    if connection.msgtype in store.types:
        return True
    from rosbags.typesys import get_types_from_msg
    try:
        store.register(get_types_from_msg(connection.msgdef, connection.msgtype))
    except Exception:  # noqa: BLE001 - an unparsable definition: times only
        return False
    return connection.msgtype in store.types


def last_segment_start(t, jump=RESET_JUMP):
    """Index where the last segment after a backwards time step > ``jump`` begins."""
    if len(t) < 2:
        return 0, 0
    back = np.nonzero(np.diff(t) < -jump)[0]
    return (int(back[-1]) + 1, len(back)) if len(back) else (0, 0)


def _columns(names, rows):
    """Fixed-layout rows (tuples of numbers) -> dict of float arrays (one per name), or,
    with names None, {'data': (n x k) array, NaN-padded}."""
    if names is not None:
        arr = np.array(rows, dtype=float).reshape(len(rows), len(names))
        return {name: arr[:, k].copy() for k, name in enumerate(names)}
    width = max((len(r) for r in rows), default=0)
    if all(len(r) == width for r in rows):
        return {"data": np.array(rows, dtype=float).reshape(len(rows), width)}
    arr = np.full((len(rows), width), np.nan)
    for i, r in enumerate(rows):
        arr[i, :len(r)] = r
    return {"data": arr}


def _table(rows):
    """Rows (dicts) -> dict of arrays aligned with the rows.

    Numbers -> float arrays (NaN where a row lacks the field); tuples of floats -> an
    (n x k) float array, NaN-padded; anything else (str, tuples of ints) -> object array.
    """
    names = []
    for row in rows:
        names.extend(name for name in row if name not in names)
    out = {}
    for name in names:
        values = [row.get(name) for row in rows]
        present = [v for v in values if v is not None]
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
            out[name] = np.array([np.nan if v is None else v for v in values], dtype=float)
        elif all(isinstance(v, tuple) and all(isinstance(e, float) for e in v)
                 for v in present):
            arr = np.full((len(values), max(len(v) for v in present)), np.nan)
            for i, v in enumerate(values):
                if v:
                    arr[i, :len(v)] = v
            out[name] = arr
        else:
            obj = np.empty(len(values), dtype=object)
            obj[:] = values
            out[name] = obj
    return out


def open_reader(path):
    """A rosbags Reader opened on ``path``, or BagError (one line)."""
    from rosbags.rosbag1 import Reader, ReaderError
    if not os.path.exists(path):
        raise BagError("%s: no such file" % path)
    if os.path.isdir(path):
        raise BagError("%s: is a directory, not a ROS 1 bag file" % path)
    reader = Reader(path)
    try:
        reader.open()
    except ReaderError as err:
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        hint = " (run 'rosbag reindex' on it)" if "index" in reason.lower() else ""
        raise BagError("%s: not a readable ROS 1 bag: %s%s" % (path, reason, hint)) from None
    except (OSError, ValueError, struct.error) as err:
        raise BagError("%s: not a readable ROS 1 bag: %s" % (path, err)) from None
    return reader


_RECORD_OP_MSGDATA, _RECORD_OP_CONNECTION = 2, 7


# a message-data record header as rosbag (C++) writes it: conn, op, time in that order
_ROSBAG_CPP_MSGDATA = struct.Struct("<I5sII3sBI5sII")


def _record_fields(header):
    """op (int), conn (int or None), time [ns] (or None) of a record header (bytes)."""
    op = conn = time_ns = None
    buf, pos, end = header, 0, len(header)
    while pos < end:
        n = _U32.unpack_from(buf, pos)[0]
        field = buf[pos + 4:pos + 4 + n]
        pos += 4 + n
        eq = field.find(b"=")
        name = field[:eq]
        if name == b"op":
            op = field[eq + 1]
        elif name == b"conn":
            conn = _U32.unpack_from(field, eq + 1)[0]
        elif name == b"time":
            sec, nsec = _STAMP.unpack_from(field, eq + 1)
            time_ns = sec * 1000000000 + nsec
    return op, conn, time_ns


def _scan_chunks(reader, ids):
    """(connection id, time [ns], raw) of every message of ``ids``, chunk by chunk in file
    order: one pass over each decompressed chunk, no index merge (times are sorted
    afterwards per topic). Uses the Reader's chunk table (rosbags 0.10 internals)."""
    bio = reader.bio
    for pos in sorted(reader.chunks):
        chunk = reader.chunks[pos]
        bio.seek(chunk.datapos)
        buf = memoryview(chunk.decompressor(bio.read(chunk.datasize)))
        i, size = 0, len(buf)
        while i + 4 <= size:
            hlen = _U32.unpack_from(buf, i)[0]
            fixed = _ROSBAG_CPP_MSGDATA.unpack_from(buf, i + 4) if hlen == 38 else None
            if fixed is not None and fixed[1] == b"conn=" and fixed[4] == b"op=" \
                    and fixed[7] == b"time=":
                conn, op, time_ns = fixed[2], fixed[5], fixed[8] * 1000000000 + fixed[9]
            else:
                op, conn, time_ns = _record_fields(bytes(buf[i + 4:i + 4 + hlen]))
            i += 4 + hlen
            dlen = _U32.unpack_from(buf, i)[0]
            if op == _RECORD_OP_MSGDATA and conn in ids:
                yield conn, time_ns, buf[i + 4:i + 4 + dlen]
            i += 4 + dlen


def records(reader, connections, fast=True):
    """(connection id, receive time [ns], raw bytes) of the messages on ``connections``:
    the chunk scanner when the Reader has the internals it needs (about 5 x faster than
    ``Reader.messages``), else the public API."""
    ids = {c.id for c in connections}
    if fast and all(hasattr(reader, a) for a in ("chunks", "bio")) and all(
            all(hasattr(c, a) for a in ("datapos", "datasize", "decompressor"))
            for c in reader.chunks.values()):
        yield from _scan_chunks(reader, ids)
        return
    if not connections:
        return
    for conn, timestamp, raw in reader.messages(connections=connections):
        yield conn.id, timestamp, raw


def read_bag(path, topics=None):
    """Read ``path`` into a :class:`Bag`; ``topics`` (iterable) limits what is read."""
    from rosbags.rosbag1 import ReaderError
    reader = open_reader(path)
    store = _typestore()
    try:
        wanted = [c for c in reader.connections if topics is None or c.topic in topics]
        types, stamped, handler, topic_of = {}, {}, {}, {}
        for c in wanted:
            types[c.topic] = c.msgtype
            topic_of[c.id] = (c.topic, c.msgtype)
            stamped[c.id] = starts_with_header(c.msgdef)
            if c.msgtype in FAST_DECODERS:
                handler[c.id] = ("fast", FAST_DECODERS[c.msgtype][1])
            elif c.msgtype in GENERIC_DECODERS and _ensure_type(store, c):
                handler[c.id] = ("generic", GENERIC_DECODERS[c.msgtype])
            elif c.msgtype in LAST_ONLY and _ensure_type(store, c):
                handler[c.id] = ("last", LAST_ONLY[c.msgtype])
            else:
                handler[c.id] = (None, None)
        raw_t = {topic: [] for topic in types}
        raw_stamp = {topic: [] for topic in types}
        rows = {topic: [] for topic in types}
        malformed = {topic: 0 for topic in types}
        last = {}
        start, end = math.inf, -math.inf
        for conn_id, timestamp, raw in records(reader, wanted):
            topic, msgtype = topic_of[conn_id]
            t = timestamp * 1e-9
            if t < start:
                start = t
            if t > end:
                end = t
            kind, decode = handler[conn_id]
            try:
                stamp = header_stamp(raw)[0] if stamped[conn_id] else None
                if kind == "fast":
                    row = decode(raw)
                elif kind == "generic":
                    row = decode(store.deserialize_ros1(raw, msgtype))
                elif kind == "last":
                    last[topic] = (bytes(raw), msgtype, decode)
                    row = {}
                else:
                    row = {}
            except (struct.error, IndexError, ValueError, UnicodeDecodeError, KeyError):
                malformed[topic] += 1             # a malformed message: skip it
                continue
            raw_t[topic].append(t)
            raw_stamp[topic].append(stamp)
            rows[topic].append(row)
    except ReaderError as err:
        raise BagError("%s: damaged ROS 1 bag: %s" % (path, str(err).splitlines()[0])) from None
    finally:
        reader.close()

    series = {}
    for topic, msgtype in types.items():
        t_recv = np.array(raw_t[topic], dtype=float)
        stamps = raw_stamp[topic]
        has_stamp = bool(stamps) and stamps[0] is not None and any(s for s in stamps)
        t_axis = np.array(stamps, dtype=float) if has_stamp else t_recv
        first, cuts = last_segment_start(t_axis)
        order = first + np.argsort(t_axis[first:], kind="stable")   # in time order
        s = Series(topic, ros1_name(msgtype), t_axis[order], t_recv[order], has_stamp,
                   resets=cuts, total=len(t_recv) + malformed[topic],
                   malformed=malformed[topic])
        kept = [rows[topic][i] for i in order]
        if kept and types[topic] in FAST_DECODERS:
            s.fields = _columns(FAST_DECODERS[types[topic]][0], kept)
        elif kept and any(kept):
            s.fields = _table(kept)
        if topic in last:
            raw, kind, decode = last[topic]
            try:
                s.last = decode(store.deserialize_ros1(raw, kind))
            except Exception:  # noqa: BLE001 - a damaged map: no map
                s.last = None
        series[topic] = s
    if not math.isfinite(start):
        start = end = 0.0
    return Bag(os.path.abspath(path), series, {k: ros1_name(v) for k, v in types.items()},
               start, end)


RECORD_RATES_TOPIC = "/mission/record_rates"   # std_msgs/String, latched: JSON {topic: Hz}


def record_rates(config_path):
    """config/record.yaml's ``rates``: {topic: Hz} the mission's recorder takes those
    topics at (their publishers thin the recorder's connection to it); ValueError
    names a bad entry."""
    import yaml
    with open(config_path) as fh:
        doc = yaml.safe_load(fh) or {}
    rates = doc.get("rates") or {}
    if not isinstance(rates, dict):
        raise ValueError("'rates' must map topic names to rates in Hz")
    out = {}
    for topic, rate in rates.items():
        if not (isinstance(topic, str) and topic.startswith("/")) or isinstance(rate, bool) \
                or not isinstance(rate, (int, float)) or not rate > 0:
            raise ValueError("rates: %r: %r: expected an absolute topic name and a rate "
                             "> 0 [Hz]" % (topic, rate))
        out[topic] = float(rate)
    return out


def record_topics(config_path, images=False, tf=False):
    """The topic list of config/record.yaml: ``topics``, with ``images`` its ``images``,
    with ``tf`` its ``tf`` (the frames, for replaying the bag in rviz)."""
    import yaml
    with open(config_path) as fh:
        doc = yaml.safe_load(fh) or {}
    topics = list(doc.get("topics") or [])
    if images:
        topics += list(doc.get("images") or [])
    if tf:
        topics += list(doc.get("tf") or [])
    return topics
