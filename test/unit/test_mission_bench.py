"""bench/mission's ROS-free part (apf_explorer.bench.mission): reading a run
folder (result.json, analysis.json, map.yaml, the bag's ground truth and contacts), the
checks on ground truth and the map scores (issue 15), the goals of issue 5 with the rooms read
from the world, the table, the JSON, the command line; the mission itself replaced by a
stand-in that leaves a run folder (no ROS)."""
import json
import math
import os

import numpy as np
import pytest

from apf_explorer.bench import mission as B
from apf_explorer.bench import runner
from apf_explorer.errors import UserError
from apf_explorer.worlds import generator
from apf_explorer.mapping.mapfile import save_map
from bagtools import synthetic_bag
from mapworld import ORIGIN, RES, SIZE, lidar_map, moved

WORLD = os.path.join(os.path.dirname(__file__), '..', '..', 'worlds', 'rooms.world')
ROOMS = {582: 'room1', 26: 'room2', 8: 'room3'}       # original-world.md


def write_run(folder, marker_id=8, outcome='found', room='room3', sim=170.0, wall=340.0,
              contacts=0, spoil=0, shift=0.0, end=(0.1, 0.05), bag_contacts=(0, 0)):
    """A run folder as the supervisor leaves it: result.json, analysis.json, a bag whose
    ground truth turns on the spot at the base and ends at ``end`` with /sim/contacts
    ``bag_contacts`` (None: no bag), and the true map as a lidar maps it (shifted by
    ``shift`` [m] in x) with ``spoil`` free cells marked occupied."""
    os.makedirs(folder, exist_ok=True)
    result = {'target_id': marker_id, 'outcome': outcome, 'found_in_room': room,
              'rooms_visited': ['room1', 'room2', 'room3'], 'sim_time_s': sim,
              'wall_time_s': wall, 'path_length_m': 80.5, 'local_minima': 1,
              'contacts': contacts}
    with open(os.path.join(folder, 'result.json'), 'w') as fh:
        json.dump(result, fh)
    analysis = {'runs': [{'key_figures': {
        B.ODOM_ERROR_KEY: {'mean': 0.05, 'max': 0.16, 'final': 0.1, 'rms': 0.06},
        B.TRUTH_PATH_KEY: 81.0}}]}
    with open(os.path.join(folder, 'analysis.json'), 'w') as fh:
        json.dump(analysis, fh)
    if bag_contacts is not None:
        synthetic_bag(os.path.join(folder, 'mission.bag'), [(0.0, 0.0)] * 3 + [end],
                      list(bag_contacts))
    truth = B.map_scores.TrueWorld.from_sdf(WORLD)
    data = lidar_map(moved(truth.footprints, dx=shift))
    free = np.argwhere(data == 0)
    for i, j in free[::max(1, len(free) // spoil)][:spoil] if spoil else ():
        data[i, j] = 100
    save_map(os.path.join(folder, 'map'), data.ravel().tolist(), SIZE, SIZE, RES, ORIGIN[0],
             ORIGIN[1], 0.0)
    return int((data == 0).sum())


def test_measure_run_reads_the_run_folder_and_scores_the_map(tmp_path):
    write_run(str(tmp_path / 'a'))
    row = B.measure_run(8, str(tmp_path / 'a'), WORLD, launch_wall=400.0, rooms=ROOMS)
    assert row['outcome'] == 'found' and row['found_in_room'] == 'room3'
    assert row['real_time_factor'] == pytest.approx(0.5)
    assert (row['odom_error_mean_m'], row['odom_error_max_m']) == (0.05, 0.16)
    assert row['path_length_truth_m'] == 81.0 and row['contacts'] == 0
    assert row['home_m'] == pytest.approx(math.hypot(0.1, 0.05), abs=1e-3)
    scores = row['map_scores']
    assert scores['precision'] == 1.0 and scores['recall'] == 1.0 and row['check_ok']
    assert scores['path_poses'] == 2 and scores['seen_wall_cells'] > 100
    # 2 % of the free cells wrongly occupied: the map misses its false-occupied goal
    known = write_run(str(tmp_path / 'a'), bag_contacts=None)    # the free cells
    write_run(str(tmp_path / 'b'), spoil=known // 50)
    row = B.measure_run(8, str(tmp_path / 'b'), WORLD, rooms=ROOMS)
    assert row['map_scores']['false_occupied'] > 0.01 and not row['check_ok']
    assert any(f.startswith('map false-occupied') for f in row['map_failures'])
    # the map 0.3 m off: precision and recall miss
    write_run(str(tmp_path / 'c'), shift=0.3)
    row = B.measure_run(8, str(tmp_path / 'c'), WORLD, rooms=ROOMS)
    assert {f.split(':')[0] for f in row['map_failures']} >= {'map precision >= 95 %',
                                                               'map wall recall >= 90 %'}
    # a folder without anything: no crash, dashes, and the checks fail
    row = B.measure_run(26, str(tmp_path / 'none'), WORLD, rooms=ROOMS)
    assert row['outcome'] == 'no result' and row['map_scores'] is None
    assert row['real_time_factor'] is None and not row['check_ok']
    assert row['home_m'] is None and row['contacts'] is None


def test_the_checks_on_ground_truth_fail_a_run(tmp_path):
    # the supervisor counted 0 contacts, the bag 1; the robot ended 0.8 m from the base
    write_run(str(tmp_path / 'a'), end=(0.8, 0.0), bag_contacts=(0, 1))
    row = B.measure_run(8, str(tmp_path / 'a'), WORLD, rooms=ROOMS)
    assert (row['contacts'], row['contacts_supervisor'], row['contacts_bag']) == (1, 0, 1)
    assert row['checks'] == {'outcome': True, 'room': True, 'home': False, 'contacts': False}
    goals = B.check_goals([row], ROOMS)
    missed = [g[0] for g in B.missed(goals)]
    assert 'id 8: 0 contacts' in missed and 'id 8: home <= 0.5 m (truth)' in missed
    lines = B.table([row], goals)
    row8 = [l for l in lines if l.startswith('|') and 'room3' in l][0]
    assert '1 (0/1) !' in row8 and '0.80 !' in row8 and 'FAIL: ended 0.80 m' in row8
    # no bag: no ground truth, and the supervisor's count alone
    write_run(str(tmp_path / 'b'), bag_contacts=None)
    row = B.measure_run(8, str(tmp_path / 'b'), WORLD, rooms=ROOMS)
    assert row['checks']['home'] is False and row['contacts'] == 0
    assert row['map_scores']['recall'] is None            # no path to see the walls from
    assert 'id 8: map wall recall >= 90 %' in [g[0] for g in B.missed(B.check_goals([row],
                                                                                     ROOMS))]


def good_map(**change):
    """The map_scores of a map that meets its goals, with ``change``."""
    return dict(B.map_scores.MapScores(
        precision=0.99, recall=0.98, false_occupied=0.0005, displacement_m=0.05,
        displacement_max_m=0.09, occupied_cells=4000, precise_cells=3960,
        seen_wall_cells=3000, recalled_wall_cells=2940, known_free_space_cells=150000,
        false_occupied_cells=75, resolution=0.05).as_dict(), **change)


def rows_for(per_id=None):
    per_id = per_id or {}
    base = {582: dict(outcome='found', found_in_room='room1', sim_time_s=45.0, contacts=0),
            26: dict(outcome='found', found_in_room='room2', sim_time_s=125.0, contacts=0),
            8: dict(outcome='found', found_in_room='room3', sim_time_s=170.0, contacts=0)}
    rows = []
    for mid, row in base.items():
        row = dict(dict(row, marker_id=mid, home_m=0.1, map_scores=good_map()),
                   **per_id.get(mid, {}))
        rows.append(row)
    return rows


def test_goals_met_and_missed():
    goals = B.check_goals(rows_for(), ROOMS)
    assert not B.missed(goals) and all(m for _, _, m in goals)
    # too slow, a contact, the wrong room: each one is a missed goal
    for change, what in [({8: dict(sim_time_s=200.5)}, '<= 200 s'),
                         ({26: dict(contacts=1)}, 'id 26: 0 contacts'),
                         ({26: dict(home_m=0.51)}, 'id 26: home <= 0.5 m'),
                         ({26: dict(home_m=None)}, 'id 26: home <= 0.5 m'),
                         ({8: dict(map_scores=good_map(precision=0.94))},
                          'id 8: map precision >= 95 %'),
                         ({8: dict(map_scores=good_map(recall=0.89))},
                          'id 8: map wall recall >= 90 %'),
                         ({8: dict(map_scores=None)}, 'id 8: map precision'),
                         ({582: dict(found_in_room='room2')}, 'id 582: found in room1'),
                         ({8: dict(outcome='aborted', found_in_room=None,
                                   sim_time_s=150.0)}, 'id 8: found in room3')]:
        missed = B.missed(B.check_goals(rows_for(change), ROOMS))
        assert len(missed) >= 1 and any(what in g[0] for g in missed), (change, missed)
    # exactly at the limit is met; without id 8 the time goal is not measured
    assert not B.missed(B.check_goals(rows_for({8: dict(sim_time_s=200.0)}), ROOMS))
    goals = B.check_goals([r for r in rows_for() if r['marker_id'] != 8], ROOMS)
    assert ('id 8: <= 200 s simulated', 'not run', None) in goals and not B.missed(goals)
    # an id that is not in the world must be not_found
    absent = [dict(marker_id=99, outcome='not_found', found_in_room=None, contacts=0,
                   home_m=0.2, map_scores=good_map())]
    assert not B.missed(B.check_goals(absent, ROOMS))
    absent[0]['outcome'] = 'found'
    assert B.missed(B.check_goals(absent, ROOMS))


def test_goals_follow_the_world():
    # another world: its own rooms judge the outcome; issue 5's time goal (about the
    # original world) is not measured there
    moved = {582: 'room1', 26: 'room3', 8: 'room2'}
    rows = rows_for({26: dict(found_in_room='room3'), 8: dict(found_in_room='room2',
                                                              sim_time_s=250.0)})
    goals = B.check_goals(rows, moved, original_world=False)
    assert not B.missed(goals)
    assert ('id 8: <= 200 s simulated', 'another world', None) in goals
    assert B.missed(B.check_goals(rows, ROOMS, original_world=False))
    # rooms unknown: outcomes not judged, contacts still are
    goals = B.check_goals(rows_for({26: dict(contacts=2)}), None, original_world=False)
    outcome = [g for g in goals if g[0].endswith(': outcome')]
    assert len(outcome) == 3 and all(m is None and 'rooms unknown' in got
                                     for _, got, m in outcome)
    assert [g[0] for g in B.missed(goals)] == ['id 26: 0 contacts']
    lines = B.table(rows_for(), goals, original_world=False)
    assert not any('316 s' in line for line in lines)


def test_table_and_json(tmp_path):
    rows = rows_for({8: dict(sim_time_s=212.34, map_scores=good_map(precision=0.98765),
                               odom_error_mean_m=0.0512, real_time_factor=0.4321)})
    goals = B.check_goals(rows, ROOMS)
    lines = B.table(rows, goals)
    header = lines[0]
    for name in ('outcome', 'room', 'sim [s]', 'wall [s]', 'RTF', 'path [m]', 'contacts',
                 'minima', 'odom err mean [m]', 'odom err max [m]', 'map precision',
                 'wall recall', 'false occ.', 'wall displ. p95 / max [m]', 'home [m]',
                 'contacts (sup/bag)'):
        assert name in header
    row8 = [l for l in lines if l.startswith('|') and '| room3 |' in l][0]
    assert '212.3' in row8 and '98.8 %' in row8 and '0.051' in row8 and '0.43' in row8
    assert '98.0 %' in row8 and '0.05 %' in row8 and '0.050 / 0.090' in row8
    assert all(len(l) == len(header) for l in lines[:5])
    assert any('316 s' in l and '212.3 s' in l and '<= 200 s' in l for l in lines)
    assert any(l.startswith('goal id 8: <= 200 s simulated') and l.endswith('MISSED')
               for l in lines)
    doc = B.to_json(rows, goals, {'ids': [582, 26, 8]})
    path = str(tmp_path / 'out' / 'mission.json')
    B.write_json(path, doc)               # apf_explorer.jsonio's
    back = json.load(open(path))
    assert back['all_goals_met'] is False and back['missions'][2]['sim_time_s'] == 212.34
    assert back['goal']['sim_time_limit_s'] == 200.0 and back['goal']['report_sim_time_s']
    assert [g['met'] for g in back['goals']].count(False) == 1


def test_parse_ids():
    assert B.parse_ids('582,26 8') == [582, 26, 8]
    for bad in ('', 'x', '1024', '-1'):
        with pytest.raises(UserError) as err:
            B.parse_ids(bad)
        assert '--ids' in str(err.value) and '\n' not in str(err.value)


def fake_mission(calls, outcome='found', room=None, lockstep=('/odom', '/navigation/setpoint')):
    """Stands in for runner.run_mission: records its arguments, leaves a run folder."""
    def run(marker_id, run_dir, wall_timeout, world=None, read_params=(), log=print, **kw):
        calls.append(dict(marker_id=marker_id, run_dir=run_dir, world=world,
                          read_params=list(read_params)))
        write_run(run_dir, marker_id=marker_id, outcome=outcome,
                  room=room or ROOMS.get(marker_id))
        params = {B.LOCKSTEP_PARAM: list(lockstep)} if lockstep is not None else {}
        return runner.MissionRun(0, False, 12.3, params, [], run_dir + '/ros/mission.log')
    return run


def test_main_runs_the_absolute_world_and_records_lockstep_and_machine(tmp_path,
                                                                       monkeypatch):
    calls = []
    monkeypatch.setattr(B, 'run_mission', fake_mission(calls))
    monkeypatch.chdir(os.path.dirname(WORLD))
    out = str(tmp_path / 'mission.json')
    status = B.main(['--ids', '582,26', '--world', 'rooms.world', '--runs-dir',
                     str(tmp_path / 'runs'), '--out', out])
    assert status == 0
    assert [c['world'] for c in calls] == [os.path.abspath(WORLD)] * 2
    assert all(c['read_params'] == [B.LOCKSTEP_PARAM] for c in calls)
    doc = json.load(open(out))
    meta = doc['meta']
    assert meta['world'] == os.path.abspath(WORLD) and meta['original_world'] is True
    assert meta['lockstep_topics'] == ['/odom', '/navigation/setpoint']
    assert meta['marker_rooms'] == {str(k): v for k, v in ROOMS.items()}
    assert meta['machine']['cores'] >= 1 and meta['machine']['model']
    assert len(meta['machine']['loadavg']) == len(meta['machine']['loadavg_start']) == 3
    assert [m['launch_wall_s'] for m in doc['missions']] == [12.3, 12.3]


def test_main_with_a_generated_world_reads_its_metadata(tmp_path, monkeypatch):
    path = str(tmp_path / 'w.world')
    gen = generator.generate_world(5)
    generator.save(gen, path)
    rooms = generator.marker_rooms(path)
    calls = []
    monkeypatch.setattr(B, 'run_mission', fake_mission(calls, room=rooms[582], lockstep=None))
    out = str(tmp_path / 'mission.json')
    status = B.main(['--ids', '582', '--world', path, '--runs-dir', str(tmp_path / 'runs'),
                     '--out', out])
    doc = json.load(open(out))
    assert status == 0 and doc['meta']['original_world'] is False
    assert doc['meta']['lockstep_topics'] is None      # not read: not claimed
    assert {'goal': 'id 8: <= 200 s simulated', 'measured': 'another world',
            'met': None} in doc['goals']


def test_main_rejects_a_missing_world(tmp_path):
    with pytest.raises(UserError, match='--world nowhere.world: no such file'):
        B.main(['--world', 'nowhere.world', '--out', str(tmp_path / 'x.json')])
