"""Integration: sim.launch headless; topics, rates, wheel actuation, camera, services.

Bounds from the foundation issue: rates within 5 % in simulated time; 5 rad/s on both
wheels for 4 s moves 2.0 m within 5 %; opposite wheel speeds turn at r (wr - wl) / d
within 5 %; a camera frame 1.5 m in front of marker 582 decodes as 582.
"""
import math
import subprocess

import numpy as np
import pytest
import rospy
from nav_msgs.msg import Odometry
from sensor_msgs.msg import CameraInfo, Image, Imu, JointState, LaserScan
from std_msgs.msg import Float32MultiArray, Float64, UInt32
from std_srvs.srv import Empty
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from apf_explorer.geometry import quaternion_yaw
from apf_explorer.testing.probe import PausedSpan, TopicLog, wait_sim, wait_until

RATE_TOLERANCE = 0.05   # issue 2: each topic's rate within 5 % of nominal (simulated time)
MOTION_TOLERANCE = 0.05  # issue 2: displacement and yaw rate within 5 %
WHEEL_RADIUS, WHEEL_SEPARATION = 0.1, 0.4


@pytest.fixture(scope="module")
def sim(ros_env, start_sim):
    # at real time: this process drives the wheels by hand (WheelCommander.hold, every
    # 10 ms of wall time), and a stall of it that a sim several times faster than real
    # time turns into more than the simulator's command_timeout (0.5 s simulated) would
    # stop the wheels mid-drive (seen: 1.86 m of 2.0)
    launch, wheels = start_sim("sim_rooms", real_time_factor="1")
    yield wheels
    ros_env.terminate(launch)


def reset_sim():
    rospy.wait_for_service("/gazebo/reset_simulation", timeout=30)
    rospy.ServiceProxy("/gazebo/reset_simulation", Empty)()
    wait_until(lambda: rospy.get_time() < 0.5, 30, "simulated time to go back after reset")


def yaw_of(msg):
    q = msg.pose.pose.orientation
    return quaternion_yaw((q.x, q.y, q.z, q.w))


TOPICS = [  # topic, type, frame, nominal rate [Hz]
    ("/scan", LaserScan, "hokuyo", 40.0),
    ("/imu", Imu, "imu", 150.0),
    ("/joint_states", JointState, None, 50.0),
    ("/ground_truth/odom", Odometry, "map", 100.0),
    ("/camera/rgb/image_raw", Image, "camera_link_optical", 10.0),
    ("/camera/rgb/camera_info", CameraInfo, "camera_link_optical", 10.0),
    ("/camera/depth/image_raw", Image, "camera_link_optical", 10.0),
]


def test_topics_types_frames_rates(sim):
    logs = {t: TopicLog(t, kind) for t, kind, _, _ in TOPICS}
    enc = TopicLog("/diff_wheels/vel", Float32MultiArray, keep=False)
    wait_until(lambda: all(l.count > 0 for l in logs.values()) and enc.count, 60,
               "every sensor topic")
    for log in list(logs.values()) + [enc]:
        log.clear()
    wait_sim(3.0)
    for topic, kind, frame, nominal in TOPICS:
        msgs = logs[topic].messages()
        assert msgs, topic
        if frame is not None:
            assert {m.header.frame_id for m in msgs} == {frame}, topic
        # the producer's period is the median interval between header stamps: this
        # process, lagging a sim that runs several times faster than real time, may
        # miss a message of a queued publisher (a gap of two periods), which the mean
        # rate (rate_of) would count against the sim; no interval may be much shorter
        stamps = np.asarray(logs[topic].stamps())
        intervals = np.diff(stamps)
        assert len(intervals) >= 10, topic
        rate = 1.0 / float(np.median(intervals))
        assert rate == pytest.approx(nominal, rel=RATE_TOLERANCE), topic
        assert intervals.min() > 0.5 / nominal, topic
    assert len(enc.last.data) == 2
    scan = logs["/scan"].last
    assert len(scan.ranges) == 720
    assert scan.angle_min == pytest.approx(-1.57) and scan.angle_max == pytest.approx(1.57)
    assert (scan.range_min, scan.range_max) == (pytest.approx(0.1), pytest.approx(30.0))
    img = logs["/camera/rgb/image_raw"].last
    assert (img.width, img.height, img.encoding) == (640, 480, "rgb8")
    depth = logs["/camera/depth/image_raw"].last
    assert depth.encoding == "32FC1"
    info = logs["/camera/rgb/camera_info"].last
    assert 2 * math.atan(info.width / 2 / info.K[0]) == pytest.approx(1.047, abs=1e-3)
    imu = logs["/imu"].last
    assert imu.linear_acceleration.z == pytest.approx(9.81, abs=0.2)  # specific force at rest
    js = logs["/joint_states"].last
    assert list(js.name) == ["left_wheel_hinge", "right_wheel_hinge"]
    for log in list(logs.values()) + [enc]:
        log.unregister()


# /diff_wheels/vel at 200 Hz: test/rostest/sim_topics.test (hztest), run by test_rostest.py


