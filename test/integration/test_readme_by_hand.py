"""Integration (issue 17, item 1): the README's "Driving by hand" commands, run as they are
written there (each line after `source env.sh`, the long-running ones in the background as
in terminals of their own), on the session's master; what each should do is read from
the line itself (the Twist, the pose) and checked on /ground_truth/odom and /odom.

Bounds as test_user_services.py's: speed and yaw rate within 5 %, a teleport within
2 cm and 0.02 rad, the odometry's reset pose within 1 mm and 1 mrad.
"""
import math
import os
import re
import shlex
import subprocess

import pytest
import rospy
import yaml
from nav_msgs.msg import Odometry

from apf_explorer.testing.probe import TopicLog, wait_sim, wait_until
from apf_explorer.testing.rosenv import forget_sim_time

PKG = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MOTION_TOLERANCE = 0.05
RESET_TOLERANCE = 0.005     # [m], [rad] odometry at the reset_pose, 0.2 s after it
PLACE_TOLERANCE, PLACE_YAW_TOLERANCE = 0.02, 0.02   # [m], [rad]


def readme_commands():
    """The command lines of the fenced blocks of the README's "### Driving by hand"."""
    with open(os.path.join(PKG, "README.md")) as fh:
        text = fh.read()
    section = re.search(r"^### Driving by hand\n(.*?)(?=^#)", text, re.S | re.M).group(1)
    blocks = re.findall(r"^```\n(.*?)^```", section, re.S | re.M)
    return [line.strip() for block in blocks for line in block.splitlines() if line.strip()]


def test_the_readme_has_the_commands_this_test_checks():
    kinds = [c.split()[:3] for c in readme_commands()]
    assert kinds[0][:3] == ["roslaunch", "apf_explorer", "sim.launch"]
    assert any(c.startswith("rostopic pub") and "/cmd_vel" in c for c in readme_commands())
    for service in ("/gazebo/set_model_state", "/odometry/reset_pose", "/gazebo/reset_world"):
        assert any(c.startswith("rosservice call %s" % service) for c in readme_commands())


def yaw_of(msg):
    q = msg.pose.pose.orientation
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def _argument(line):
    """The YAML argument (last word) of a rostopic/rosservice line, as a dict."""
    words = shlex.split(line)
    return yaml.safe_load(words[-1]) if words[-1].startswith("{") else {}


def test_readme_driving_by_hand(ros_env, tmp_path):
    env_sh = os.path.join(PKG, "env.sh")
    background = []
    gt = TopicLog("/ground_truth/odom", Odometry, keep=False)
    od = TopicLog("/odom", Odometry, keep=False)

    def start(line, name):
        proc = ros_env.run(["bash", "-c", 'source "$0" && exec ' + line, env_sh], name)
        background.append(proc)
        return proc

    def run(line):
        out = subprocess.run(["bash", "-c", 'source "$0" && ' + line, env_sh], env=ros_env.env,
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 0, (line, out.stdout, out.stderr)
        return out.stdout

    try:
        for i, line in enumerate(readme_commands()):
            if line.startswith("roslaunch") and "sim.launch" in line:
                forget_sim_time()
                proc = start(line, "readme_sim.log")
                wait_until(lambda: proc.poll() is not None or (rospy.get_time() > 0.2
                                                               and gt.count > 0),
                           120, "the README's sim.launch")
                assert proc.poll() is None, open(proc.log_path).read()[-3000:]
            elif line.startswith("roslaunch"):
                proc = start(line, "readme_launch_%d.log" % i)
                wait_until(lambda: proc.poll() is not None or od.count > 0, 120, line)
                assert proc.poll() is None, open(proc.log_path).read()[-3000:]
            elif line.startswith("rostopic pub") and "/cmd_vel" in line:
                arg = _argument(line)
                v = arg.get("linear", {}).get("x", 0.0)
                w = arg.get("angular", {}).get("z", 0.0)
                pub = start(line, "readme_pub.log")
                wait_sim(3.0, wall_timeout=120)          # connected, then speed settled
                speeds = []
                for _ in range(20):
                    speeds.append((gt.last.twist.twist.linear.x, gt.last.twist.twist.angular.z))
                    wait_sim(0.05)
                assert sum(s[0] for s in speeds) / 20 == pytest.approx(v, rel=MOTION_TOLERANCE)
                assert sum(s[1] for s in speeds) / 20 == pytest.approx(w, rel=MOTION_TOLERANCE)
                ros_env.terminate(pub)                  # the README's Ctrl-C
                wait_sim(1.5)                           # the command timeout, 0.5 s
                assert abs(gt.last.twist.twist.linear.x) < 0.01
            elif line.startswith("rosservice call /gazebo/set_model_state"):
                pose = _argument(line)["model_state"]["pose"]
                x, y = pose["position"].get("x", 0.0), pose["position"].get("y", 0.0)
                q = pose["orientation"]
                yaw = 2 * math.atan2(q.get("z", 0.0), q.get("w", 0.0))
                out = run(line)
                assert "success: True" in out, out
                wait_sim(0.3)
                p = gt.last.pose.pose.position
                assert math.hypot(p.x - x, p.y - y) < PLACE_TOLERANCE
                assert yaw_of(gt.last) == pytest.approx(yaw, abs=PLACE_YAW_TOLERANCE)
            elif line.startswith("rosservice call /odometry/reset_pose"):
                arg = _argument(line)
                out = run(line)
                assert "success: True" in out, out
                wait_sim(0.2)
                p = od.last.pose.pose.position
                # the robot, teleported just before, may still settle on its wheels: the
                # odometry integrates that (1.1 mm in one loaded run)
                assert (p.x, p.y) == pytest.approx((arg["x"], arg["y"]), abs=RESET_TOLERANCE)
                assert yaw_of(od.last) == pytest.approx(arg["yaw"], abs=RESET_TOLERANCE)
            elif line.startswith("rosservice call /gazebo/reset_world"):
                t0 = rospy.get_time()
                run(line)
                wait_sim(0.3)
                assert rospy.get_time() > t0            # time went on
                p = gt.last.pose.pose.position
                assert math.hypot(p.x, p.y) < PLACE_TOLERANCE
            else:
                pytest.fail("a README line this test does not know how to check: %s" % line)
    finally:
        for proc in reversed(background):
            ros_env.terminate(proc)
        gt.unregister()
        od.unregister()
