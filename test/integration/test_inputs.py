"""Integration, issue 15 item 4: a killed ArUco node stops the robot and ends the mission
aborted, naming the id list; never not_found.

The nodes of mission_core.launch plus the real ArUco node on the camera, started as
separate launches (simulator with lockstep, odometry, ArUco, navigation not required)
for marker 582, with max_stale_time shortened to MAX_STALE by a config:= overlay so
that the run is short. About KILL_AT s simulated into the mission the ArUco node's
process is SIGKILLed. Checked in simulated time: the wheel commands are zero from
within markers_stale_timeout + REACTION of the last id list on, /mission/status says
"stopped ... no /aruco_marker_publisher/markers_list", and the navigation node ends by
itself with the result aborted, its reason naming the topic, about MAX_STALE after the
last list. The simulator runs at real time here: the detector is stale only when its list
is older than markers_stale_timeout in simulated time and markers_stale_wall in wall time
(no lockstep holds the simulator for it), which at real time fall together.
"""
import json
import os
import signal

import rospy
import yaml
from std_msgs.msg import Float64, String, UInt32MultiArray

from apf_explorer.faults.graph import node_pid
from apf_explorer.testing.probe import TopicLog, wait_until

HERE = os.path.dirname(os.path.abspath(__file__))
CONFIG = os.path.join(HERE, '..', '..', 'config', 'navigation.yaml')
NAV = yaml.safe_load(open(CONFIG))
MARKERS = '/aruco_marker_publisher/markers_list'
LIMIT = NAV['markers_stale_timeout']   # [s] simulated
REACTION = 0.1            # [s] simulated: one planner / controller cycle and delivery,
                          # as issue 9's bound for /odom and /scan
MAX_STALE = 3.0           # [s] simulated: max_stale_time of this run (30 in the config)
KILL_AT = 4.0             # [s] simulated: the robot is driving toward room 1 by then
WALL_LIMIT = 300.0        # [s] wall-clock timeout only


def test_killed_aruco_node_stops_the_robot_and_aborts_naming_it(ros_env, tmp_path):
    config = tmp_path / 'overlay.yaml'       # the launch's config:= overlay (README)
    config.write_text(yaml.safe_dump({'mobile_navigation_node': {'max_stale_time': MAX_STALE}}))
    result_file = tmp_path / 'result.json'
    logs = {'left': TopicLog('/left_wheel_velocity_controller/command', Float64),
            'right': TopicLog('/right_wheel_velocity_controller/command', Float64),
            'ids': TopicLog(MARKERS, UInt32MultiArray),
            'status': TopicLog('/mission/status', String)}
    procs = {}
    try:
        # at real time: the detector's limit is simulated and wall time at once
        # (markers_stale_wall), so that the sim-time bounds below hold as they are
        procs['sim'] = ros_env.launch('sim.launch', log_name='inputs_sim.log',
                                      real_time_factor='1',
                                      lockstep_topics='[/odom, /navigation/setpoint]')
        procs['odometry'] = ros_env.launch('odometry.launch', log_name='inputs_odometry.log')
        procs['aruco'] = ros_env.launch('aruco.launch', log_name='inputs_aruco.log')
        nav = procs['navigation'] = ros_env.launch(
            'navigation.launch', log_name='inputs_navigation.log', marker_id='582',
            required='false', config=str(config), result_file=str(result_file))
        wait_until(lambda: rospy.get_time() >= KILL_AT or nav.poll() is not None, WALL_LIMIT,
                   "simulated time %.1f s (log %s)" % (KILL_AT, nav.log_path))
        assert nav.poll() is None, open(nav.log_path).read()[-3000:]
        assert logs['ids'].count > 0, "no id list before the kill"
        os.kill(node_pid('/aruco_marker_publisher', rospy.get_name()), signal.SIGKILL)
        wait_until(lambda: nav.poll() is not None, WALL_LIMIT,
                   "the navigation to end by itself (log %s)" % nav.log_path)
        log = open(nav.log_path).read()
    finally:
        for name in ('navigation', 'aruco', 'odometry', 'sim'):
            if name in procs:
                ros_env.terminate(procs[name])
        for item in logs.values():
            item.unregister()
    last_ids = logs['ids'].times()[-1]
    # the wheels: moving before, zero from within the limit (+ a cycle) of the last list on
    cmds = sorted([(t, 0, m.data) for t, m in logs['left'].items]
                  + [(t, 1, m.data) for t, m in logs['right'].items])
    before = [abs(v) for t, _, v in cmds if last_ids - 1.0 <= t < last_ids]
    assert before and max(before) > 0.1, "the robot was not driving when the node was killed"
    late = [(t, v) for t, _, v in cmds if t > last_ids + LIMIT + REACTION]
    assert late and all(v == 0.0 for _, v in late), [x for x in late if x[1] != 0.0][:5]
    early = [v for t, _, v in cmds if last_ids <= t < last_ids + LIMIT - REACTION]
    assert early and max(abs(v) for v in early) > 0.1, "stopped before the limit?"
    stopped = [(t, m.data) for t, m in logs['status'].items
               if m.data.startswith('stopped') and ('no %s' % MARKERS) in m.data]
    assert stopped, [m.data for m in logs['status'].messages()][-5:]
    result = json.loads(result_file.read_text())
    print("ArUco killed, last id list %.3f s: wheels zero from %.3f s; result %s: %s "
          "at %.1f s" % (last_ids, late[0][0], result['outcome'], result['reason'],
                         result['sim_time_s']))
    assert result['outcome'] == 'aborted', result
    assert result['reason'].startswith('no %s for' % MARKERS), result['reason']
    assert 'Traceback' not in log
