"""Integration: with lockstep on /odom the simulator starts time once the odometry is
connected, holds time while the odometry node is stopped (SIGSTOP), and /odom keeps
200 Hz in simulated time even as fast as possible."""
import os
import signal
import subprocess
import time

import pytest
import rospy
from nav_msgs.msg import Odometry

from apf_explorer.testing.probe import TopicLog, WheelCommander, rate_of, wait_sim, wait_until

EMPTY = os.path.join(os.path.dirname(__file__), "..", "..", "worlds", "empty.world")
SLACK = 0.02  # [s] config/sim.yaml lockstep_slack


def child_pid(parent, name):
    out = subprocess.run(["pgrep", "-P", str(parent), "-f", "__name:=%s" % name],
                         capture_output=True, text=True).stdout.split()
    return int(out[0]) if out else None


def test_lockstep_holds_time_for_a_stopped_node(ros_env):
    odom = TopicLog("/odom", Odometry)
    sim = ros_env.launch("sim.launch", log_name="sim_lockstep.log", real_time_factor="0",
                         world=EMPTY, lockstep_topics="[/odom]")
    odom_launch = ros_env.launch("odometry.launch", log_name="odometry_lockstep.log")
    wheels = WheelCommander()
    try:
        wait_until(lambda: odom.count > 10 or sim.poll() is not None, 60, "/odom")
        assert sim.poll() is None, open(sim.log_path).read()[-3000:]
        # time started at once: the odometry was connected, the barrier did not time out
        log = open(sim.log_path).read()
        assert "every node connected after" in log and "starting time after" not in log
        assert odom.stamps()[0] <= 0.1, odom.stamps()[:3]    # it saw time from its start
        odom.clear()
        wheels.hold(3.0, 3.0, 2.0)          # as fast as possible, driving
        stamps = odom.stamps()
        assert rate_of(stamps) == pytest.approx(200.0, rel=0.02)
        pid = child_pid(odom_launch.pid, "odometry")
        assert pid is not None
        os.kill(pid, signal.SIGSTOP)
        try:
            time.sleep(0.3)
            t0 = rospy.get_time()
            time.sleep(1.0)                 # a whole wall second with the odometry frozen
            assert rospy.get_time() - t0 <= SLACK + 0.01
        finally:
            os.kill(pid, signal.SIGCONT)
        wait_sim(0.5)                       # and time runs again
        odom.unregister()
    finally:
        ros_env.terminate(odom_launch)
        ros_env.terminate(sim)
