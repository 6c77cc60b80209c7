"""Issue 15, items 4 and 5, without ROS: every input watched, non-finite and absurd
input refused as missing data, the simulator's wheel-command timeout and the supervisor's
watch of the mission's nodes.

The navigation node's callbacks are run on a node built without rospy's I/O (its clock
and logging faked), so the tests show what the node does with the message, not only
what the check function says.
"""
import io
import math
import threading

import pytest
import yaml

from apf_explorer.inputcheck import Refusals
from apf_explorer.navigation import node as navnode
from apf_explorer.navigation.idconfirm import IdConfirmation

from navconfig import CONFIG, default_mission, yaml_store

NAN, INF = float('nan'), float('inf')
ODOM, SCAN, MARKERS = '/odom', '/scan', '/aruco_marker_publisher/markers_list'
NAV_YAML = yaml.safe_load(open(CONFIG))
STALE = NAV_YAML['stale_timeout']                   # [s] /odom, /scan
MARKERS_STALE = NAV_YAML['markers_stale_timeout']   # [s] the id list
GIVE_UP = NAV_YAML['max_stale_time']                # [s]


class Clock:
    t = 10.0


@pytest.fixture
def nav(monkeypatch):
    """A NavigationNode with only its input side: callbacks, watch, refusals."""
    from nav_msgs.msg import Path
    clock = Clock()
    warnings = []
    monkeypatch.setattr(navnode.rospy, 'get_time', lambda: clock.t)
    monkeypatch.setattr(navnode.rospy, 'logwarn_throttle',
                        lambda period, text, *a: warnings.append(text))
    monkeypatch.setattr(navnode.rospy, 'loginfo_throttle', lambda period, text, *a: None)
    node = navnode.NavigationNode.__new__(navnode.NavigationNode)
    node.cfg = navnode.read_params(yaml_store())
    node.warn_period = node.cfg['warn_period']
    node._lock = threading.Lock()
    node._odom = node._scan_msg = node._path_last = None
    node._ids = set()
    node._confirm = IdConfirmation(node.cfg['marker_confirm_frames'],
                                   node.cfg['marker_confirm_window'])
    node._path = Path()
    node._odom_name, node._scan_name, node._markers_name = ODOM, SCAN, MARKERS
    # wall time runs with simulated time here (a real-time run): the wall limit of the
    # id list (markers_stale_wall) falls with its simulated one
    node.watch = navnode.input_watch(node.cfg, ODOM, SCAN, MARKERS, wall_clock=lambda: clock.t)
    node._arrived = threading.Condition(node._lock)
    node.catchup = navnode.CatchUp(node.watch, (ODOM, SCAN),
                                   {ODOM: node.cfg['odom_wait_age'],
                                    SCAN: node.cfg['scan_wait_age']},
                                   node.cfg['input_wait_wall'])
    node.refusals = Refusals()
    node.clock, node.warnings = clock, warnings
    node.watch.stale(clock.t)          # the watch starts now
    return node


def raw_odom(x=1.0, y=2.0, q=(0.0, 0.0, 0.0, 1.0), vx=0.5, stamp=10.0):
    import rospy
    from nav_msgs.msg import Odometry
    msg = Odometry()
    msg.header.stamp = rospy.Time.from_sec(stamp)
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = q
    msg.twist.twist.linear.x = vx
    buf = io.BytesIO()
    msg.serialize(buf)
    raw = type('Raw', (), {})()
    raw._buff = buf.getvalue()
    return raw


def scan_msg(ranges, stamp=10.0, **fields):
    """A serialised LaserScan (what the node's raw subscriber gets); ``fields`` override
    its own (e.g. range_max=NAN)."""
    import rospy
    from sensor_msgs.msg import LaserScan
    n = len(ranges)
    msg = LaserScan(angle_min=-1.57, angle_max=1.57, angle_increment=3.14 / (n - 1),
                    range_min=0.1, range_max=30.0, ranges=list(ranges))
    msg.header.stamp = rospy.Time.from_sec(stamp)
    for name, value in fields.items():
        setattr(msg, name, value)
    buf = io.BytesIO()
    msg.serialize(buf)
    raw = type('Raw', (), {})()
    raw._buff = buf.getvalue()
    return raw


def ids(*values):
    from std_msgs.msg import UInt32MultiArray
    return UInt32MultiArray(data=list(values))


