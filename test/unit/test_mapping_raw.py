"""The slam_gmapping node's raw message paths, without a master: rawmsg (LaserScan and
TFMessage read from their serialised bytes), tfcache (a tf buffer answering as tf2's
BufferCore does), the lazy scan path (a scan's ranges are read only when the mapper
processes it) and the map message written from the grid's bytes.

Oracles: genpy's own serialisation and deserialisation of the same messages, tf2's
BufferCore for the same transforms.
"""
import io
import math

import numpy as np
import pytest
import rospy
import tf2_py
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import OccupancyGrid
from sensor_msgs.msg import LaserScan
from tf2_msgs.msg import TFMessage

from apf_explorer import rawmsg
from apf_explorer.geometry import quaternion_yaw
from apf_explorer.mapping import node
from apf_explorer.mapping.grid import OccupancyGrid as Grid
from apf_explorer.mapping.matcher import Mapper
from apf_explorer.tfcache import ConnectivityError, ExtrapolationError, TfCache, TfLookupError


def serialised(msg):
    buff = io.BytesIO()
    msg.serialize(buff)
    return buff.getvalue()


def laser_scan(secs=12, nsecs=345000000, frame="hokuyo", n=720, seed=0):
    rng = np.random.default_rng(seed)
    msg = LaserScan()
    msg.header.seq, msg.header.stamp = 7, rospy.Time(secs, nsecs)
    msg.header.frame_id = frame
    msg.angle_min, msg.angle_max = -1.57, 1.57
    msg.angle_increment = 3.14 / (n - 1)
    msg.time_increment, msg.scan_time = 0.0, 0.025
    msg.range_min, msg.range_max = 0.1, 30.0
    ranges = rng.uniform(0.2, 12.0, n).astype(np.float32)
    ranges[::17] = np.inf
    msg.ranges = ranges.tolist()
    msg.intensities = [1.0, 2.0]
    return msg


def transform(parent, child, secs, nsecs, xyz, quat):
    t = TransformStamped()
    t.header.stamp = rospy.Time(secs, nsecs)
    t.header.frame_id, t.child_frame_id = parent, child
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = xyz
    (t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
     t.transform.rotation.w) = quat
    return t


def yaw_quat(yaw):
    return (0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))


# -- rawmsg ---------------------------------------------------------------------------

def test_raw_laser_scan_reads_what_genpy_wrote():
    msg = laser_scan()
    buf = serialised(msg)
    assert rawmsg.read_header(buf)[:3] == (12, 345000000, "hokuyo")
    scan = rawmsg.read_scan(buf)
    assert (scan.stamp_secs, scan.stamp_nsecs, scan.frame_id) == (12, 345000000, "hokuyo")
    for name in ("angle_min", "angle_max", "angle_increment", "range_min", "range_max"):
        assert getattr(scan, name) == pytest.approx(getattr(msg, name), rel=1e-6)
    assert scan.ranges.dtype == np.float32
    np.testing.assert_array_equal(scan.ranges, np.array(msg.ranges, np.float32))
    # and genpy agrees with the raw read of its own bytes
    back = LaserScan().deserialize(buf)
    np.testing.assert_array_equal(scan.ranges, np.array(back.ranges, np.float32))


def test_raw_laser_scan_refuses_truncated_bytes():
    buf = serialised(laser_scan())
    for cut in (3, 20, 60, len(buf) - 2890):
        with pytest.raises(rawmsg.RawMessageError):
            rawmsg.read_scan(buf[:cut])


def test_raw_tf_message_reads_every_transform_and_strips_the_slash():
    msg = TFMessage([transform("odom", "robot_footprint", 3, 5, (1.0, 2.0, 0.0),
                               yaw_quat(0.3)),
                     transform("/robot_footprint", "/base_link", 3, 6, (0.0, 0.0, 0.1),
                               (0.0, 0.0, 0.0, 1.0))])
    out = list(rawmsg.iter_transforms(serialised(msg)))
    assert [(p, c, s, n) for p, c, s, n, _ in out] == [("odom", "robot_footprint", 3, 5),
                                                      ("robot_footprint", "base_link", 3, 6)]
    assert out[0][4] == pytest.approx((1.0, 2.0, 0.0) + yaw_quat(0.3))
    with pytest.raises(rawmsg.RawMessageError):
        list(rawmsg.iter_transforms(serialised(msg)[:-10]))


# -- tfcache against tf2's BufferCore ---------------------------------------------------

def random_quat(rng):
    q = rng.normal(size=4)
    return tuple(q / np.linalg.norm(q))


