"""A world's own mission file (apf_explorer.worlds.mission): the shipped worlds carry
theirs, every marker of theirs lies in one of their rooms, a polygon interior works as a
box does, and every wrong file is one line naming the file and the key."""
import os

import pytest

from apf_explorer.worlds import mission as M
from apf_explorer.worlds.sdf_reader import load_world

WORLDS = os.path.join(os.path.dirname(__file__), '..', '..', 'worlds')
ROOMS = os.path.join(WORLDS, 'rooms.world')
CORRIDOR = os.path.join(WORLDS, 'corridor.world')


def test_rooms_world_carries_config_navigations_old_rooms():
    """The values config/navigation.yaml held before the rooms moved beside the world."""
    m = M.mission_of(ROOMS)
    assert m.navigation_rooms() == [
        {'name': 'room1', 'goal': [7.8, -2.5], 'direction': [0.0, -1.0], 'max_steps': 8},
        {'name': 'room2', 'goal': [-7.5, -1.5], 'direction': [0.0, -1.0], 'max_steps': 8},
        {'name': 'room3', 'goal': [7.5, 8.0], 'direction': [0.0, -1.0], 'max_steps': 8}]
    assert m.base == (0.0, 0.0) and m.spawn == (0.0, 0.0, 0.0)
    assert m.marker_rooms(load_world(ROOMS)) == {582: 'room1', 26: 'room2', 8: 'room3'}


@pytest.mark.parametrize('world', ['rooms.world', 'trap.world', 'corridor.world'])
def test_every_shipped_mission_world_has_each_marker_in_a_room(world):
    path = os.path.join(WORLDS, world)
    w = load_world(path)
    m = M.mission_of(path)
    from apf_explorer.worlds.derived import aruco_markers
    assert sorted(m.marker_rooms(w)) == sorted(a.id for a in aruco_markers(w))
    for r in m.rooms:                  # the arrival point is inside, off the walls
        assert r.contains(r.arrival)


def test_corridor_world_two_rooms_on_one_side_one_on_the_other():
    m = M.mission_of(CORRIDOR)
    assert [r.name for r in m.rooms] == ['south_west', 'north', 'south_east']
    assert m.marker_rooms(load_world(CORRIDOR)) == {101: 'south_west', 202: 'north',
                                                    303: 'south_east'}
    south = [r for r in m.rooms if r.box[3] < 0]
    assert len(south) == 2 and m.room('north').box[2] > 0
    assert m.spawn == (-6.0, 0.5, 0.0) and m.base == (-6.0, 0.5)
    assert m.room('north').direction == (0.0, 1.0)


def test_a_polygon_interior_contains_as_the_box_does():
    doc = {'rooms': [{'name': 'L', 'arrival': [1, 1],
                      'interior': [[0, 0], [4, 0], [4, 1.5], [1.5, 1.5], [1.5, 4], [0, 4]]}]}
    room = M.parse_mission(doc).rooms[0]
    assert room.box is None
    assert room.contains((1, 3)) and room.contains((3, 1)) and not room.contains((3, 3))
    assert room.contains((4.03, 1), tolerance=0.05) and not room.contains((4.1, 1), 0.05)
    clockwise = dict(doc['rooms'][0], interior=doc['rooms'][0]['interior'][::-1])
    assert M.parse_mission({'rooms': [clockwise]}).rooms[0].interior == room.interior


def test_defaults_base_is_the_spawn():
    m = M.parse_mission({'rooms': [{'name': 'a', 'interior': [0, 2, 0, 2], 'arrival': [1, 1]}],
                         'spawn': {'x': 0.5, 'yaw': 1.0}})
    assert m.spawn == (0.5, 0.0, 1.0) and m.base == (0.5, 0.0)
    assert m.rooms[0].direction == (0.0, -1.0) and m.rooms[0].max_steps == 10


def test_written_and_read_back_the_same(tmp_path):
    m = M.mission_of(CORRIDOR)
    back = M.write_mission(str(tmp_path / 'c.mission.yaml'), m, 'a comment\nof two lines')
    assert (back.rooms, back.base, back.spawn) == (m.rooms, m.base, m.spawn)
    assert (tmp_path / 'c.mission.yaml').read_text().startswith('# a comment\n# of two lines\n')


ROOM = {'name': 'a', 'interior': [0, 2, 0, 2], 'arrival': [1, 1]}


