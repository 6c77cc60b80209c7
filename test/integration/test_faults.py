"""Integration: faults injected by the fault_injector node into short missions (issue 9).

Run A, mission_core.launch for marker 582 with the marker TEST DOUBLE (no camera) and
the injector started by hand: /scan silent 8..11 s, /odom (and its tf) silent 20..23 s
(simulated). For each loss: the navigation commands zero wheel speeds within the
staleness limit + 0.1 s (simulated) of the loss start, says "no /scan" ("no /odom") on
/mission/status, drives again once the data is back; the mission still ends "found".

Run C, the nodes of mission_core.launch for 582 (simulator with lockstep, odometry, the
navigation not required, so the simulator outlives it) with extra noise and a slipping
wheel: lidar noise sd 0.05 m the whole mission, the IMU yaw drifting 0.002 rad/s for 40 s
(0.08 rad in all), the left wheel's friction at 0.05 for 1 s while the robot drives: the
mission must end found, or aborted with a reason, and the robot must be stopped at the
end: zero wheel commands last, and the ground truth at rest within STOP_TIME of the
first of them, watched for OBSERVE more seconds after the navigation node has ended.
(The mission ends at the base at up to arrive_speed, 0.15 m/s: with mission_core.launch
the simulator ends with the navigation node, a moment after the zero command, before
the robot has braked, so its last ground truth cannot show a robot at rest.)

Run B, the whole mission.launch for marker 8 with mapping off and faults:=<schedule>:
the odometry node is SIGKILLed at 5 s. The supervisor watches every node of the mission
(issue 15): the launch must end by itself, result.json aborted naming /odometry; until
it ends the robot must not drive on: at rest on the ground truth from the staleness
limit + 0.1 s + STOP_TIME after the last /odom (the navigation's stale-input stop, the
simulator's command timeout, or the end of the launch).

Bounds: the issue's "zero wheel speeds within 0.1 s simulated of the staleness limit",
the limit being config/navigation.yaml's stale_timeout (0.3 s). Times are simulated
(the receipt time in this process, on /clock); wall-clock numbers are only timeouts.
"""
import contextlib
import json
import os

import pytest
import rospy
import yaml
from nav_msgs.msg import Odometry
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Float64, String

from apf_explorer.testing.probe import TopicLog, wait_until

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, '..', '..')
WORLD = os.path.join(ROOT, 'worlds', 'rooms.world')
DOUBLE = os.path.join(HERE, 'marker_double.py')
STALE = yaml.safe_load(open(os.path.join(ROOT, 'config', 'navigation.yaml')))['stale_timeout']
REACTION = 0.1            # [s] issue 9: zero wheels within the limit + 0.1 s (simulated)
STOP_TIME = 1.0           # [s] simulated from the zero command to rest: braking from
                          # arrive_speed (0.15 m/s) takes ~0.1 s at the wheel PID's torque
                          # limit (config/sim.yaml), so 1 s is generous
OBSERVE = 1.5             # [s] simulated, watched after the navigation node has ended
REST_SPEED = 0.02         # [m/s] and
REST_TURN = 0.05          # [rad/s] at most, ground truth, for "at rest"
CLOCK_TICK = 1.0 / yaml.safe_load(open(os.path.join(ROOT, 'config', 'sim.yaml')))['clock_rate']
RESUME_LIMIT = 1.0        # [s] simulated: driving again after the data is back (loose)
WALL_LIMIT = 900.0        # [s] wall-clock timeout only (loaded 2-core machine)

SCAN_LOSS = (8.0, 3.0)    # (start, duration) [s simulated]
ODOM_LOSS = (20.0, 3.0)
SLIP = (12.0, 1.0)
KILL_ODOMETRY = 5.0


def write_schedule(path, entries):
    path.write_text(yaml.safe_dump({'faults': entries}))
    return str(path)