def test_tfcache_agrees_with_tf2_on_a_tree_with_interpolation():
    """odom -> footprint (dynamic, 3-D rotations), footprint -> base_link -> laser and
    base_link -> wheel (static): every pair of frames, at stamps between the samples."""
    rng = np.random.default_rng(1)
    core = tf2_py.BufferCore(rospy.Duration(10.0))
    cache = TfCache(cache_time=10.0)
    samples = []
    for k in range(6):
        samples.append(transform("odom", "footprint", 1, k * 100000000,
                                 tuple(rng.normal(size=3)), random_quat(rng)))
    statics = [transform("footprint", "base_link", 0, 0, (0.1, 0.0, 0.05), random_quat(rng)),
               transform("base_link", "laser", 0, 0, (0.2, -0.1, 0.3), random_quat(rng)),
               transform("base_link", "wheel", 0, 0, (0.0, 0.2, 0.0), random_quat(rng))]
    for t in samples:
        core.set_transform(t, "test")
    for t in statics:
        core.set_transform_static(t, "test")
    cache.insert_message(rawmsg.iter_transforms(serialised(TFMessage(samples))))
    cache.insert_message(rawmsg.iter_transforms(serialised(TFMessage(statics))), static=True)
    frames = ["odom", "footprint", "base_link", "laser", "wheel"]
    for stamp in (rospy.Time(1, 100000000), rospy.Time(1, 250000000), rospy.Time(1, 437000000)):
        for target in frames:
            for source in frames:
                want = core.lookup_transform_core(target, source, stamp).transform
                (tx, ty, tz), q = cache.lookup(target, source, stamp.to_nsec())
                assert (tx, ty, tz) == pytest.approx(
                    (want.translation.x, want.translation.y, want.translation.z), abs=1e-9)
                r = want.rotation
                sign = 1.0 if np.dot(q, (r.x, r.y, r.z, r.w)) >= 0 else -1.0
                assert tuple(sign * np.array(q)) == pytest.approx((r.x, r.y, r.z, r.w),
                                                                  abs=1e-9)


def test_tfcache_errors_and_time_jumps():
    cache = TfCache()
    cache.insert("odom", "base", 1000, (0, 0, 0, 0, 0, 0, 1))
    cache.insert("odom", "base", 2000, (1, 0, 0, 0, 0, 0, 1))
    cache.insert("map", "other_root_child", 1500, (0, 0, 0, 0, 0, 0, 1))
    assert cache.lookup("odom", "base", 1500)[0] == pytest.approx((0.5, 0.0, 0.0))
    with pytest.raises(ExtrapolationError) as info:
        cache.lookup("odom", "base", 2001)              # the data is not there yet
    assert info.value.newest == 2000
    with pytest.raises(ExtrapolationError):
        cache.lookup("odom", "base", 999)
    with pytest.raises(ConnectivityError):
        cache.lookup("map", "base", 1500)
    with pytest.raises(TfLookupError):
        cache.lookup("odom", "nowhere", 1500)
    # waiting gives up after the timeout (of the clock given)
    ticks = iter(range(100))
    with pytest.raises(ExtrapolationError):
        cache.wait_lookup("odom", "base", 5000, 3, clock=lambda: next(ticks), poll=0.001)
    # ... and at once when the clock goes back (a reset): not until the new time line
    # reaches the old deadline (the mapper then missed the map of the new time line)
    times, calls = iter([6.6, 6.6, 0.05] + [0.1] * 1000), []

    def clock():
        calls.append(1)
        return next(times)
    with pytest.raises(ExtrapolationError):
        cache.wait_lookup("odom", "base", 5000, 0.5, clock=clock, poll=0.001)
    assert len(calls) == 3
    # simulated time jumped back: the edge starts a new history
    cache.insert("odom", "base", 10, (5, 0, 0, 0, 0, 0, 1))
    assert cache.lookup("odom", "base", 10)[0] == (5, 0, 0)
    with pytest.raises(ExtrapolationError):
        cache.lookup("odom", "base", 1500)
    # clear keeps the static edges only
    cache.insert("base", "laser", 0, (0.2, 0, 0, 0, 0, 0, 1), static=True)
    cache.clear()
    assert cache.lookup("base", "laser", 123456)[0] == (0.2, 0, 0)
    with pytest.raises(TfLookupError):
        cache.lookup("odom", "base", 10)


def test_tfcache_keeps_cache_time_of_history():
    cache = TfCache(cache_time=1.0)
    for k in range(400):                               # 4 s at 100 Hz
        cache.insert("odom", "base", k * 10000000, (k, 0, 0, 0, 0, 0, 1))
    assert cache.lookup("odom", "base", 399 * 10000000)[0][0] == 399
    with pytest.raises(ExtrapolationError):
        cache.lookup("odom", "base", 100 * 10000000)
    assert len(cache._edges["base"].stamps) <= 100 + 65


def test_quaternion_yaw_of_a_rotation_about_z():
    assert quaternion_yaw(yaw_quat(2.5)) == pytest.approx(2.5)


# -- the lazy scan path -------------------------------------------------------------

