"""Integration: the navigation node on the simulator (headless, as fast as possible).

- A short mission, id 582 (room 1, then home), through mission_core.launch with the
  marker TEST DOUBLE of marker_double.py standing in for the ArUco node (it reads ids
  from ground truth + marker geometry; nothing renders the camera). It must read 582 in
  room 1, come back to the base (ground truth within 0.5 m of the origin) with
  /sim/contacts at 0, stop, write its result and end the launch.
  It also shows /navigation/setpoint, /navigation/markers, /navigation/odom_path, one
  /navigation/scan_to_command_latency per tracked wheel command and its result on
  /mission/result, and never reports a stale-input stop.
- Bad marker ids (abc, -1, 5000, unset without a terminal) and an unknown profile: one
  line on stderr, exit status 2, no wheel command ever published; profile:=report
  through navigation.launch gives the report's exact gains.

Bounds: the issue's 0.5 m at base and zero contacts; the simulated-time limit is
generous (the mission takes about 60 s simulated; 150 s allowed). Wall-clock numbers
are only timeouts.
"""
import json
import os

import pytest
import rospy
import yaml
from nav_msgs.msg import Odometry, Path
from std_msgs.msg import Float64, String, UInt32
from visualization_msgs.msg import MarkerArray

from apf_explorer.testing.probe import TopicLog, rate_of, wait_until

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, '..', '..')
CONFIG = os.path.join(ROOT, 'config', 'navigation.yaml')
WORLD = os.path.join(ROOT, 'worlds', 'rooms.world')
DOUBLE = os.path.join(HERE, 'marker_double.py')
NODE = '/mobile_navigation_node'

BASE_TOLERANCE = 0.5       # [m] issue 5: ground truth within 0.5 m of the origin at the end
MISSION_SIM_LIMIT = 150.0  # [s] simulated; measured ~60 s for 582
WALL_LIMIT = 600.0         # [s] wall-clock timeout only (loaded 2-core machine)
LATENCY_MEDIAN_LIMIT = 0.06  # [s] simulated: scan 25 ms + planner 10 ms + controller 10 ms
SIM_CONFIG = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..', 'config',
                          'sim.yaml')


def _clock_skew():
    """[s] the most a scan's stamp can be ahead of the navigation's clock when it sends the
    command made from it (the latency's lowest value). The simulator publishes at a /clock
    tick t once every lockstep topic is within ``lockstep_slack`` of t less the finest tick
    (sim/node.py); the lockstep topic is the controller's setpoint, and the setpoint the
    simulator knew was at least one controller period before the cycle that sends the
    command. So a scan at most slack + finest tick - controller period ahead of it
    (0.02 + 0.005 - 0.01 = 0.015 s with the defaults; one CI run measured exactly that)."""
    sim = yaml.safe_load(open(SIM_CONFIG))
    nav = yaml.safe_load(open(os.path.join(os.path.dirname(SIM_CONFIG), 'navigation.yaml')))
    finest = 1.0 / max(sim['clock_rate'], sim['coarse_clock_rate'], sim['fine_clock_rate'])
    return sim['lockstep_slack'] + finest - 1.0 / nav['controller_rate']


CLOCK_SKEW = _clock_skew()


@pytest.fixture
def wheel_logs(ros_env):
    logs = [TopicLog('/left_wheel_velocity_controller/command', Float64),
            TopicLog('/right_wheel_velocity_controller/command', Float64)]
    yield logs
    for log in logs:
        log.unregister()


def run_node(env, name, marker_id):
    """Run the node executable directly with config/navigation.yaml loaded and the world
    navigation.launch gives it (its mission file: the rooms and the base)."""
    rospy.set_param(NODE, dict(yaml.safe_load(open(CONFIG)), world=WORLD))
    if marker_id is None:
        if rospy.has_param(NODE + '/marker_id'):
            rospy.delete_param(NODE + '/marker_id')
    else:
        rospy.set_param(NODE + '/marker_id', marker_id)
    proc = env.run(['rosrun', 'apf_explorer', 'navigation', '__name:=mobile_navigation_node'],
                   name + '.log')
    wait_until(lambda: proc.poll() is not None, 90.0, "the node to exit (%s)" % proc.log_path)
    return proc.returncode, open(proc.log_path).read()


@pytest.mark.parametrize("marker_id, why", [
    ('abc', 'not an integer'),
    ('-1', 'out of range'),       # as launch/navigation.launch passes it (type="str")
    (-1, 'out of range'),         # as a YAML integer
    ('5000', 'out of range'),
    (None, 'not a terminal'),     # unset, stdin is /dev/null
])
def test_bad_marker_id_one_line_error_before_moving(ros_env, wheel_logs, marker_id, why):
    status, log = run_node(ros_env, 'nav_bad_%s_%s' % (type(marker_id).__name__, marker_id),
                           marker_id)
    lines = [l for l in log.splitlines() if l.strip()]
    assert status == 2, log
    assert len(lines) == 1, log
    assert lines[0].startswith('navigation: error: ') and why in lines[0], log
    assert 'marker_id' in lines[0] and '0..1023' in lines[0]
    assert all(w.count == 0 for w in wheel_logs)


