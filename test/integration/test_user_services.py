"""Integration (issue 17, items 1 and 4): the simulator's /cmd_vel, /gazebo/set_model_state,
/gazebo/reset_world, and the odometry's /odometry/reset_pose, on sim.launch + odometry.launch.

Bounds: a Twist's speed and yaw rate reached within 5 % (issue 2's motion tolerance, the
same as the wheel topics' test in test_sim.py); a teleport within 2 cm and 0.02 rad of the
asked pose (the robot settles on its wheels); the odometry's pose after reset_pose within
1 mm and 1 mrad of the pose given (it integrates 5 ms at rest at most before it is read).
"""
import math

import pytest
import rospy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from std_msgs.msg import Float32MultiArray
from std_srvs.srv import Empty

from apf_explorer.testing.probe import TopicLog, wait_sim, wait_until

MOTION_TOLERANCE = 0.05
BODY_TOLERANCE = 0.10       # [-] the body's v, w in a driving turn: the wheels slip
PLACE_TOLERANCE, PLACE_YAW_TOLERANCE = 0.02, 0.02   # [m], [rad]
ROBOT = "pioneer2dx_apf"       # urdf/robot.urdf.xacro's <robot name>


@pytest.fixture(scope="module")
def stack(ros_env, start_sim):
    # real time: this process publishes the commands (see test_sim.py's fixture)
    launch, wheels = start_sim("sim_user_services", real_time_factor="1")
    odom = ros_env.launch("odometry.launch", log_name="odometry_user_services.log")
    gt = TopicLog("/ground_truth/odom", Odometry, keep=False)
    od = TopicLog("/odom", Odometry, keep=False)
    cmd = rospy.Publisher("/cmd_vel", Twist, queue_size=1)
    wait_until(lambda: od.count > 0 and gt.count > 0 and cmd.get_num_connections() > 0,
               120, "/odom, /ground_truth/odom and a /cmd_vel subscriber")
    yield {"wheels": wheels, "gt": gt, "odom": od, "cmd": cmd}
    ros_env.terminate(odom)
    ros_env.terminate(launch)


def twist(v=0.0, w=0.0):
    msg = Twist()
    msg.linear.x, msg.angular.z = v, w
    return msg


def hold_twist(pub, msg, duration):
    """Publish ``msg`` every 20 ms of simulated time for ``duration`` s."""
    start = rospy.get_time()
    while rospy.get_time() < start + duration:
        pub.publish(msg)
        wait_sim(0.02, wall_timeout=20.0)


def yaw_of(msg):
    q = msg.pose.pose.orientation
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def at_rest(stack):
    stack["wheels"].send(0.0, 0.0)
    wait_sim(1.0)


def call(name, srv_type, *args, **kwargs):
    rospy.wait_for_service(name, timeout=30)
    return rospy.ServiceProxy(name, srv_type)(*args, **kwargs)


def test_cmd_vel_speed_and_yaw_rate_reached(stack):
    at_rest(stack)
    gt = stack["gt"]
    enc = TopicLog("/diff_wheels/vel", Float32MultiArray, keep=False)
    hold_twist(stack["cmd"], twist(0.4, 0.8), 2.0)      # 1 s to settle, then measure
    speeds, wheels = [], []
    start = rospy.get_time()
    while rospy.get_time() < start + 1.0:
        stack["cmd"].publish(twist(0.4, 0.8))
        speeds.append((gt.last.twist.twist.linear.x, gt.last.twist.twist.angular.z))
        wheels.append(tuple(enc.last.data))
        wait_sim(0.02)
    enc.unregister()
    v = sum(s[0] for s in speeds) / len(speeds)
    w = sum(s[1] for s in speeds) / len(speeds)
    left = sum(s[0] for s in wheels) / len(wheels)
    right = sum(s[1] for s in wheels) / len(wheels)
    # the wheels turn at the Twist's inverse kinematics (eqs. 44-45: r = 0.1 m, L = 0.4 m)
    assert left == pytest.approx((0.4 - 0.8 * 0.2) / 0.1, rel=MOTION_TOLERANCE), wheels[-5:]
    assert right == pytest.approx((0.4 + 0.8 * 0.2) / 0.1, rel=MOTION_TOLERANCE), wheels[-5:]
    # the body follows within the slip of a turn that drives forward (the caster drags)
    assert v == pytest.approx(0.4, rel=BODY_TOLERANCE), (v, w)
    assert w == pytest.approx(0.8, rel=BODY_TOLERANCE), (v, w)


def test_cmd_vel_stops_after_the_command_timeout(stack):
    hold_twist(stack["cmd"], twist(0.4), 1.0)
    assert stack["gt"].last.twist.twist.linear.x > 0.3
    wait_sim(1.5)                                      # timeout 0.5 s + the PID's 0.1 s
    assert abs(stack["gt"].last.twist.twist.linear.x) < 0.01


def test_a_non_finite_twist_is_dropped(stack):
    at_rest(stack)
    enc = TopicLog("/diff_wheels/vel", Float32MultiArray, keep=False)
    hold_twist(stack["cmd"], twist(float("nan"), 0.0), 1.0)
    hold_twist(stack["cmd"], twist(0.3, float("inf")), 1.0)
    assert max(abs(v) for v in enc.last.data) < 0.05
    assert abs(stack["gt"].last.twist.twist.linear.x) < 0.01
    enc.unregister()