class Wheels:
    """Both wheel command topics, with receipt times (simulated)."""

    def __init__(self):
        self.left = TopicLog('/left_wheel_velocity_controller/command', Float64)
        self.right = TopicLog('/right_wheel_velocity_controller/command', Float64)

    def commands(self):
        """[(t, left, right)]: the latest command of each wheel after every message, in
        receipt order (the publishers' queue of 1 may drop one side's message, so the
        two topics cannot be paired by index)."""
        events = sorted([(t, 0, m.data) for t, m in self.left.items]
                        + [(t, 1, m.data) for t, m in self.right.items],
                        key=lambda e: e[0])
        state, out = [None, None], []
        for t, side, value in events:
            state[side] = value
            if None not in state:
                out.append((t, state[0], state[1]))
        return out

    def unregister(self):
        self.left.unregister()
        self.right.unregister()


def reaction(wheels, start, end, back):
    """(moving before, t of the first zero command from which the wheels stay zero up to
    the data's return, t of the first nonzero command after ``end``) for a loss starting
    at ``start`` [s] and ending at ``end`` [s] (simulated), the data seen back by this
    process at ``back`` [s, its receipt clock].

    Every t here is a receipt time on this process's /clock, which on a loaded machine
    lags the simulator's (a 100 Hz clock, its own connection thread): the command the
    navigation sends on the first message back can be received at a clock reading still
    below ``end``. So the loss is held to end where this process saw the data return,
    less one clock tick for the order of the two connection threads."""
    cmds = wheels.commands()
    before = [abs(l) + abs(r) for t, l, r in cmds if start - 1.0 <= t < start]
    moving = bool(before) and max(before) > 0.1
    until = min(end, back) - CLOCK_TICK
    during = [(t, l, r) for t, l, r in cmds if start <= t < until]
    t_zero = None
    for t, l, r in during:
        if l == 0.0 and r == 0.0:
            if t_zero is None:
                t_zero = t
        else:
            t_zero = None
    t_resume = next((t for t, l, r in cmds if t >= until and (l != 0.0 or r != 0.0)), None)
    return moving, t_zero, t_resume


def seen_back(log, end):
    """Receipt time [s] of the first message of ``log`` stamped at or after ``end``."""
    return next((t for t, m in log.items if m.header.stamp.to_sec() >= end), float('inf'))


def gap(stamps, start):
    """(last stamp before ``start``, first stamp after it) of a topic's header stamps."""
    before = [s for s in stamps if s < start]
    after = [s for s in stamps if s >= start]
    return (before[-1] if before else None), (after[0] if after else None)


def statuses(log, t0, t1):
    return [(t, m.data) for t, m in log.items if t0 <= t <= t1]


def unregister_all(logs):
    for log in logs.values():
        if hasattr(log, 'unregister'):
            log.unregister()


@contextlib.contextmanager
def faulted(ros_env, tmp, name, entries):
    """The marker double and the fault injector running ``entries``; yields (procs,
    result file path) for the caller to add its launches to ``procs``; every process in
    ``procs`` is stopped at the end, the last started first."""
    schedule = write_schedule(tmp / ('%s.yaml' % name), entries)
    procs = {'double': ros_env.run(['python3', DOUBLE, '_world:=' + WORLD, '_read_range:=2.5'],
                                   'faults_%s_marker_double.log' % name),
             'injector': ros_env.run(['rosrun', 'apf_explorer', 'fault_injector',
                                      '_schedule:=' + schedule],
                                     'faults_%s_injector.log' % name)}
    try:
        yield procs, str(tmp / 'result.json')
    finally:
        for proc in reversed(list(procs.values())):
            ros_env.terminate(proc)


def read_logs(logs, procs, result_file, launch):
    logs['log'] = open(procs[launch].log_path).read()
    logs['injector_log'] = open(procs['injector'].log_path).read()
    logs['result'] = json.load(open(result_file)) if os.path.exists(result_file) else None


