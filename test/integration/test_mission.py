"""Integration: whole missions through mission.launch (simulator with the real camera,
the ArUco node, mapping, navigation, supervisor), headless, as fast as possible
(real_time_factor 0) with the launch file's default lockstep on /odom and
/navigation/setpoint, each on its own simulator:

- for 582 (issue 5; the first room): the right id read in the right room, back at base
  (ground truth within 0.5 m of the origin at the end), /sim/contacts unchanged over
  the mission;
- an id that is not in the world (99): outcome not_found after all three rooms, back at
  base, no contact, every room's own id (582, 26, 8) read on the way. The missions for 26
  and 8 drive this mission's path up to their room and stop there on reading their id,
  with the found-and-home ending of 582's: each room's reading is held here and the
  ending there (bench/mission and `make demo` run the mission for 8 whole);
- the 582 run also records (record:=true) and must leave a complete run folder: result,
  bag, map, report with its figures.

Bounds: 0.5 m and zero contacts from issue 5. The simulated-time limits are generous
(about twice the times measured by bench/mission). Wall-clock figures are only
timeouts: on the loaded 2-core machine a mission runs at a real-time factor of 0.3-0.5.
"""
import json
import math
from dataclasses import dataclass

from nav_msgs.msg import Odometry
from std_msgs.msg import String, UInt32

from apf_explorer.testing.probe import TopicLog, wait_until

BASE_TOLERANCE = 0.5        # [m] issue 5: ground truth this close to the origin at the end
ROOMS = ['room1', 'room2', 'room3']
# (marker id, room it is in, simulated-time limit [s]); measured (bench/mission): 582
# ~45 s, 26 ~125 s, 8 ~170 s; 99 explores all three rooms, ~200 s
FOUND_ID, FOUND_ROOM, FOUND_LIMIT = 582, 'room1', 150.0
ROOM_IDS = {'room1': 582, 'room2': 26, 'room3': 8}
ABSENT_ID, ABSENT_LIMIT = 99, 500.0
WALL_PER_SIM = 8.0          # [s wall per s simulated] timeout only (RTF 0.125)
WALL_STARTUP = 300.0        # [s wall] start-up, map saving, bag analysis


@dataclass
class MissionRun:
    result: dict                # the supervisor's result.json
    statuses: list              # /mission/status lines, in order
    contacts: tuple             # (first, last) /sim/contacts values
    final_xy: tuple             # ground truth at the end [m]
    log: str                    # roslaunch's log path
    truth_count: int = 0        # /ground_truth/odom messages this test received


def run_mission(env, run_dir, marker_id, sim_limit, **launch_args):
    """mission.launch for ``marker_id`` until it ends by itself; what the simulator and
    the mission said (ground truth and contacts read here, never by the navigation)."""
    contacts = TopicLog('/sim/contacts', UInt32)
    truth = TopicLog('/ground_truth/odom', Odometry, keep=False)
    status = TopicLog('/mission/status', String)
    launch = env.launch('mission.launch', log_name='mission_%s.log' % marker_id,
                        marker_id=str(marker_id), real_time_factor='0',
                        run_dir=str(run_dir), **launch_args)
    try:
        wait_until(lambda: launch.poll() is not None, WALL_STARTUP + WALL_PER_SIM * sim_limit,
                   "mission.launch for %s to end by itself (log %s)" % (marker_id,
                                                                       launch.log_path))
    finally:
        env.terminate(launch)
        for log in (contacts, truth, status):
            log.unregister()
    result_path = run_dir / 'result.json'
    assert result_path.exists(), open(launch.log_path).read()[-3000:]
    values = [m.data for m in contacts.messages()]
    assert values and truth.last is not None, "no /sim/contacts or ground truth received"
    p = truth.last.pose.pose.position
    return MissionRun(json.loads(result_path.read_text()), [m.data for m in status.messages()],
                      (values[0], values[-1]), (p.x, p.y), launch.log_path, truth.count)


def check_back_at_base_without_contact(run, sim_limit):
    assert 0.0 < run.result['sim_time_s'] < sim_limit, run.result
    assert run.contacts[0] == run.contacts[1] == run.result['contacts'], run.contacts
    assert math.hypot(*run.final_xy) < BASE_TOLERANCE, run.final_xy
    assert run.statuses and run.statuses[-1].startswith('done'), run.statuses[-3:]


def test_mission_reads_the_id_in_its_room_and_returns_to_base_recording_a_run_folder(
        ros_env, tmp_path):
    marker_id, room, sim_limit = FOUND_ID, FOUND_ROOM, FOUND_LIMIT
    run_dir = tmp_path / 'run'
    run = run_mission(ros_env, run_dir, marker_id, sim_limit, record='true')
    r = run.result
    assert r['outcome'] == 'found', r
    assert r['target_id'] == marker_id and r['found_in_room'] == room, r
    assert r['rooms_visited'] == ROOMS[:ROOMS.index(room) + 1], r
    assert marker_id in r['ids_seen']
    # each earlier room ended on reading its own id (not the target), then the next
    explored = [s.split(':')[0] for s in run.statuses if s.startswith('explore ')]
    assert explored and explored[-1] == 'explore room=%s' % room, explored
    check_back_at_base_without_contact(run, sim_limit)
    for name in ('mission.bag', 'map.pgm', 'map.yaml', 'map.png', 'report.md',
                 'fig17_path.png', 'fig20_tracking_error.png'):
        assert (run_dir / name).exists(), name
    report = (run_dir / 'report.md').read_text()
    assert '| Mission time' in report
    assert '`/navigation/tracking_error` is not in the bag' not in report
    # the recorder took the high-rate topics at record.yaml's rates (its publishers
    # thinned its connections); this test, another subscriber, got every message
    rates = json.loads((run_dir / 'analysis.json').read_text())['runs'][0]['rates']
    for topic, recorded, published in (('/odom', 50.0, 200.0), ('/imu', 50.0, 150.0),
                                       ('/ground_truth/odom', 50.0, 100.0)):
        row = rates[topic]
        assert (row['nominal_hz'], row['published_hz']) == (recorded, published), row
        assert abs(row['rate_hz'] / recorded - 1.0) < 0.02, (topic, row)
    assert rates['/joint_states']['published_hz'] is None     # recorded whole
    # every figure also as SVG; the time plots' events: room 1 entered, 582 read
    assert (run_dir / 'fig17_path.svg').exists()
    assert (run_dir / 'fig15_wheel_speeds.svg').exists()
    events = json.loads((run_dir / 'analysis.json').read_text())['runs'][0]['events']
    marks = [(e['kind'], e['label']) for e in events]
    assert ('room', 'room1') in marks and ('marker', 'id 582') in marks, events
    assert [e['t'] for e in events if e['kind'] == 'room'] == \
        [e['t'] for e in r['rooms_entered']], events
    assert run.truth_count > 0.9 * 100.0 * r['sim_time_s'], run.truth_count


def test_absent_id_is_not_found_after_all_rooms_and_back_at_base(ros_env, tmp_path):
    run = run_mission(ros_env, tmp_path / 'run', ABSENT_ID, ABSENT_LIMIT, record='false')
    r = run.result
    assert r['outcome'] == 'not_found', r
    assert r['found_in_room'] is None and r['rooms_visited'] == ROOMS, r
    assert ABSENT_ID not in r['ids_seen']
    assert set(ROOM_IDS.values()) <= set(r['ids_seen']), r['ids_seen']
    check_back_at_base_without_contact(run, ABSENT_LIMIT)