def test_the_latest_of_cmd_vel_and_the_wheel_topics_wins(stack):
    gt = stack["gt"]
    enc = TopicLog("/diff_wheels/vel", Float32MultiArray, keep=False)

    def wheels_near(left, right):
        got = enc.last.data
        return (got[0] == pytest.approx(left, rel=MOTION_TOLERANCE, abs=0.05)
                and got[1] == pytest.approx(right, rel=MOTION_TOLERANCE, abs=0.05)), got
    hold_twist(stack["cmd"], twist(0.4), 1.0)
    assert gt.last.twist.twist.linear.x == pytest.approx(0.4, rel=MOTION_TOLERANCE)
    ok, got = wheels_near(4.0, 4.0)
    assert ok, got
    stack["wheels"].hold(-3.0, 3.0, 1.0)               # turn on the spot at 1.5 rad/s
    ok, got = wheels_near(-3.0, 3.0)                   # the wheel topics' command, not 4, 4
    assert ok, got
    assert gt.last.twist.twist.angular.z == pytest.approx(1.5, rel=MOTION_TOLERANCE)
    hold_twist(stack["cmd"], twist(0.0, -0.5), 1.0)    # and cmd_vel again: -/+ 0.5 * 0.2 / 0.1
    ok, got = wheels_near(1.0, -1.0)
    assert ok, got
    assert gt.last.twist.twist.angular.z == pytest.approx(-0.5, rel=MOTION_TOLERANCE)
    enc.unregister()
    at_rest(stack)


def _model_state(x, y, yaw, name=ROBOT):
    from apf_explorer.msg import ModelState
    st = ModelState(model_name=name)
    st.pose.position.x, st.pose.position.y = x, y
    st.pose.orientation.z, st.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return st


def test_set_model_state_moves_the_robot_and_odometry_follows_only_on_reset_pose(stack):
    from apf_explorer.srv import ResetPose, SetModelState
    at_rest(stack)
    gt, od = stack["gt"], stack["odom"]
    before_odom = (od.last.pose.pose.position.x, od.last.pose.pose.position.y)
    t0 = rospy.get_time()
    response = call("/gazebo/set_model_state", SetModelState, _model_state(2.0, 1.0, 1.0))
    assert response.success, response.status_message
    wait_sim(0.5)
    assert rospy.get_time() > t0                        # time goes on
    p = gt.last.pose.pose.position
    assert math.hypot(p.x - 2.0, p.y - 1.0) < PLACE_TOLERANCE
    assert yaw_of(gt.last) == pytest.approx(1.0, abs=PLACE_YAW_TOLERANCE)
    # the odometry has not seen the wheels move: it stays where it was
    q = od.last.pose.pose.position
    assert math.hypot(q.x - before_odom[0], q.y - before_odom[1]) < 0.01
    response = call("/odometry/reset_pose", ResetPose, x=2.0, y=1.0, yaw=1.0)
    assert response.success, response.status_message
    wait_sim(0.2)
    q = od.last.pose.pose.position
    assert (q.x, q.y) == pytest.approx((2.0, 1.0), abs=1e-3)
    assert yaw_of(od.last) == pytest.approx(1.0, abs=1e-3)
    # and it integrates on from there
    hold_twist(stack["cmd"], twist(0.4), 1.0)
    at_rest(stack)
    moved_gt = math.hypot(gt.last.pose.pose.position.x - 2.0, gt.last.pose.pose.position.y - 1.0)
    q = od.last.pose.pose.position
    assert math.hypot(q.x - gt.last.pose.pose.position.x,
                      q.y - gt.last.pose.pose.position.y) < 0.05 * moved_gt + PLACE_TOLERANCE


@pytest.mark.parametrize("state, match", [
    (_model_state(1.0, 1.0, 0.0, name="unit_box"), "no such model"),
    (_model_state(float("nan"), 1.0, 0.0), "not finite"),
])
def test_set_model_state_refuses_a_bad_request_and_moves_nothing(stack, state, match):
    from apf_explorer.srv import SetModelState
    gt = stack["gt"]
    before = gt.last.pose.pose.position
    before = (before.x, before.y)
    response = call("/gazebo/set_model_state", SetModelState, state)
    assert not response.success and match in response.status_message
    assert "\n" not in response.status_message
    wait_sim(0.2)
    p = gt.last.pose.pose.position
    assert math.hypot(p.x - before[0], p.y - before[1]) < 0.005


def test_a_tilted_pose_is_refused(stack):
    from apf_explorer.srv import SetModelState
    state = _model_state(1.0, 1.0, 0.0)
    state.pose.orientation.x, state.pose.orientation.w = math.sin(0.2), math.cos(0.2)
    response = call("/gazebo/set_model_state", SetModelState, state)
    assert not response.success and "tilted" in response.status_message


def test_reset_world_puts_the_robot_at_the_spawn_pose_without_resetting_time(stack):
    from apf_explorer.srv import SetModelState
    gt = stack["gt"]
    assert call("/gazebo/set_model_state", SetModelState, _model_state(-1.0, 1.5, 2.0)).success
    wait_sim(0.3)
    t0 = rospy.get_time()
    call("/gazebo/reset_world", Empty)
    wait_sim(0.3)
    assert rospy.get_time() > t0                        # reset_simulation would set it to 0
    p = gt.last.pose.pose.position
    assert math.hypot(p.x, p.y) < PLACE_TOLERANCE       # sim.launch's spawn pose: 0 0 0
    assert yaw_of(gt.last) == pytest.approx(0.0, abs=PLACE_YAW_TOLERANCE)