def test_mapper_due_accumulates_and_process_resets():
    mapper = Mapper(Grid(0.05, -6, -6, 6, 6), None, linear_update=1.0, angular_update=0.5)
    assert mapper.due(0.0, (0.0, 0.0, 0.0))            # the first scan always
    buf = serialised(laser_scan(n=90))
    scan = rawmsg.read_scan(buf)
    dirs = np.column_stack((np.cos(np.linspace(-1.57, 1.57, 90)),
                            np.sin(np.linspace(-1.57, 1.57, 90))))
    u = mapper.process(0.0, (0.0, 0.0, 0.0), scan.ranges, scan.range_min, scan.range_max,
                       np.zeros(2), dirs)
    assert u.processed and mapper.processed == 1
    # 0.25 m steps: due at the fourth (1.0 m summed), not before
    assert [mapper.due(0.1 * k, (0.25 * k, 0.0, 0.0)) for k in (1, 2, 3, 4)] == \
        [False, False, False, True]
    mapper.process(0.4, (1.0, 0.0, 0.0), scan.ranges, scan.range_min, scan.range_max,
                   np.zeros(2), dirs)
    assert not mapper.due(0.5, (1.0, 0.0, 0.3))
    assert mapper.due(0.6, (1.0, 0.0, -0.25))           # |0.3| + |0.55| turned
    assert mapper.processed == 2


class FakeNode(node.SlamGmapping):
    """The node's scan path without rospy's publishers and subscribers."""

    def __init__(self, cfg):           # noqa: super().__init__ would talk to a master
        self.cfg = cfg
        self.mapper = self.grid = None
        self.warn_period = 5.0
        import threading
        self._lock = threading.Lock()
        self._correction = (0.0, 0.0, 0.0)
        self._map_msg = self._last_map_stamp = self._last_scan_stamp = None
        self._published_version = None
        self._laser, self._laser_tf = {}, {}
        self.tf_cache = TfCache()
        self.read_scans = 0
        self.published = []

    def publish_map(self, stamp):
        self.published.append(self.build_map_msg(stamp))
        self._published_version = self.grid.version
        self._last_map_stamp = stamp


def test_only_processed_scans_have_their_ranges_read(monkeypatch):
    cfg = node.read_params(lambda name, default: {"~linearUpdate": 1.0,
                                                  "~angularUpdate": 0.5,
                                                  "~scan_matching": False}.get(name, default))
    fake = FakeNode(cfg)
    monkeypatch.setattr(rospy, "get_time", lambda: 0.0)
    monkeypatch.setattr(rospy, "is_shutdown", lambda: False)
    calls = []
    real_read_scan = rawmsg.read_scan
    monkeypatch.setattr(rawmsg, "read_scan", lambda buf: calls.append(1) or real_read_scan(buf))
    fake.tf_cache.insert("robot_footprint", "hokuyo", 0, (0.1, 0, 0.2, 0, 0, 0, 1),
                         static=True)
    # the robot drives 0.5 m/s along x; scans at 40 Hz for 5 s
    for k in range(201):
        fake.tf_cache.insert("odom", "robot_footprint", k * 25000000,
                             (0.0125 * k, 0, 0, 0, 0, 0, 1))
    for k in range(201):
        fake.on_scan_bytes(serialised(laser_scan(secs=0, nsecs=k * 25000000, n=90)))
    # the first scan, then one per metre: at 2.0 s and 4.0 s (2.5 m in 5 s)
    assert fake.mapper.processed == 3
    assert len(calls) == 3
    assert len(fake.published) >= 2
    # a scan whose stamp the odometry has not reached is dropped after the timeout
    warnings = []
    monkeypatch.setattr(rospy, "logwarn_throttle", lambda period, text: warnings.append(text))
    fake.cfg = dict(cfg, tf_timeout=0.0)
    fake.on_scan_bytes(serialised(laser_scan(secs=6, nsecs=0, n=90)))
    assert fake.mapper.processed == 3 and len(calls) == 3
    assert len(warnings) == 1 and "odometry pose at the scan's stamp 6.000" in warnings[0]


def test_map_message_bytes_are_occupancy_grids():
    grid = Grid(0.05, -1.0, -1.0, 1.0, 0.5)
    grid.integrate((0.0, 0.0), np.array([[0.7, 0.2], [-0.5, -0.6]]), np.array([True, False]))
    cfg = node.read_params(lambda name, default: default)
    fake = FakeNode(cfg)
    fake.grid = grid
    msg = fake.build_map_msg(rospy.Time(4, 5))
    back = OccupancyGrid().deserialize(serialised(msg))
    assert (back.info.width, back.info.height) == (grid.width, grid.height)
    assert back.header.frame_id == "map" and back.header.stamp == rospy.Time(4, 5)
    np.testing.assert_array_equal(np.array(back.data, np.int8),
                                  grid.occupancy().ravel())
    # the plain message for the service carries the same cells
    plain = msg.as_message()
    assert serialised(plain) == serialised(msg)
    assert msg.data == grid.occupancy().tobytes()   # the node's message is left intact