@pytest.mark.parametrize("args, expected", [
    (dict(marker_id='abc'), ["~marker_id='abc'", '0..1023']),
    (dict(marker_id='8', profile='fast'), ["~profile='fast'", "'default', 'report'"]),
])
def test_bad_marker_id_or_profile_through_the_launch_file_ends_it(ros_env, wheel_logs, args,
                                                                  expected):
    launch = ros_env.launch('navigation.launch', log_name='nav_launch_%s.log'
                            % '_'.join(args.values()), **args)
    wait_until(lambda: launch.poll() is not None, 90.0,
               "navigation.launch to end (log %s)" % launch.log_path)
    log = open(launch.log_path).read()
    errors = [l for l in log.splitlines() if 'navigation: error:' in l]
    assert len(errors) == 1 and all(e in errors[0] for e in expected), log
    assert 'exit code 2' in log and 'Traceback' not in log
    assert all(l.count == 0 for l in wheel_logs)


def launch_params(*argv):
    """The parameter server navigation.launch would set up, as a get_param."""
    import roslaunch.config
    from roslaunch.xmlloader import XmlLoader
    cfg = roslaunch.config.ROSLaunchConfig()
    XmlLoader().load(os.path.join(ROOT, 'launch', 'navigation.launch'), cfg,
                     argv=['roslaunch'] + list(argv), verbose=False)
    values = {k: v.value for k, v in cfg.params.items()}

    def get(name, default=None):
        full = NODE + '/' + name.lstrip('~')
        if full in values:
            return values[full]
        sub = {k[len(full) + 1:]: v for k, v in values.items() if k.startswith(full + '/')}
        return sub or default
    return get


def test_report_profile_through_the_launch_file_has_the_reports_gains():
    from apf_explorer.navigation.node import read_params
    rep = read_params(launch_params('profile:=report', 'marker_id:=8'))
    g, c = rep['gains'], rep['controller']
    # technical report 6.1.4 and 6.2.2: k_a 1.6, k_r 0.08, k 2.5, k1 = k2 = 0.1, b 0.1
    assert (g['k_a'], g['k_r'], g['k_d'], c['k1'], c['k2'], c['b']) == (
        1.6, 0.08, 2.5, 0.1, 0.1, 0.1)
    default = read_params(launch_params('marker_id:=8'))
    assert default['profile'] == 'default' and default['gains']['k_a'] != 1.6


@pytest.fixture
def marker_double(ros_env):
    proc = ros_env.run(['python3', DOUBLE, '_world:=' + WORLD, '_read_range:=2.5'],
                       'marker_double.log')
    yield proc
    ros_env.terminate(proc)


def test_short_mission_582_found_in_room1_home_no_contact(ros_env, marker_double, tmp_path,
                                                          wheel_logs):
    result_file = str(tmp_path / 'result.json')
    contacts = TopicLog('/sim/contacts', UInt32, keep=False)
    truth = TopicLog('/ground_truth/odom', Odometry, keep=False)
    status = TopicLog('/mission/status', String)
    setpoints = TopicLog('/navigation/setpoint', Odometry)
    markers = TopicLog('/navigation/markers', MarkerArray)
    path = TopicLog('/navigation/odom_path', Path, keep=False)
    latency = TopicLog('/navigation/scan_to_command_latency', Float64)
    errors = TopicLog('/navigation/tracking_error', Float64)
    published = TopicLog('/mission/result', String)
    launch = ros_env.launch('mission_core.launch', log_name='mission_582.log', marker_id='582',
                            real_time_factor='0', result_file=result_file)
    try:
        wait_until(lambda: launch.poll() is not None, WALL_LIMIT,
                   "the mission to end (log %s)" % launch.log_path)
    finally:
        ros_env.terminate(launch)
    log = open(launch.log_path).read()
    assert os.path.exists(result_file), log[-3000:]
    result = json.load(open(result_file))
    assert result['outcome'] == 'found', result
    assert result['target_id'] == 582 and result['found_in_room'] == 'room1'
    assert result['rooms_visited'] == ['room1'] and 582 in result['ids_seen']
    assert 0 < result['sim_time_s'] < MISSION_SIM_LIMIT
    assert result['path_length_m'] > 2 * 8.0
    assert isinstance(result['local_minima'], int)
    # the simulator's own view: no contact, back at the base
    assert contacts.last is not None and contacts.last.data == 0
    p = truth.last.pose.pose.position
    assert (p.x ** 2 + p.y ** 2) ** 0.5 < BASE_TOLERANCE, (p.x, p.y)
    # the node stopped the wheels last
    assert wheel_logs[0].last.data == 0.0 and wheel_logs[1].last.data == 0.0
    texts = [m.data for m in status.messages()]
    assert any(t.startswith('explore room=room1') for t in texts)
    assert texts[-1].startswith('done')
    assert not any(t.startswith('stopped') for t in texts), [t for t in texts if t.startswith('stopped')]   # no false stale stop
    assert published.last is not None and json.loads(published.last.data) == result
    # what it shows: setpoints at the controller's rate (simulated time, loose bound for
    # a loaded machine), goals and the force arrow, the odometry path
    rate = rate_of([m.header.stamp.to_sec() for m in setpoints.messages()])
    assert rate is not None and rate > 50.0
    namespaces = {m.ns for arr in markers.messages() for m in arr.markers}
    assert {'goals', 'apf_force'} <= namespaces
    assert path.last is not None and len(path.last.poses) > 50
    # one latency per tracked wheel command: the scan is at most one scan period (25 ms)
    # plus a planner and a controller cycle (10 ms each) old, with slack for lockstep
    values = [m.data for m in latency.messages()]
    assert len(values) > 0.9 * min(wheel_logs[0].count, errors.count), (len(values),)
    assert min(values) >= -CLOCK_SKEW - 1e-6 and sorted(values)[len(values) // 2] < LATENCY_MEDIAN_LIMIT
