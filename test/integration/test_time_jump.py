"""Integration: simulated time jumping back (/gazebo/reset_simulation) in the middle of a
mission: every node recovers instead of hanging (issue 9, "Faults").

The nodes of mission.launch are started as separate launches (simulator with lockstep,
odometry, mapping, ArUco on the camera, navigation not required, path_publisher and the
supervisor), so that the navigation ending does not take the others down and each can
be checked on the new time line. About 6 s simulated into the mission for marker 8 the
test resets the simulation, then checks in simulated time that

- the odometry publishes /odom again with stamps of the new time line, at 200 Hz;
- the mapping node publishes a new /map and tf map -> odom stamped on the new time line
  (its tf buffer and map are reset: the map starts again, see mapping/node.py);
- the ArUco node keeps processing images (markers_list messages after the reset);
- path_publisher's odometry path restarts (poses of the new time line only);
- the navigation node ends cleanly: result "aborted" naming the time jump, with the old
  time line's mission time (positive, not beyond the moment of the reset), exit status 1
  (roslaunch's "process has died [... exit code 1" line: the node is not required
  here), within a wall-clock limit (no thread left waiting on simulated time), and the
  supervisor, seeing it gone, writes result.json "aborted" and exits;
- no node printed a traceback, and all the others are still running.
"""
import json
import re

import rospy
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String, UInt32MultiArray
from std_srvs.srv import Empty
from tf2_msgs.msg import TFMessage

from apf_explorer.testing.probe import TopicLog, rate_of, wait_until

RESET_AT = 6.0           # [s simulated] when the test resets the simulation
AFTER = 3.0              # [s simulated] observed on the new time line
WALL_LIMIT = 600.0       # [s] wall-clock timeouts only (loaded machine)
# [s simulated] simulated time the simulator may still run between this process reading
# the clock and the reset taking effect (a service call of well under 0.3 s wall at a
# real-time factor below 2 on this 2-core machine)
CALL_MARGIN = 0.5
ODOM_RATE = 200.0        # [Hz] config/odometry.yaml


def _stamps_after(log, wall_mark_index):
    return [m.header.stamp.to_sec() for m in log.messages()[wall_mark_index:]]