# -- run A: sensor losses in a whole mission -----------------------------------------------
@pytest.fixture(scope='module')
def loss_run(ros_env, tmp_path_factory):
    logs = {'wheels': Wheels(),
            'status': TopicLog('/mission/status', String),
            'scan': TopicLog('/scan', LaserScan),
            'odom': TopicLog('/odom', Odometry),
            'active': TopicLog('/faults/active', String)}
    try:
        with faulted(ros_env, tmp_path_factory.mktemp('faults_loss'), 'loss', [
                {'kind': 'scan_loss', 'start': SCAN_LOSS[0], 'duration': SCAN_LOSS[1]},
                {'kind': 'odom_loss', 'start': ODOM_LOSS[0], 'duration': ODOM_LOSS[1]}]) \
                as (procs, result_file):
            launch = procs['launch'] = ros_env.launch(
                'mission_core.launch', log_name='faults_loss_mission.log', marker_id='582',
                real_time_factor='0', result_file=result_file)
            wait_until(lambda: launch.poll() is not None, WALL_LIMIT,
                       "the mission to end (log %s)" % launch.log_path)
        read_logs(logs, procs, result_file, 'launch')
        yield logs
    finally:
        unregister_all(logs)


def _check_loss(run, topic, log, start, duration):
    end = start + duration
    last, first = gap(log.stamps(), start)
    # the producer stopped on the window, to the tick (40 Hz scan, 200 Hz odom)
    assert last is not None and start - 0.03 <= last < start, (topic, last)
    assert first is not None and end <= first < end + 0.03, (topic, first)
    moving, t_zero, t_resume = reaction(run['wheels'], start, end, seen_back(log, end))
    assert moving, "the robot was not driving before the %s loss" % topic
    assert t_zero is not None, "the wheels were not held at zero during the %s loss" % topic
    delay = t_zero - start
    print("%s loss at %.3f s (last message %.3f s): zero wheel commands at %.3f s, "
          "%.3f s after the loss start, %.3f s after the last message; driving again "
          "%.3f s after the data returned" % (topic, start, last, t_zero, delay,
                                              t_zero - last, (t_resume or float('nan')) - end))
    assert STALE - 0.02 <= t_zero - last, "stopped before the staleness limit?"
    assert delay <= STALE + REACTION, delay
    texts = statuses(run['status'], start, end + 0.5)
    stopped = [(t, s) for t, s in texts if s.startswith('stopped') and ('no %s' % topic) in s]
    assert stopped, texts
    assert stopped[0][0] - start <= STALE + REACTION + 0.05, stopped[0]
    assert any(t > stopped[0][0] and not s.startswith('stopped') for t, s in texts), \
        "the status still says stopped after the data returned: %s" % texts
    assert t_resume is not None and t_resume - end <= RESUME_LIMIT, t_resume


def test_scan_loss_stops_the_wheels_says_so_and_resumes(loss_run):
    _check_loss(loss_run, '/scan', loss_run['scan'], *SCAN_LOSS)


def test_odom_loss_stops_the_wheels_says_so_and_resumes(loss_run):
    # the simulator's lockstep on /odom holds time ~lockstep_timeout wall seconds, then
    # lets the silent topic go: the mission goes on, the staleness counts in sim time
    _check_loss(loss_run, '/odom', loss_run['odom'], *ODOM_LOSS)


def test_mission_completes_despite_the_losses(loss_run):
    result = loss_run['result']
    assert result is not None, loss_run['log'][-3000:]
    assert result['outcome'] == 'found', result
    assert result['found_in_room'] == 'room1'
    active = [m.data for m in loss_run['active'].messages()]
    assert active[:5] == ['none', 'scan_loss#1', 'none', 'odom_loss#2', 'none'], active
    assert 'Traceback' not in loss_run['log'] + loss_run['injector_log']


