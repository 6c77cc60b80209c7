"""Reading serialised ROS messages without deserialising them whole (rospy-free).

The ``slam_gmapping`` node subscribes to ``scan`` and ``/tf`` with ``rospy.AnyMsg``
and reads the bytes itself: most scans are not processed (the robot has not moved far
enough since the last one, see matcher.Mapper), so for those only the header is read;
the ranges of a processed scan are one ``numpy.frombuffer`` view, not a tuple of 720
Python floats. /tf messages are read field by field into plain tuples (tfcache.py)
instead of genpy's message objects.

The layouts are ROS 1's serialisation (little endian; ``string`` and ``T[]`` as a
uint32 length and the items):

- std_msgs/Header: uint32 seq, uint32 secs, uint32 nsecs, string frame_id;
- sensor_msgs/LaserScan: Header, float32 angle_min, angle_max, angle_increment,
  time_increment, scan_time, range_min, range_max, float32[] ranges, float32[]
  intensities;
- tf2_msgs/TFMessage: geometry_msgs/TransformStamped[]: Header, string child_frame_id,
  float64 translation x y z, float64 rotation x y z w.

Malformed input (truncated, lengths beyond the buffer) raises :class:`RawMessageError`.
"""
import struct

import numpy as np

_U32 = struct.Struct("<I")
_HEADER = struct.Struct("<4I")            # seq, secs, nsecs, len(frame_id)
_SCAN_FIELDS = struct.Struct("<7fI")      # angle_min .. range_max, len(ranges)
_TRANSFORM = struct.Struct("<7d")         # translation x y z, rotation x y z w

_frames = {}                              # raw frame id bytes -> str (tf2's leading '/' cut)


class RawMessageError(ValueError):
    """The bytes are not a message of the expected layout."""


def frame_name(raw):
    """A frame id (bytes) as tf2 names it: decoded, without a leading '/' (cached)."""
    name = _frames.get(raw)
    if name is None:
        if len(_frames) > 10000:          # frame ids come from a few publishers; be safe
            _frames.clear()
        name = _frames[raw] = raw.decode("utf-8", "replace").lstrip("/")
    return name


def read_header(buf, offset=0):
    """(secs, nsecs, frame_id str as sent, offset after the header) of a Header at
    ``offset`` of ``buf``."""
    try:
        _, secs, nsecs, n = _HEADER.unpack_from(buf, offset)
    except struct.error as err:
        raise RawMessageError("truncated header: %s" % err)
    offset += 16
    end = offset + n
    if end > len(buf):
        raise RawMessageError("frame_id of %d bytes runs past the message (%d bytes)"
                              % (n, len(buf)))
    return secs, nsecs, bytes(buf[offset:end]).decode("utf-8", "replace"), end


class LaserScanFields:
    """The fields of a serialised sensor_msgs/LaserScan the mapper uses.

    stamp_secs, stamp_nsecs, frame_id; angle_min, angle_max, angle_increment [rad];
    range_min, range_max [m]; ranges: read-only float32 numpy array viewing the buffer.
    """

    __slots__ = ("stamp_secs", "stamp_nsecs", "frame_id", "angle_min", "angle_max",
                 "angle_increment", "range_min", "range_max", "ranges")


def read_scan(buf):
    """A :class:`LaserScanFields` of the raw LaserScan ``buf`` (intensities not read)."""
    secs, nsecs, frame, offset = read_header(buf, 0)
    try:
        (amin, amax, ainc, _tinc, _stime, rmin, rmax, count) = _SCAN_FIELDS.unpack_from(
            buf, offset)
    except struct.error as err:
        raise RawMessageError("truncated LaserScan: %s" % err)
    offset += _SCAN_FIELDS.size
    if offset + 4 * count > len(buf):
        raise RawMessageError("%d ranges run past the message (%d bytes)" % (count, len(buf)))
    out = LaserScanFields()
    out.stamp_secs, out.stamp_nsecs, out.frame_id = secs, nsecs, frame
    out.angle_min, out.angle_max, out.angle_increment = amin, amax, ainc
    out.range_min, out.range_max = rmin, rmax
    out.ranges = np.frombuffer(buf, dtype="<f4", count=count, offset=offset)
    return out


def iter_transforms(buf):
    """Yield (parent, child, secs, nsecs, (tx, ty, tz, qx, qy, qz, qw)) for every
    transform of a raw tf2_msgs/TFMessage; frame names as :func:`frame_name` gives."""
    try:
        (n,) = _U32.unpack_from(buf, 0)
        offset = 4
        size = len(buf)
        for _ in range(n):
            _, secs, nsecs, k = _HEADER.unpack_from(buf, offset)
            offset += 16
            parent = buf[offset:offset + k]
            offset += k
            (k,) = _U32.unpack_from(buf, offset)
            offset += 4
            child = buf[offset:offset + k]
            offset += k
            if offset > size:
                raise RawMessageError("frame ids run past the message")
            values = _TRANSFORM.unpack_from(buf, offset)
            offset += 56
            yield frame_name(bytes(parent)), frame_name(bytes(child)), secs, nsecs, values
    except struct.error as err:
        raise RawMessageError("truncated TFMessage: %s" % err)
