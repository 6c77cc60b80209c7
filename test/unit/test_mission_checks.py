"""Mission checks on ground truth (issue 15, apf_explorer.analysis.mission_checks), shared by
bench/mission and bench/montecarlo: outcome, room, home within 0.5 m by the bag's
/ground_truth/odom, contacts the larger of the supervisor's and the bag's /sim/contacts;
on synthetic results and a synthetic bag (no simulator)."""
import json
import math
import os

import numpy as np
import pytest

from apf_explorer.analysis import mission_checks as C
from apf_explorer.errors import UserError
from apf_explorer.worlds import generator
from bagtools import synthetic_bag

WORLD = os.path.join(os.path.dirname(__file__), '..', '..', 'worlds', 'rooms.world')
BASE = (0.0, 0.0)


def track(points, dt=0.1):
    p = np.asarray(points, dtype=float)
    return C.Track(dt * np.arange(len(p)), p[:, 0], p[:, 1], np.zeros(len(p)))


HOME = track([(3.0, 0.0), (1.0, 0.0), (0.3, 0.2)])       # ends 0.36 m from the base


def result(outcome='found', room='room3', contacts=0):
    return {'outcome': outcome, 'found_in_room': room, 'contacts': contacts, 'reason': 'r'}


def test_a_mission_that_came_home_without_contact_passes():
    c = C.check_mission('found', 'room3', result(), HOME, BASE, 0)
    assert c.ok and c.failures() == []
    assert c.home_m == pytest.approx(math.hypot(0.3, 0.2), abs=1e-3)
    assert (c.contacts, c.contacts_supervisor, c.contacts_bag) == (0, 0, 0)
    assert c.as_dict()['checks'] == {k: True for k in C.CHECKS}


@pytest.mark.parametrize('args, failed, why', [
    (('found', 'room3', result('aborted', None), HOME, BASE, 0), {'outcome', 'room'},
     'outcome aborted, expected found'),
    (('found', 'room3', result(room='room2'), HOME, BASE, 0), {'room'},
     'found in room2, the marker is in room3'),
    (('not_found', None, result(), HOME, BASE, 0), {'outcome'}, 'expected not_found'),
    (('found', 'room3', result(), track([(0.0, 0.0), (0.45, 0.3)]), BASE, 0), {'home'},
     'ended 0.54 m from the base'),
    (('found', 'room3', result(), HOME, (3.0, 0.0), 0), {'home'}, 'from the base'),
    (('found', 'room3', result(), None, BASE, 0), {'home'}, 'no ground truth'),
    # the supervisor says 0 (its subscription never connected), the bag saw 2
    (('found', 'room3', result(contacts=0), HOME, BASE, 2), {'contacts'},
     '2 contact(s) (supervisor 0, bag 2)'),
    (('found', 'room3', result(contacts=1), HOME, BASE, 0), {'contacts'}, '1 contact(s)'),
    (('found', 'room3', result(contacts=None), HOME, BASE, None), {'contacts'},
     'contacts unknown'),
    (('found', 'room3', None, HOME, BASE, 0), {'outcome', 'room'}, 'no result.json'),
])
def test_each_check_fails_on_its_own(args, failed, why):
    c = C.check_mission(*args)
    assert not c.ok and set(c.failed) == failed, c.failed
    assert any(why in f for f in c.failures()), c.failures()


def test_rooms_unknown_judges_neither_outcome_nor_room_but_home_and_contacts():
    assert C.check_mission(None, None, result('found', 'room9'), HOME, BASE, 0).ok
    c = C.check_mission(None, None, result(), track([(2.0, 0.0)]), BASE, 0)
    assert set(c.failed) == {'home'}
    # the bag's count alone is enough; the larger of the two is taken
    assert C.check_mission('found', 'room3', result(contacts=None), HOME, BASE, 0).ok
    assert C.check_mission('found', 'room3', result(contacts=3), HOME, BASE, 1).contacts == 3


def test_table_cells_mark_the_failed_checks():
    c = C.check_mission('found', 'room3', result(), HOME, BASE, 2)
    row = C.row_fields(c)
    assert C.contacts_cell(row) == '2 (0/2)'
    assert C.marked(row, 'contacts', '2') == '2 !' and C.marked(row, 'home', '0.36') == '0.36'
    # a row of an older result file: shown as it is
    assert C.contacts_cell({'contacts': 0}) == '0' and C.marked({}, 'home', 'x') == 'x'


def test_the_bag_gives_the_final_position_and_the_largest_contact_count(tmp_path):
    bag = synthetic_bag(str(tmp_path / 'mission.bag'), [(2.0, 1.0), (1.0, 0.5), (0.4, 0.3)],
                        [0, 0, 1, 1])
    truth = C.read_bag_truth(C.bag_of(str(tmp_path)))
    assert truth.note is None and truth.contacts == 1
    assert truth.track.final == pytest.approx((0.4, 0.3))
    assert truth.track.poses()[:, 2] == pytest.approx(0.5)
    c = C.check_mission('found', 'room3', result(contacts=0), truth.track, BASE,
                        truth.contacts)
    assert set(c.failed) == {'contacts'} and c.home_m == pytest.approx(0.5)
    # result.json may name the bag; a folder without one says so
    assert C.bag_of('/x', {'bag': bag}) == bag
    empty = C.read_bag_truth(str(tmp_path / 'none.bag'))
    assert empty.track is None and empty.contacts is None and 'no bag' in empty.note


def test_a_bag_without_contacts_says_so(tmp_path):
    synthetic_bag(str(tmp_path / 'mission.bag'), [(0.0, 0.0)], [])
    truth = C.read_bag_truth(str(tmp_path / 'mission.bag'))
    assert truth.contacts is None and truth.note == 'not in the bag: /sim/contacts'


def test_the_base_of_a_world(tmp_path):
    assert C.world_base(os.path.abspath(WORLD)) == (0.0, 0.0)       # rooms.mission.yaml
    corridor = os.path.join(os.path.dirname(WORLD), 'corridor.world')
    assert C.world_base(corridor) == (-6.0, 0.5)                     # corridor.mission.yaml
    path = str(tmp_path / 'w.world')
    gen = generator.generate_world(5)
    generator.save(gen, path)
    assert C.world_base(path) == tuple(gen.metadata['base'])
    # the world's mission file wins over the generator's metadata; a world generated
    # before worlds had mission files: its metadata
    with open(str(tmp_path / 'w.json'), 'w') as fh:
        json.dump(dict(gen.metadata, base=[1.5, -2.0]), fh)
    assert C.world_base(path) == tuple(gen.metadata['base'])
    os.remove(str(tmp_path / 'w.mission.yaml'))
    assert C.world_base(path) == (1.5, -2.0)
    # neither: the default, else one line naming the missing file
    os.remove(str(tmp_path / 'w.json'))
    assert C.world_base(path, default=(2.0, 3.0)) == (2.0, 3.0)
    with pytest.raises(UserError, match=r"w\.world: the world has no mission file"):
        C.world_base(path)


def test_the_recorder_keeps_the_contacts():
    # the bag's count needs /sim/contacts in the mission's bag (config/record.yaml)
    import yaml
    cfg = yaml.safe_load(open(os.path.join(os.path.dirname(WORLD), '..', 'config',
                                           'record.yaml')))
    assert C.CONTACTS_TOPIC in cfg['topics'] and C.GT_TOPIC in cfg['topics']
