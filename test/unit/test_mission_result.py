"""The mission's result record (apf_explorer.navigation.result): what the navigation node
publishes on mission/result follows the schema the supervisor checks it against."""
import json

import pytest

from apf_explorer.navigation import result as mission_result

from idealrobot import IDEAL_MARKERS, ideal_run
from navconfig import default_mission


@pytest.mark.parametrize("target, outcome", [(26, 'found'), (99, 'not_found')])
def test_a_finished_missions_record_follows_the_schema(target, outcome):
    mission, _ = default_mission(target)
    ideal_run(mission, IDEAL_MARKERS)
    record = mission.result(2.5)
    assert list(record) == list(mission_result.FIELDS)
    assert mission_result.parse(mission_result.dumps(record)) == json.loads(json.dumps(record))
    assert record['outcome'] == outcome and record['wall_time_s'] == 2.5


def test_an_aborted_missions_record_follows_the_schema():
    mission, _ = default_mission(8)
    mission.abort(0.0, "node shut down before the mission ended")   # before its first step
    record = mission_result.check(mission.result())
    assert record['outcome'] == 'aborted' and record['sim_time_s'] is None


@pytest.mark.parametrize("record, why", [
    ([], "expected a JSON object"),
    ({'reason': 'x'}, "no 'outcome'"),
    ({'outcome': 'lost'}, "outcome='lost': expected one of found, not_found, aborted"),
    ({'outcome': None}, "outcome=None: expected one of"),
    ({'outcome': 'found', 'target_id': '8'}, "target_id='8': expected int or null"),
    ({'outcome': 'found', 'local_minima': True}, "local_minima=True: expected int"),
    ({'outcome': 'found', 'path_length_m': None}, "path_length_m=None: expected int or float"),
])
def test_records_off_the_schema_are_refused_in_one_line(record, why):
    with pytest.raises(mission_result.ResultError) as err:
        mission_result.check(record)
    assert why in str(err.value) and '\n' not in str(err.value)


def test_extra_keys_are_kept():
    record = {'outcome': 'aborted', 'reason': 'r', 'failed_node': '/sim', 'contacts': 0}
    assert mission_result.parse(json.dumps(record)) == record


def test_the_record_times_each_room_entered():
    mission, _ = default_mission(99)                   # no target: all three rooms
    trace = ideal_run(mission, IDEAL_MARKERS)
    record = mission_result.check(mission.result())
    # the step a room's exploration begins is the step the mission arrived in it
    first = {}
    for t, _, _, _, _, state, room, _ in trace:
        if state == 'explore':
            first.setdefault(room, t)
    assert [e['room'] for e in record['rooms_entered']] == record['rooms_visited'] \
        == ['room1', 'room2', 'room3']
    for entry in record['rooms_entered']:
        assert entry['t'] == pytest.approx(first[entry['room']], abs=0.006)