def test_world_markers_contacts_rtf_and_static_tf(sim):
    markers = TopicLog("/sim/world_markers", MarkerArray)
    contacts = TopicLog("/sim/contacts", UInt32)
    rtf = TopicLog("/sim/real_time_factor", Float64)
    tf_static = TopicLog("/tf_static", TFMessage)
    wait_until(lambda: markers.count and contacts.count and rtf.count and tf_static.count, 60,
               "world markers, contacts, real-time factor and /tf_static")
    texts = {m.text for m in markers.last.markers if m.text}
    assert {"582", "26", "8"} <= {t.split()[-1] for t in texts} or {"582", "26", "8"} <= texts
    assert len(markers.last.markers) >= 17 + 3 + 3
    assert contacts.last.data == 0
    assert rtf.last.data > 0
    children = {t.child_frame_id for m in tf_static.messages() for t in m.transforms}
    assert {"chassis", "camera", "camera_link_optical", "hokuyo"} <= children


def test_straight_drive_displacement(sim):
    reset_sim()
    gt = TopicLog("/ground_truth/odom", Odometry)
    wait_until(lambda: gt.count > 0, 30, "ground truth")
    start = gt.last.pose.pose.position
    sim.hold(5.0, 5.0, 4.0)
    sim.hold(0.0, 0.0, 1.0)          # let it come to rest before measuring
    end = gt.last.pose.pose.position
    displacement = math.hypot(end.x - start.x, end.y - start.y)
    # v = r w = 0.5 m/s for 4 s (eq. 1)
    assert displacement == pytest.approx(2.0, rel=MOTION_TOLERANCE)
    gt.unregister()


def test_turn_in_place_yaw_rate(sim):
    reset_sim()
    gt = TopicLog("/ground_truth/odom", Odometry)
    wl, wr = -2.0, 2.0
    sim.hold(wl, wr, 1.0)            # spin up (PID time constant ~0.1 s)
    gt.clear()
    sim.hold(wl, wr, 2.0)
    msgs = gt.messages()
    yaws = np.unwrap([yaw_of(m) for m in msgs])
    stamps = [m.header.stamp.to_sec() for m in msgs]
    rate = (yaws[-1] - yaws[0]) / (stamps[-1] - stamps[0])
    expected = WHEEL_RADIUS * (wr - wl) / WHEEL_SEPARATION  # eq. 2
    assert rate == pytest.approx(expected, rel=MOTION_TOLERANCE)
    sim.hold(0.0, 0.0, 0.5)
    gt.unregister()


def test_non_finite_command_is_dropped(sim):
    reset_sim()
    gt = TopicLog("/ground_truth/odom", Odometry)
    sim.hold(float("nan"), float("inf"), 0.5)
    p = gt.last.pose.pose.position
    assert math.isfinite(p.x) and math.hypot(p.x, p.y) < 0.01
    gt.unregister()


COMMAND_TIMEOUT = 0.5    # [s] simulated: config/sim.yaml's command_timeout (diff_drive_controller's)
SPIN_DOWN = 0.3          # [s] simulated: 5 rad/s to below 1 rad/s once the wheel is commanded 0
                         # (the wheel PID at its torque limit takes ~0.1 s) plus the test
                         # clock's lag behind the simulator's


def _wheel_speeds(log, t0):
    """[(stamp, max |wheel speed|)] of /joint_states from t0 on."""
    return [(m.header.stamp.to_sec(), max(abs(v) for v in m.velocity))
            for m in log.messages() if m.header.stamp.to_sec() >= t0]


@pytest.mark.parametrize("after", ["silence", "nan"])
def test_silent_or_nan_commands_stop_the_wheels_after_the_timeout(sim, after):
    """Issue 15: no finite command for command_timeout sets the wheels to 0."""
    reset_sim()
    js = TopicLog("/joint_states", JointState)
    sim.hold(5.0, 5.0, 1.0)
    t_last = rospy.get_time()               # the last finite command (test's clock)
    if after == "nan":
        sim.hold(float("nan"), float("nan"), COMMAND_TIMEOUT + SPIN_DOWN + 0.5)
    else:
        wait_sim(COMMAND_TIMEOUT + SPIN_DOWN + 0.5)
    speeds = _wheel_speeds(js, t_last)
    js.unregister()
    # still driving just before the timeout (the last command holds until then) ...
    before = [v for t, v in speeds if t <= t_last + COMMAND_TIMEOUT - 0.05]
    assert before and min(before) > 4.0, before[-5:]
    # ... stopped just after it
    after_t = [v for t, v in speeds if t >= t_last + COMMAND_TIMEOUT + SPIN_DOWN]
    assert after_t and max(after_t) < 1.0, after_t[:5]


def test_reset_and_pause(sim):
    sim.hold(5.0, 5.0, 1.0)
    reset_sim()
    gt = TopicLog("/ground_truth/odom", Odometry)
    wait_until(lambda: gt.count > 2, 30, "ground truth after reset")
    p = gt.last.pose.pose.position
    assert math.hypot(p.x, p.y) < 0.01
    rospy.ServiceProxy("/gazebo/pause_physics", Empty)()
    t0 = rospy.get_time()
    rospy.rostime.wallsleep(0.5)
    assert rospy.get_time() == pytest.approx(t0, abs=0.01)
    rospy.ServiceProxy("/gazebo/unpause_physics", Empty)()
    wait_until(lambda: rospy.get_time() > t0 + 0.1, 30, "time to run after unpause")
    gt.unregister()