def test_reset_simulation_mid_mission_every_node_recovers(ros_env, tmp_path):
    run_dir = tmp_path / 'run'
    nav_result = str(tmp_path / 'navigation_result.json')
    logs = {'odom': TopicLog('/odom', Odometry), 'scan': TopicLog('/scan', LaserScan),
            'map': TopicLog('/map', OccupancyGrid), 'tf': TopicLog('/tf', TFMessage),
            'ids': TopicLog('/aruco_marker_publisher/markers_list', UInt32MultiArray),
            'path': TopicLog('/paths/odom', Path), 'status': TopicLog('/mission/status', String)}
    procs = {}
    try:
        procs['sim'] = ros_env.launch('sim.launch', log_name='jump_sim.log', real_time_factor='0',
                                      lockstep_topics='[/odom, /navigation/setpoint]')
        procs['odometry'] = ros_env.launch('odometry.launch', log_name='jump_odometry.log')
        procs['mapping'] = ros_env.launch('mapping.launch', log_name='jump_mapping.log')
        procs['aruco'] = ros_env.launch('aruco.launch', log_name='jump_aruco.log')
        procs['paths'] = ros_env.run(['rosrun', 'apf_explorer', 'path_publisher'],
                                     'jump_paths.log')
        procs['supervisor'] = ros_env.run(
            ['rosrun', 'apf_explorer', 'mission_supervisor', '_run_dir:=' + str(run_dir)],
            'jump_supervisor.log')
        procs['navigation'] = ros_env.launch('navigation.launch', log_name='jump_navigation.log',
                                             marker_id='8', required='false',
                                             result_file=nav_result)
        # on this run's /odom stamps, not rospy.get_time(): until this simulator's first
        # /clock, this process's time is where the previous test module's simulator left it
        wait_until(lambda: (logs['odom'].last is not None
                            and logs['odom'].last.header.stamp.to_sec() >= RESET_AT)
                   or any(p.poll() is not None for p in procs.values()),
                   WALL_LIMIT, "%.1f s of simulated time" % RESET_AT)
        assert all(p.poll() is None for p in procs.values()), \
            {k: p.log_path for k, p in procs.items() if p.poll() is not None}
        assert logs['map'].count and logs['path'].count and logs['ids'].count, \
            {k: l.count for k, l in logs.items()}
        assert any(m.data.startswith(('transit', 'explore')) for m in logs['status'].messages())
        before = rospy.get_time()
        marks = {k: len(l.items) for k, l in logs.items()}
        rospy.wait_for_service('/gazebo/reset_simulation', timeout=30)
        reset = rospy.ServiceProxy('/gazebo/reset_simulation', Empty)
        t_call = rospy.get_time()          # just before the call: the old line's end is near
        reset()
        wait_until(lambda: rospy.get_time() < before, 60, "simulated time to go back")
        print("reset at %.3f s simulated" % before)
        wait_until(lambda: rospy.get_time() >= AFTER, WALL_LIMIT,
                   "%.1f s simulated on the new time line" % AFTER)

        # odometry: the new time line, at its rate
        stamps = [s for s in _stamps_after(logs['odom'], marks['odom']) if s < before - 1.0]
        assert stamps and stamps[0] < 0.5 and stamps == sorted(stamps), stamps[:5]
        assert rate_of(stamps) > 0.9 * ODOM_RATE, rate_of(stamps)
        # mapping: a new map and map -> odom on the new time line
        maps = [m for m in logs['map'].messages()[marks['map']:]
                if m.header.stamp.to_sec() < before - 1.0]
        assert maps, "no /map on the new time line"
        map_odom = [t.header.stamp.to_sec() for msg in logs['tf'].messages()[marks['tf']:]
                    for t in msg.transforms if t.child_frame_id == 'odom']
        fresh = [s for s in map_odom if s < before - 1.0]
        assert fresh and max(fresh) > AFTER - 0.5, (map_odom[:3], map_odom[-3:])
        # ArUco: still processing images
        assert len(logs['ids'].items) > marks['ids'] + 5
        # path_publisher: the odometry path restarted
        paths = [m for m in logs['path'].messages()[marks['path']:]
                 if m.poses and m.poses[-1].header.stamp.to_sec() < before - 1.0]
        assert paths and all(p.header.stamp.to_sec() < before for p in paths[-1].poses)
        # navigation ends cleanly (no hang), the supervisor after it
        nav = procs['navigation']
        wait_until(lambda: nav.poll() is not None, WALL_LIMIT, "the navigation launch to end")
        result = json.load(open(nav_result))
        print("navigation: %s: %s" % (result['outcome'], result.get('reason')))
        assert result['outcome'] == 'aborted' and 'backwards' in result['reason'], result
        # the mission's time is the old time line's: positive, and it ended with that
        # line (at most the time of the call, plus what ran while the call travelled)
        assert 0.0 < result['sim_time_s'] <= t_call + CALL_MARGIN, (t_call, result)
        nav_log = open(nav.log_path).read()
        assert re.search(r"\[mobile_navigation_node-\d+\] process has died \[pid \d+, "
                         r"exit code 1,", nav_log), nav_log[-2000:]
        sup = procs['supervisor']
        wait_until(lambda: sup.poll() is not None, WALL_LIMIT, "the supervisor to end")
        final = json.loads((run_dir / 'result.json').read_text())
        assert final['outcome'] == 'aborted', final
        # the others are still running, and nobody printed a traceback
        for name in ('sim', 'odometry', 'mapping', 'aruco', 'paths'):
            assert procs[name].poll() is None, (name, procs[name].log_path)
        for name, proc in procs.items():
            text = open(proc.log_path).read()
            assert 'Traceback' not in text, (name, text[-2000:])
    finally:
        for proc in reversed(list(procs.values())):
            ros_env.terminate(proc)
        for log in logs.values():
            log.unregister()