# -- navigation: pose, scan, ids refused as missing data -----------------------------------
def test_nan_pose_on_odom_is_not_accepted_and_odom_stays_stale(nav):
    nav._on_odom(raw_odom(x=NAN))
    assert nav._odom is None
    nav.clock.t += STALE + 0.05
    assert nav.watch.stale(nav.clock.t)[0] == ODOM
    assert nav.refusals.counts == {ODOM: 1}
    assert 'non-finite position' in nav.warnings[-1] and '/odom' in nav.warnings[-1]
    nav._on_odom(raw_odom(x=1.0, stamp=nav.clock.t))      # a good one is taken
    assert nav._odom[1] == 1.0 and nav.watch.age(ODOM, nav.clock.t) < 1e-6


@pytest.mark.parametrize('kwargs, why', [
    (dict(q=(0.0, 0.0, NAN, 1.0)), 'non-finite orientation'),
    (dict(q=(0.0, 0.0, 0.0, 0.0)), 'zero quaternion'),
    (dict(vx=INF), 'non-finite velocity'),
    (dict(x=1e6), 'beyond'),
    (dict(vx=300.0), 'speed'),
])
def test_absurd_poses_are_refused(nav, kwargs, why):
    nav._on_odom(raw_odom(**kwargs))
    assert nav._odom is None and nav.refusals.counts == {ODOM: 1}
    assert why in nav.warnings[-1]


def test_all_nan_scan_is_missing_data_not_fresh(nav):
    nav._on_scan(scan_msg([NAN] * 720))
    assert nav._scan_msg is None
    nav.clock.t += STALE + 0.05
    assert nav.watch.age(SCAN, nav.clock.t) > STALE
    assert nav.refusals.counts == {SCAN: 1}
    assert '720 of 720 ranges NaN' in nav.warnings[-1]


def test_mostly_nan_scan_is_refused_all_inf_scan_is_open_space(nav):
    nav._on_scan(scan_msg([NAN] * 600 + [2.0] * 120))
    assert nav._scan_msg is None
    # REP 117: +inf = nothing within range_max, a valid reading of open space
    nav._on_scan(scan_msg([INF] * 720, stamp=nav.clock.t))
    assert nav._scan_msg is not None and nav.watch.age(SCAN, nav.clock.t) < 1e-6
    assert nav.refusals.counts == {SCAN: 1}


def test_scan_with_absurd_header_is_refused(nav):
    nav._on_scan(scan_msg([1.0] * 720, range_max=NAN))
    nav._on_scan(scan_msg([1.0] * 720, angle_increment=0.0))
    truncated = scan_msg([1.0] * 720)
    truncated._buff = truncated._buff[:200]
    nav._on_scan(truncated)
    assert nav._scan_msg is None and nav.refusals.counts == {SCAN: 3}


def test_marker_ids_beyond_the_dictionary_are_refused(nav):
    nav._on_markers(ids(8, 5000))
    assert nav._ids == set() and nav.refusals.counts == {MARKERS: 1}
    nav._on_markers(ids(8))
    nav._on_markers(ids(8))
    assert nav._ids == {8}


def test_an_id_read_in_one_frame_only_is_not_acted_on(nav):
    """A single misread frame (582 decoded as 577 at 4.3 m) does not reach the mission;
    an id in 2 of the last 5 frames does; the misread is in the result's record."""
    for frame in [(577,), (), (), (), (), (), (26,), (), (26,)]:
        nav._on_markers(ids(*frame))
    assert nav._ids == {26}
    assert nav._confirm.unconfirmed() == {577: 1}


# -- navigation: the ArUco id list watched like /odom and /scan ------------------------------
def feed(nav, t_end, markers=True, step=0.025):
    """Good /odom and /scan (and, if ``markers``, empty id lists at 10 Hz) up to t_end."""
    next_ids = nav.clock.t
    while nav.clock.t < t_end:
        nav.clock.t = round(nav.clock.t + step, 6)
        nav._on_odom(raw_odom(stamp=nav.clock.t))
        nav._on_scan(scan_msg([3.0] * 720, stamp=nav.clock.t))
        if markers and nav.clock.t >= next_ids:
            nav._on_markers(ids())
            next_ids += 0.1
    if markers:
        nav._on_markers(ids())       # the last list at t_end


def test_empty_id_lists_keep_the_robot_going(nav):
    feed(nav, 15.0)
    assert nav._inputs(nav.clock.t) == (True, None)
    assert nav.watch.check(nav.clock.t) is None and not nav.watch.active


