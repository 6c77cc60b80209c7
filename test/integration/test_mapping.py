"""Integration: sim (rooms.world) + odometry (imu) + slam_gmapping while the robot drives
around the base; /map, /map_metadata, tf map -> odom, dynamic_map, ~entropy, map_saver,
agreement with the true geometry, and a simulation reset.

Bounds, in one place:
- OCCUPIED_PRECISION: share of the map's occupied cells within 0.1 m (2 cells) of a true
  obstacle. The lidar noise (sd 0.01 m) and the cell quantisation put correct wall cells
  within 0.05 m of the surface, so 0.1 m leaves room for about 1 degree of residual yaw
  error at 3 m; the benchmark's full route scores 100 %, a map registered 0.2 m off
  scores well under 60 % (bench/map_accuracy, odometry-only replays). 0.95 fails on any
  real misregistration and tolerates a few mixed cells at the cylinders' edges.
- AGREEMENT: issue 6's goal with imu odometry over the whole route (97 %).
"""
import math
import os
import subprocess
import time

from nav_msgs.msg import MapMetaData, OccupancyGrid
from nav_msgs.srv import GetMap
import numpy as np
import pytest
import rospy
from std_msgs.msg import Float64
from std_srvs.srv import Empty
import tf2_ros

from apf_explorer.mapping import mapfile
from apf_explorer.mapping.grid import LIDAR_HEIGHT, compare_with_truth, rasterize_footprints
from apf_explorer.testing.probe import TopicLog, WheelCommander, wait_sim, wait_until
from apf_explorer.worlds.derived import footprints_2d
from apf_explorer.worlds.sdf_reader import load_world

PKG = os.path.join(os.path.dirname(__file__), "..", "..")
WORLD = os.path.join(PKG, "worlds", "rooms.world")
OCCUPIED_PRECISION = 0.95
AGREEMENT = 0.97


def known(msg):
    return int((np.array(msg.data, np.int8) >= 0).sum())


@pytest.fixture(scope="module")
def mapping(ros_env):
    sim = ros_env.launch("sim.launch", log_name="sim_mapping.log", real_time_factor="0",
                         world=WORLD)
    wheels = WheelCommander()
    wait_until(lambda: sim.poll() is not None or (rospy.get_time() > 0.2 and wheels.connected()),
               120.0, "sim.launch to start (log %s)" % sim.log_path)
    assert sim.poll() is None, open(sim.log_path).read()[-3000:]
    odo = ros_env.launch("odometry.launch", log_name="odometry_mapping.log", odometry="imu")
    slam = ros_env.launch("mapping.launch", log_name="mapping.log")
    maps = TopicLog("/map", OccupancyGrid)
    entropy = TopicLog("/slam_gmapping/entropy", Float64)
    try:
        wait_until(lambda: maps.count > 0 or slam.poll() is not None, 90,
                   "the first /map (log %s)" % slam.log_path)
        assert slam.poll() is None, open(slam.log_path).read()[-3000:]
        first = maps.last
        # around the base: forward, turn left, forward, a full turn on the spot, back
        for left, right, seconds in ((4, 4, 2.5), (-2, 2, 1.6), (4, 4, 2.0), (-2, 2, 6.5),
                                     (2, -2, 1.6), (4, 4, 1.5)):
            wheels.hold(left, right, seconds)
        wheels.hold(0, 0, 3.0)        # > map_update_interval: the last changes are published
        yield {"env": ros_env, "maps": maps, "entropy": entropy, "first": first,
               "slam": slam}
    finally:
        maps.unregister()
        entropy.unregister()
        for proc in (slam, odo, sim):
            ros_env.terminate(proc)


def test_map_is_latched_with_the_right_metadata(mapping):
    late = TopicLog("/map", OccupancyGrid)            # subscribes after the publications
    meta = TopicLog("/map_metadata", MapMetaData)
    try:
        wait_until(lambda: late.count > 0 and meta.count > 0, 30, "latched /map, /map_metadata")
        msg = late.last
        assert msg.header.frame_id == "map"
        info = msg.info
        assert info.resolution == pytest.approx(0.05, rel=1e-6)
        assert (info.width, info.height) == (480, 480)              # 24 m at 5 cm
        assert (info.origin.position.x, info.origin.position.y) == pytest.approx((-12.0, -12.0))
        assert info.origin.orientation.w == 1.0
        assert len(msg.data) == info.width * info.height
        assert set(np.unique(np.array(msg.data, np.int8))) <= {-1, 0, 100}
        assert meta.last == info
    finally:
        late.unregister()
        meta.unregister()


def test_map_grows_while_driving(mapping):
    last = mapping["maps"].last
    assert mapping["maps"].count >= 3
    assert known(last) > known(mapping["first"]) + 5000
    assert last.header.stamp > mapping["first"].header.stamp