@pytest.mark.parametrize('doc, message', [
    ('[1, 2]', "expected a mapping with rooms, base, spawn, got [1, 2]"),
    ('rooms: []', "rooms: expected a non-empty list of rooms"),
    ('{rooms: [%s], doors: 1}', "unknown key doors (accepted: rooms, base, spawn)"),
    ('rooms: [{name: a, arrival: [1, 1]}]', "rooms[0]: interior missing"),
    ('rooms: [{name: a, interior: [0, 2, 0, 2], arrival: [1, 1], door: 2}]',
     "rooms[0]: unknown key door (accepted: name, interior, arrival, direction, max_steps)"),
    ('rooms: [%s, %s]', "rooms[1].name: 'a': a second room of that name"),
    ('rooms: [{name: base, interior: [0, 2, 0, 2], arrival: [1, 1]}]',
     "rooms[0].name: expected a non-empty name other than 'base', got 'base'"),
    ('rooms: [{name: a, interior: [2, 0, 0, 2], arrival: [1, 1]}]',
     "rooms[0].interior: box [2, 0, 0, 2]: expected [x_min, x_max, y_min, y_max]"),
    ('rooms: [{name: a, interior: [[0, 0], [1, 1]], arrival: [1, 1]}]',
     "rooms[0].interior: expected a box [x_min, x_max, y_min, y_max] or a polygon"),
    ('rooms: [{name: a, interior: [[0, 0], [1, 1], [2, x]], arrival: [1, 1]}]',
     "rooms[0].interior[2]: expected [x, y], two finite numbers, got [2, 'x']"),
    ('rooms: [{name: a, interior: [[0, 0], [1, 1], [2, 2]], arrival: [1, 1]}]',
     "rooms[0].interior: the polygon has no area"),
    ('rooms: [{name: a, interior: [0, 2, 0, 2], arrival: [1.0]}]',
     "rooms[0].arrival: expected [x, y], two finite numbers, got [1.0]"),
    ('rooms: [{name: a, interior: [0, 2, 0, 2], arrival: [3, 1]}]',
     "rooms[0].arrival: (3, 1) is not inside the room's interior"),
    ('rooms: [{name: a, interior: [0, 2, 0, 2], arrival: [1, 1], direction: [0, 0]}]',
     "rooms[0].direction: expected a non-zero vector, got [0.0, 0.0]"),
    ('rooms: [{name: a, interior: [0, 2, 0, 2], arrival: [1, 1], max_steps: -1}]',
     "rooms[0].max_steps: expected an integer >= 0, got -1"),
    ('{rooms: [%s], base: [.nan, 0]}', "base: expected [x, y], two finite numbers"),
    ('{rooms: [%s], spawn: [0, 0, 0]}', "spawn: expected {x, y, yaw} [m, m, rad], got [0, 0, 0]"),
    ('{rooms: [%s], spawn: {x: a}}', "spawn.x: expected a finite number, got 'a'"),
    ('rooms: [', "cannot read the mission file: while parsing"),
])
def test_a_wrong_file_is_one_line_naming_file_and_key(tmp_path, doc, message):
    room = '{name: a, interior: [0, 2, 0, 2], arrival: [1, 1]}'
    path = tmp_path / 'w.mission.yaml'
    path.write_text(doc.replace('%s', room))
    with pytest.raises(M.MissionError) as err:
        M.load_mission(str(path))
    text = str(err.value)
    assert text.startswith(str(path) + ': ') and message in text and '\n' not in text, text


def test_overlapping_rooms_holding_a_marker_are_an_error(tmp_path):
    doc = {'rooms': [dict(ROOM, name='a', interior=[5, 10, -10, 0], arrival=[7, -2]),
                     dict(ROOM, name='b', interior=[6, 10, -10, 0], arrival=[7, -3])]}
    m = M.parse_mission(doc, 'x.mission.yaml')
    with pytest.raises(M.MissionError, match=r"x\.mission\.yaml: marker 582 .* in rooms a "
                                             r"and b: interiors overlap"):
        m.marker_rooms(load_world(ROOMS))


def test_command_line(capsys, tmp_path):
    assert M.main([CORRIDOR]) == 0
    out = capsys.readouterr().out
    assert 'south_west: arrival (-2.5, -4), direction (0, -1), max_steps 6; markers 101' in out
    assert M.main(['--spawn', 'x', CORRIDOR]) == 0 and capsys.readouterr().out == '-6.0\n'
    assert M.main(['--spawn', 'yaw', os.path.join(WORLDS, 'empty.world')]) == 0
    assert capsys.readouterr().out == '0.0\n'            # no mission file: the origin
    with pytest.raises(M.MissionError, match=r"empty\.world: the world has no mission file"):
        M.main([os.path.join(WORLDS, 'empty.world')])
