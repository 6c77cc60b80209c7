"""Integration: sim + odometry headless (issue 3).

Drives a 2 x 2 m square with wheel commands, steering on /odom; with imu yaw the final
position error against /ground_truth/odom is under 0.05 m (issue 3's bound); /odom runs
at 200 Hz within 2 % of simulated time; the tf odom -> robot_footprint agrees with /odom.
"""
import math
import os

import pytest
import rospy
import tf2_ros
from nav_msgs.msg import Odometry

from apf_explorer.odometry.square import CCW
from apf_explorer.bench.square import SquareDriver, pose2d
from apf_explorer.testing.probe import TopicLog, rate_of, wait_sim, wait_until

FINAL_ERROR_BOUND = 0.05   # [m] issue 3, imu yaw, 2 x 2 m square
RATE_TOLERANCE = 0.02      # issue 3: /odom at 200 Hz within 2 %


@pytest.fixture(scope="module")
def sim_odometry(ros_env, start_sim):
    # real time: the loops' rates are asserted, so leave them the slack a real robot has
    # (as fast as possible, a loaded 2-core machine can starve the odometry process)
    sim, _ = start_sim("sim_odometry", real_time_factor="1", world=os.path.join(
        os.path.dirname(__file__), "..", "..", "worlds", "empty.world"))
    odom = ros_env.launch("odometry.launch", log_name="odometry_imu.log", odometry="imu")
    log = TopicLog("/odom", Odometry, keep=False)
    wait_until(lambda: log.count > 0 or odom.poll() is not None, 60, "/odom")
    assert odom.poll() is None, open(odom.log_path).read()[-2000:]
    log.unregister()
    yield
    ros_env.terminate(odom)
    ros_env.terminate(sim)


def test_odom_rate_frames_and_tf(sim_odometry):
    odom = TopicLog("/odom", Odometry)
    buffer = tf2_ros.Buffer(cache_time=rospy.Duration(10))
    listener = tf2_ros.TransformListener(buffer)
    wait_sim(1.0)
    odom.clear()
    wait_sim(3.0)
    msgs = odom.messages()
    assert rate_of([m.header.stamp.to_sec() for m in msgs]) == pytest.approx(200.0, rel=RATE_TOLERANCE)
    assert {(m.header.frame_id, m.child_frame_id) for m in msgs} == {("odom", "robot_footprint")}
    last = msgs[-5]
    tf = buffer.lookup_transform("odom", "robot_footprint", last.header.stamp, rospy.Duration(5))
    assert tf.transform.translation.x == pytest.approx(last.pose.pose.position.x, abs=1e-9)
    assert tf.transform.rotation.z == pytest.approx(last.pose.pose.orientation.z, abs=1e-9)
    listener.unregister()
    odom.unregister()


def test_square_final_error_with_imu_yaw(sim_odometry):
    driver = SquareDriver()
    driver.reset()
    driver.run(side=2.0, direction=CCW)
    ox, oy, _ = pose2d(driver.odom.last)
    tx, ty, _ = pose2d(driver.truth.last)
    assert math.hypot(tx, ty) < 0.5            # it did come back near the start...
    assert math.hypot(ox - tx, oy - ty) < FINAL_ERROR_BOUND   # ...and odometry knows where
    driver.odom.unregister()
    driver.truth.unregister()
