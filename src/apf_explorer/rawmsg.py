"""The few fields a node needs from a serialised ROS message, without deserialising it
(rospy-free).

A rospy subscriber of a typed topic builds genpy objects for every field of every
message (an Odometry carries two 36-element covariances); the high-rate topics of the
mission (``odom`` at 200 Hz, ``imu`` at 150 Hz, ``diff_wheels/vel`` at 200 Hz, ``/tf``) are
read by nodes that use a handful of their fields, and the mapper processes one scan
in dozens (it reads the header of the others). Those nodes subscribe with
``rospy.AnyMsg`` and read the bytes here with precompiled :mod:`struct` layouts.

ROS 1 serialisation (little endian; a ``string`` and a ``T[]`` are a uint32 length and
the items; nested messages inline):

- std_msgs/Header: uint32 seq, uint32 secs, uint32 nsecs, string frame_id;
- nav_msgs/Odometry: Header, string child_frame_id, geometry_msgs/Pose (float64
  position x y z, orientation x y z w), float64[36] covariance, geometry_msgs/Twist
  (float64 linear x y z, angular x y z), float64[36] covariance;
- sensor_msgs/Imu: Header, float64 orientation x y z w, float64[9] covariance, float64
  angular_velocity x y z, float64[9], float64 linear_acceleration x y z, float64[9];
- std_msgs/Float32MultiArray: MultiArrayLayout (MultiArrayDimension[] dim: string
  label, uint32 size, uint32 stride; uint32 data_offset), float32[] data;
- sensor_msgs/LaserScan: Header, float32 angle_min, angle_max, angle_increment,
  time_increment, scan_time, range_min, range_max, float32[] ranges, float32[]
  intensities (the ranges are one numpy view of the buffer, not 720 Python floats);
- tf2_msgs/TFMessage: geometry_msgs/TransformStamped[]: Header, string child_frame_id,
  float64 translation x y z, float64 rotation x y z w.

Malformed input (truncated, a length beyond the buffer) raises :class:`RawMessageError`.
"""
import struct

import numpy as np

_U32 = struct.Struct("<I")
_HEADER = struct.Struct("<4I")            # seq, secs, nsecs, len(frame_id)
_POSE = struct.Struct("<7d")              # position x y z, orientation x y z w
_VEC3 = struct.Struct("<3d")
_QUAT = struct.Struct("<4d")
_COV36 = 36 * 8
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


def _string_end(buf, offset):
    """Offset after the string at ``offset`` (its uint32 length and bytes)."""
    (n,) = _U32.unpack_from(buf, offset)
    end = offset + 4 + n
    if end > len(buf):
        raise RawMessageError("a string of %d bytes runs past the message (%d bytes)"
                              % (n, len(buf)))
    return end


def read_header(buf, offset=0):
    """(secs, nsecs, frame_id str, offset after the header) of the Header at ``offset``."""
    try:
        _, secs, nsecs, n = _HEADER.unpack_from(buf, offset)
    except struct.error as err:
        raise RawMessageError("truncated header: %s" % err)
    start = offset + 16
    end = start + n
    if end > len(buf):
        raise RawMessageError("frame_id of %d bytes runs past the message (%d bytes)"
                              % (n, len(buf)))
    return secs, nsecs, bytes(buf[start:end]).decode("utf-8", "replace"), end


def stamp_of(buf):
    """Header stamp [s] of a message that starts with a std_msgs/Header."""
    try:
        _, secs, nsecs, _ = _HEADER.unpack_from(buf, 0)
    except struct.error as err:
        raise RawMessageError("truncated header: %s" % err)
    return secs + nsecs * 1e-9


class OdometryFields:
    """What :func:`read_odometry` reads: ``stamp`` [s], ``frame_id``, ``position``
    (x, y, z) [m], ``orientation`` (x, y, z, w), ``linear`` and ``angular`` twist
    (x, y, z) in the child frame [m/s], [rad/s]; ``twist`` False skips the twist
    (then both are None)."""

    __slots__ = ("stamp", "frame_id", "position", "orientation", "linear", "angular")


def read_odometry(buf, twist=True):
    """:class:`OdometryFields` of a serialised nav_msgs/Odometry (covariances not read)."""
    secs, nsecs, frame, offset = read_header(buf)
    out = OdometryFields()
    out.stamp, out.frame_id = secs + nsecs * 1e-9, frame
    try:
        offset = _string_end(buf, offset)            # child_frame_id
        pose = _POSE.unpack_from(buf, offset)
        out.position, out.orientation = pose[:3], pose[3:]
        if twist:
            offset += _POSE.size + _COV36
            out.linear = _VEC3.unpack_from(buf, offset)
            out.angular = _VEC3.unpack_from(buf, offset + 24)
        else:
            out.linear = out.angular = None
    except struct.error as err:
        raise RawMessageError("truncated Odometry: %s" % err)
    return out


def read_imu_orientation(buf):
    """(stamp [s], (x, y, z, w)) of a serialised sensor_msgs/Imu."""
    secs, nsecs, _, offset = read_header(buf)
    try:
        return secs + nsecs * 1e-9, _QUAT.unpack_from(buf, offset)
    except struct.error as err:
        raise RawMessageError("truncated Imu: %s" % err)


def read_float32_array(buf):
    """The data of a serialised std_msgs/Float32MultiArray as a read-only float32 array
    viewing ``buf`` (the layout is skipped)."""
    try:
        (ndim,) = _U32.unpack_from(buf, 0)
        offset = 4
        for _ in range(ndim):
            offset = _string_end(buf, offset) + 8    # label, size, stride
        offset += 4                                  # data_offset
        (count,) = _U32.unpack_from(buf, offset)
    except struct.error as err:
        raise RawMessageError("truncated Float32MultiArray: %s" % err)
    offset += 4
    if offset + 4 * count > len(buf):
        raise RawMessageError("%d values run past the message (%d bytes)" % (count, len(buf)))
    return np.frombuffer(buf, dtype="<f4", count=count, offset=offset)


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