def test_map_to_odom_tf_exists(mapping):
    buf = tf2_ros.Buffer()
    listener = tf2_ros.TransformListener(buf)
    try:
        tf = buf.lookup_transform("map", "odom", rospy.Time(0), rospy.Duration(10.0))
        # stamped ahead of the clock by transform_publish_period, as slam_gmapping does
        assert abs(tf.header.stamp.to_sec() - rospy.get_time()) < 1.0
        t = tf.transform.translation
        assert math.hypot(t.x, t.y) < 0.3                     # imu odometry: a small correction
        if not buf.can_transform("map", "hokuyo", rospy.Time(0), rospy.Duration(5.0)):
            # rospy does not retry a subscriber connection whose TCPROS handshake failed
            # (seen once on a loaded machine: this listener never heard the odometry's
            # /tf); a second listener is a new subscription to every /tf publisher
            listener.unregister()
            buf = tf2_ros.Buffer()
            listener = tf2_ros.TransformListener(buf)
        buf.lookup_transform("map", "hokuyo", rospy.Time(0), rospy.Duration(10.0))
    finally:
        listener.unregister()


def test_dynamic_map_answers_with_the_map(mapping):
    rospy.wait_for_service("/dynamic_map", timeout=10)
    res = rospy.ServiceProxy("/dynamic_map", GetMap)()
    last = mapping["maps"].last
    assert res.map.info == last.info
    assert res.map.header.stamp == last.header.stamp
    assert tuple(res.map.data) == tuple(last.data)


def test_entropy_is_published(mapping):
    values = [m.data for m in mapping["entropy"].messages()]
    assert len(values) > 5 and all(math.isfinite(v) for v in values)


def test_map_agrees_with_the_world(mapping):
    msg = mapping["maps"].last
    info = msg.info
    occupancy = np.array(msg.data, np.int8).reshape(info.height, info.width)
    truth = rasterize_footprints(footprints_2d(load_world(WORLD)), info.origin.position.x,
                                 info.origin.position.y, info.resolution, info.width,
                                 info.height, zmin=LIDAR_HEIGHT, zmax=LIDAR_HEIGHT)
    within_2 = compare_with_truth(occupancy, truth, tolerance_cells=2)
    within_1 = compare_with_truth(occupancy, truth, tolerance_cells=1)
    assert within_2["occupied_cells"] > 300
    assert within_2["occupied_precision"] >= OCCUPIED_PRECISION, within_2
    assert within_1["agreement"] >= AGREEMENT, within_1


def test_map_saver_writes_the_three_files(mapping, tmp_path):
    name = str(tmp_path / "saved")
    proc = subprocess.run(["rosrun", "apf_explorer", "map_saver", "-f", name, "--timeout", "60"],
                          env=mapping["env"].env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for ext in (".pgm", ".yaml", ".png"):
        assert os.path.getsize(name + ext) > 0
    with open(name + ".pgm", "rb") as fh:
        assert fh.read(60).startswith(b"P5\n# CREATOR: map_saver.cpp 0.050 m/pix\n480 480\n255\n")
    loaded = mapfile.load_map(name + ".yaml")
    msg = mapping["maps"].last
    assert loaded.origin == pytest.approx((-12.0, -12.0, 0.0))
    assert (loaded.data.ravel() == np.array(msg.data, np.int8)).all()


def test_map_saver_times_out_naming_the_topic(mapping):
    start = time.monotonic()
    proc = subprocess.run(["rosrun", "apf_explorer", "map_saver", "-f", "/tmp/never",
                           "--timeout", "2", "map:=/no_map_here"], env=mapping["env"].env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "/no_map_here" in proc.stderr and "within 2 s" in proc.stderr
    assert time.monotonic() - start < 110        # it did give up (generous wall limit)
    assert not os.path.exists("/tmp/never.pgm")


def test_survives_simulated_time_jumping_back(mapping):
    maps = mapping["maps"]
    before = maps.last
    rospy.wait_for_service("/gazebo/reset_simulation", timeout=30)
    rospy.ServiceProxy("/gazebo/reset_simulation", Empty)()
    wait_until(lambda: rospy.get_time() < 1.0, 30, "simulated time to go back")
    # a new map from the first scan after the reset: a cleared map, stamped in the new time
    wait_until(lambda: maps.last.header.stamp < before.header.stamp, 60,
               "a /map after the reset (log %s)" % mapping["slam"].log_path)
    after = maps.last
    assert 0 < known(after) < known(before)
    WheelCommander().hold(-2, 2, 1.5)
    wait_sim(2.5)
    assert maps.last.header.stamp > after.header.stamp        # it goes on mapping
    buf = tf2_ros.Buffer()
    listener = tf2_ros.TransformListener(buf)
    try:
        tf = buf.lookup_transform("map", "odom", rospy.Time(0), rospy.Duration(10.0))
        assert tf.header.stamp.to_sec() < before.header.stamp.to_sec()
    finally:
        listener.unregister()
    assert mapping["slam"].poll() is None