def test_silent_aruco_node_stops_the_robot_then_aborts_naming_the_topic(nav):
    feed(nav, 12.0)
    t_dead = nav.clock.t
    feed(nav, t_dead + MARKERS_STALE - 0.05, markers=False)
    assert nav._inputs(nav.clock.t) == (True, None)        # within its own limit
    feed(nav, t_dead + MARKERS_STALE + 0.05, markers=False)
    assert nav.watch.check(nav.clock.t) == 'stop'
    assert nav.watch.stale_input == MARKERS
    assert MARKERS in nav.watch.status_detail()
    fresh, lost = nav._inputs(nav.clock.t)
    assert not fresh and lost is None
    feed(nav, t_dead + GIVE_UP + 0.1, markers=False, step=0.1)
    fresh, lost = nav._inputs(nav.clock.t)
    assert not fresh and lost.startswith('no %s for' % MARKERS), lost
    # the mission ends aborted with that reason, never not_found
    mission, _ = navnode_mission()
    mission.abort(nav.clock.t, lost)
    assert mission.result()['outcome'] == 'aborted' and MARKERS in mission.result()['reason']


def test_aruco_node_never_started_holds_the_robot_from_the_start(nav):
    feed(nav, 10.0 + MARKERS_STALE + 0.05, markers=False)
    assert nav.watch.check(nav.clock.t) == 'stop'
    assert nav.watch.status_detail().startswith('no %s yet' % MARKERS)


def navnode_mission():
    return default_mission(8)


def test_markers_limit_must_be_below_max_stale_time():
    from apf_explorer.params import ParamError
    with pytest.raises(ParamError, match='markers_stale_timeout'):
        navnode.read_params(yaml_store(markers_stale_timeout=40.0))


# -- the checks themselves ------------------------------------------------------------------
def test_scan_problem_follows_rep_117():
    from apf_explorer.inputcheck import scan_problem
    ok = dict(angle_min=-1.0, angle_increment=0.01, range_min=0.1, range_max=30.0)
    assert scan_problem([INF] * 10, **ok) is None               # nothing in range
    assert scan_problem([-INF] * 10, **ok) is None              # everything too close
    assert 'NaN' in scan_problem([NAN] * 10, **ok)
    assert scan_problem([NAN] * 4 + [1.0] * 6, **ok) is None    # 60 % measured
    assert scan_problem([NAN] * 4 + [1.0] * 6, min_valid_fraction=0.7, **ok) is not None
    assert scan_problem([], **ok) == 'no ranges'
    assert 'range_max' in scan_problem([1.0], **dict(ok, range_max=0.05))


def test_odometry_refuses_absurd_encoders_and_imu_quaternions():
    from apf_explorer.inputcheck import quaternion_problem, wheels_problem
    assert wheels_problem(3.0, -3.0, 100.0) is None
    assert 'non-finite' in wheels_problem(NAN, 0.0, 100.0)
    assert 'beyond' in wheels_problem(0.0, 1e5, 100.0)
    assert quaternion_problem((0.0, 0.0, 0.6, 0.8), 0.1) is None
    assert 'norm' in quaternion_problem((0.0, 0.0, 0.0, 0.0), 0.1)
    assert 'norm' in quaternion_problem((0.0, 0.0, 3.0, 4.0), 0.1)
    assert 'non-finite' in quaternion_problem((0.0, 0.0, INF, 1.0), 0.1)


def test_refusals_count_per_input():
    from apf_explorer.inputcheck import Refusals
    r = Refusals()
    r.refuse('/scan', 'x')
    line = r.refuse('/scan', 'y')
    r.refuse('/odom', 'z')
    assert r.counts == {'/scan': 2, '/odom': 1} and r.total == 3
    assert '(2 so far)' in line and line.endswith(': y')


# -- simulator: wheel-command timeout -------------------------------------------------------
SIM_TIMEOUT = yaml.safe_load(open(CONFIG.replace('navigation.yaml', 'sim.yaml')))[
    'command_timeout']


def test_silent_commander_sets_the_wheels_to_zero_after_the_timeout():
    from apf_explorer.sim.command import CommandTimeout
    watch, command = CommandTimeout(SIM_TIMEOUT), [0.0, 0.0]
    for wheel, value in ((0, 5.0), (1, 4.0)):
        assert watch.command(wheel, value, 1.0)
        command[wheel] = value
    assert watch.apply(1.0 + SIM_TIMEOUT, command) == [] and command == [5.0, 4.0]
    assert watch.apply(1.0 + SIM_TIMEOUT + 0.001, command) == [0, 1]
    assert command == [0.0, 0.0]
    assert watch.apply(3.0, command) == []                 # said once
    assert watch.command(0, 2.0, 3.0)                      # a command again: used again
    command[0] = 2.0
    assert watch.apply(3.2, command) == [] and command[0] == 2.0