# -- run C: noise, drift and a slipping wheel ----------------------------------------------
@pytest.fixture(scope='module')
def noise_run(ros_env, tmp_path_factory):
    logs = {'wheels': Wheels(), 'truth': TopicLog('/ground_truth/odom', Odometry),
            'odom': TopicLog('/odom', Odometry, keep=False),
            'active': TopicLog('/faults/active', String)}
    try:
        with faulted(ros_env, tmp_path_factory.mktemp('faults_noise'), 'noise', [
                {'kind': 'lidar_noise', 'start': 0.0, 'duration': 1000.0, 'sd': 0.05},
                {'kind': 'imu_drift', 'start': 5.0, 'duration': 40.0, 'rate': 0.002},
                {'kind': 'wheel_slip', 'start': SLIP[0], 'duration': SLIP[1], 'wheel': 'left'}]) \
                as (procs, result_file):
            # mission_core.launch's nodes, the navigation not required: the simulator runs
            # on after the mission, to show the robot at rest
            sim = procs['sim'] = ros_env.launch(
                'sim.launch', log_name='faults_noise_sim.log', real_time_factor='0',
                lockstep_topics='[/odom, /navigation/setpoint]')
            procs['odometry'] = ros_env.launch('odometry.launch',
                                               log_name='faults_noise_odometry.log')
            nav = procs['navigation'] = ros_env.launch(
                'navigation.launch', log_name='faults_noise_mission.log', marker_id='582',
                required='false', result_file=result_file)
            wait_until(lambda: nav.poll() is not None or sim.poll() is not None, WALL_LIMIT,
                       "the mission to end (log %s)" % nav.log_path)
            logs['t_nav_end'] = t_end = rospy.get_time()
            # the simulator releases the silent setpoint topic after its lockstep timeout
            wait_until(lambda: rospy.get_time() >= t_end + OBSERVE or sim.poll() is not None,
                       WALL_LIMIT, "%.1f s simulated after the mission" % OBSERVE)
            logs['sim_alive'] = sim.poll() is None
        read_logs(logs, procs, result_file, 'navigation')
        yield logs
    finally:
        unregister_all(logs)


def test_noise_drift_and_slip_mission_ends_with_a_reason_robot_stopped(noise_run):
    result = noise_run['result']
    assert result is not None, noise_run['log'][-3000:]
    assert result['outcome'] in ('found', 'aborted'), result
    assert result['outcome'] == 'found' or result.get('reason'), result
    active = [m.data for m in noise_run['active'].messages()]
    assert 'lidar_noise#1 imu_drift#2 wheel_slip#3' in active, active
    t_moving = [t for t, m in noise_run['truth'].items
                if SLIP[0] <= t < SLIP[0] + SLIP[1] and abs(m.twist.twist.linear.x) > 0.05]
    assert t_moving, "the robot was not driving while its wheel slipped"
    assert noise_run['sim_alive'], "the simulator ended with the mission"
    # the wheel commands end with zero on both wheels; from the first of the last zeros
    cmds = noise_run['wheels'].commands()
    assert cmds and cmds[-1][1:] == (0.0, 0.0), cmds[-3:]
    t_zero = cmds[-1][0]
    for t, left, right in reversed(cmds):
        if (left, right) != (0.0, 0.0):
            break
        t_zero = t
    # ... the robot is at rest within STOP_TIME, and stays so while it is watched
    truth = [(t, m) for t, m in noise_run['truth'].items if t >= t_zero + STOP_TIME]
    assert truth and truth[-1][0] >= noise_run['t_nav_end'] + OBSERVE - 0.1, \
        "no ground truth to watch after the mission: %s" % (truth[-1:],)
    speed = max(abs(m.twist.twist.linear.x) for _, m in truth)
    turn = max(abs(m.twist.twist.angular.z) for _, m in truth)
    t_end, end = truth[-1]
    odom = noise_run['odom'].last.pose.pose.position
    p = end.pose.pose.position
    print("noise + drift + slip: %s (%s) after %.1f s simulated; zero wheel commands from "
          "%.3f s; from %.3f s to %.3f s at most %.4f m/s, %.4f rad/s; odometry error %.3f m"
          % (result['outcome'], result.get('reason'), result['sim_time_s'], t_zero,
             t_zero + STOP_TIME, t_end, speed, turn,
             ((odom.x - p.x) ** 2 + (odom.y - p.y) ** 2) ** 0.5))
    assert speed < REST_SPEED and turn < REST_TURN, (speed, turn)
    assert 'Traceback' not in noise_run['log'] + noise_run['injector_log']


# -- run B: node kills through mission.launch --------------------------------------------
@pytest.fixture(scope='module')
def kill_run(ros_env, tmp_path_factory):
    tmp = tmp_path_factory.mktemp('faults_kill')
    schedule = write_schedule(tmp / 'kill.yaml', [
        {'kind': 'kill_node', 'start': KILL_ODOMETRY, 'node': '/odometry'}])
    run_dir = tmp / 'run'
    logs = {'wheels': Wheels(),
            'status': TopicLog('/mission/status', String),
            'odom': TopicLog('/odom', Odometry),
            'truth': TopicLog('/ground_truth/odom', Odometry),
            'events': TopicLog('/faults/events', String)}
    launch = ros_env.launch('mission.launch', log_name='faults_kill_mission.log',
                            marker_id='8', real_time_factor='0', mapping='false',
                            run_dir=str(run_dir), faults=schedule)
    try:
        wait_until(lambda: launch.poll() is not None, WALL_LIMIT,
                   "mission.launch to end by itself (log %s)" % launch.log_path)
        logs['ended'] = True
    except TimeoutError:
        logs['ended'] = False
    finally:
        ros_env.terminate(launch)
    logs['log'] = open(launch.log_path).read()
    path = run_dir / 'result.json'
    logs['result'] = json.loads(path.read_text()) if path.exists() else None
    yield logs
    unregister_all(logs)


def test_odometry_killed_the_robot_does_not_drive_on(kill_run):
    events = [m.data for m in kill_run['events'].messages()]
    assert any('kill_node#1 /odometry: SIGKILL sent' in e for e in events), events
    last = kill_run['odom'].stamps()
    assert last, "no /odom at all"
    died = last[-1]
    # the injector kills at 5 s of its own clock, which lags a sim running several times
    # faster than real time by a fraction of a wall second (0.6 s simulated seen)
    assert KILL_ODOMETRY <= died < KILL_ODOMETRY + 1.5, died
    # driving in the last simulated second before it, on the ground truth's header
    # stamps (the wheel commands have no header, and their receipt times in this loaded
    # process can bunch up: CI once saw none at all in that second)
    before = [abs(m.twist.twist.linear.x) + abs(m.twist.twist.angular.z)
              for m in kill_run['truth'].messages()
              if died - 1.0 <= m.header.stamp.to_sec() < died]
    assert before and max(before) > 0.05, ("the robot was not driving when the odometry "
                                           "died", died, len(before))
    # at rest from the staleness limit and the braking on, for as long as the launch ran
    # (it may end first), on the ground truth's header stamps (the wheel commands have
    # no header, and receipt times in this process lag a sim faster than real time)
    settled = died + STALE + REACTION + STOP_TIME
    late = [m for m in kill_run['truth'].messages() if m.header.stamp.to_sec() > settled]
    moving = [(m.header.stamp.to_sec(), m.twist.twist.linear.x, m.twist.twist.angular.z)
              for m in late if abs(m.twist.twist.linear.x) > REST_SPEED
              or abs(m.twist.twist.angular.z) > REST_TURN]
    assert not moving, moving[:5]
    print("odometry killed at %.3f s (last /odom %.3f s): %d ground-truth samples after "
          "%.3f s, all at rest" % (KILL_ODOMETRY, died, len(late), settled))


def test_odometry_killed_supervisor_ends_the_mission_aborted_naming_it(kill_run):
    assert kill_run['ended'], "mission.launch did not end after the odometry was killed"
    result = kill_run['result']
    assert result is not None, kill_run['log'][-3000:]
    assert result['outcome'] == 'aborted', result
    assert result.get('failed_node') == '/odometry', result
    assert '/odometry' in result['reason'] and 'died' in result['reason'], result