def test_only_nan_commands_set_the_wheels_to_zero_after_the_timeout():
    from apf_explorer.sim.command import CommandTimeout
    watch, command = CommandTimeout(SIM_TIMEOUT), [0.0, 0.0]
    watch.command(0, 5.0, 1.0)
    watch.command(1, 5.0, 1.0)
    command[:] = [5.0, 5.0]
    t = 1.0
    while t < 1.0 + SIM_TIMEOUT + 0.02:
        t += 0.01
        assert not watch.command(0, NAN, t) and not watch.command(1, INF, t)
        watch.apply(t, command)
    assert command == [0.0, 0.0]


def test_command_timeout_zero_is_off_and_a_reset_restarts_the_clock():
    from apf_explorer.sim.command import CommandTimeout
    command = [5.0, 5.0]
    assert CommandTimeout(0.0).apply(100.0, command) == [] and command == [5.0, 5.0]
    watch = CommandTimeout(SIM_TIMEOUT)
    watch.command(0, 5.0, 50.0)
    watch.command(1, 5.0, 50.0)
    assert watch.apply(0.1, command) == []                 # time back to 0.1 s
    assert watch.apply(0.1 + SIM_TIMEOUT + 0.01, command) == [0, 1]


# -- supervisor: a dead node ends the mission -----------------------------------------------
def test_node_watch_names_the_node_that_died_and_skips_nodes_never_started():
    from apf_explorer.supervisor import DEFAULT_WATCH_NODES, NodeWatch
    alive = set(DEFAULT_WATCH_NODES) - {'/slam_gmapping'}   # mapping:=false
    watch = NodeWatch(DEFAULT_WATCH_NODES, lambda n: n in alive)
    assert watch.dead() is None                            # not started: nothing watched
    watched, missing = watch.start()
    assert '/aruco_marker_publisher' in watched and missing == ('/slam_gmapping',)
    assert watch.dead() is None
    alive.discard('/aruco_marker_publisher')
    assert watch.dead() == '/aruco_marker_publisher'


def test_supervisor_yaml_lists_the_default_nodes():
    import os
    from apf_explorer.supervisor import DEFAULT_WATCH_NODES
    cfg = yaml.safe_load(open(os.path.join(os.path.dirname(CONFIG), 'supervisor.yaml')))
    assert tuple(cfg['watch_nodes']) == DEFAULT_WATCH_NODES
    assert cfg['node_check_period'] > 0


def test_command_timeout_checked_only_at_next_check_acts_as_every_step():
    """The simulator's loop runs CommandTimeout.apply only from next_check() on (it
    skips the steps between events): over random command streams, with silences longer
    and shorter than the timeout, a NaN and no command at the start, the wheels are
    zeroed at the same steps as when apply runs on every 1 ms step."""
    import math
    import random
    from apf_explorer.sim.command import CommandTimeout
    rng = random.Random(7)
    for trial in range(20):
        every, skip = CommandTimeout(SIM_TIMEOUT), CommandTimeout(SIM_TIMEOUT)
        cmd_every, cmd_skip = [1.0, 1.0], [1.0, 1.0]
        stops_every, stops_skip = [], []
        next_check = -math.inf
        for step in range(3000):
            t = step * 1e-3
            if rng.random() < (0.02 if (step // 700) % 2 else 0.0005):
                wheel = rng.randrange(2)
                value = float('nan') if rng.random() < 0.05 else rng.uniform(-5, 5)
                for watch, cmd in ((every, cmd_every), (skip, cmd_skip)):
                    if watch.command(wheel, value, t):
                        cmd[wheel] = value
            stops_every += [(step, w) for w in every.apply(t, cmd_every)]
            if t + 1e-9 >= next_check:
                stops_skip += [(step, w) for w in skip.apply(t, cmd_skip)]
                # the loop's other events: a 200 Hz timer
                next_check = min((step // 5 + 1) * 5e-3, skip.next_check())
            assert cmd_every == cmd_skip, (trial, step)
        assert stops_every == stops_skip and stops_every, trial
