"""The marker-search mission (apf_explorer.navigation.mission) and the node's parameter
and marker-id handling (apf_explorer.navigation.node), without ROS.

Two stand-ins for the simulator: an *ideal* robot (idealrobot.py) that is wherever the
setpoints say (fast: checks the mission's transitions), and the kinematic world of
kinematic_world.py (unicycle, lidar cast against the rooms' walls, marker visibility)
for exploration, clearance and local-minimum escapes.
"""
import io
import json
import math
import os
import types

from idealrobot import (IDEAL_MARKERS, INC, WORLD, fallback_mission, hold, ideal_run,
                        raster, two_gap_grid, u_trap)
from kinematic_world import LASER_POSE, Geometry, run_mission
from navconfig import ROOMS, default_mission, yaml_store
import numpy as np
import pytest

from apf_explorer.navigation import node as navnode
from apf_explorer.navigation.activities import oscillating
from apf_explorer.navigation.mission import (PolarMemory, Room, Scan, parse_marker_id,
                                             parse_rooms)
from apf_explorer.errors import UserError
from apf_explorer.params import ParamError

HERE = os.path.dirname(__file__)
ROOT = os.path.join(HERE, '..', '..')


# ------------------------------------------------------------------ ideal robot


@pytest.mark.parametrize("target, room, visited, seen", [
    (582, 'room1', ['room1'], [582]),
    (26, 'room2', ['room1', 'room2'], [582, 26]),
    (8, 'room3', ['room1', 'room2', 'room3'], [582, 26, 8]),
])
def test_each_target_is_found_in_its_room_then_home(target, room, visited, seen):
    mission, _ = default_mission(target)
    trace = ideal_run(mission, IDEAL_MARKERS)
    assert mission.done and mission.outcome == 'found'
    assert mission.found_in_room == room
    assert mission.rooms_visited == visited
    # the earlier rooms' ids were read (and ended those rooms) before the target's
    assert mission.ids_seen == seen
    assert mission.result()['ids_seen'] == seen
    t, x, y = trace[-1][:3]
    assert math.hypot(x, y) < 0.3                      # home at the base
    res = mission.result(1.0)
    assert res['outcome'] == 'found' and res['target_id'] == target
    assert res['sim_time_s'] == pytest.approx(t, abs=0.02)
    assert res['path_length_m'] > 2 * math.hypot(7.8, 2.5) - 1.0
    # a non-target id ended its room at once: the robot never went deeper than it
    for other, (_, my) in IDEAL_MARKERS.items():
        if other == target:
            continue
        name = {582: 'room1', 26: 'room2', 8: 'room3'}[other]
        ys = [p[2] for p in trace if p[5] == 'explore' and p[6] == name]
        if ys:
            assert min(ys) > my - 1.0


def test_unknown_id_explores_every_room_and_is_not_found():
    mission, _ = default_mission(99)
    trace = ideal_run(mission, IDEAL_MARKERS)
    assert mission.outcome == 'not_found' and mission.found_in_room is None
    assert mission.rooms_visited == ['room1', 'room2', 'room3']
    assert mission.ids_seen == [582, 26, 8]
    assert math.hypot(*trace[-1][1:3]) < 0.3
    assert mission.status.startswith('done')


def test_unread_room_ends_after_max_steps_and_turns_360_deg_each_time():
    rooms = [Room('only', (3.0, 0.0), (0.0, -1.0), max_steps=2)]
    mission, _ = default_mission(5, rooms=rooms)
    trace = ideal_run(mission, {})
    assert mission.outcome == 'not_found'
    rotating = [p for p in trace if p[4] == 'rotate']
    w = mission.cfg.rotate_speed
    turns = len(rotating) * 0.01 * w / (2 * math.pi)
    assert turns == pytest.approx(3.0, abs=0.05)      # arrival + 2 steps, one turn each
    ys = [p[2] for p in trace if p[5] == 'explore']
    assert min(ys) == pytest.approx(-2 * mission.cfg.explore_step, abs=0.35)


def test_zigzag_alternates_toward_the_side_walls_and_stops_at_the_far_one():
    # a room 4.8 m wide (x -2.4..2.4 around the arrival point), far wall at y = -9
    segs = [(-2.4, 1.0, -2.4, -9.0), (2.4, 1.0, 2.4, -9.0), (-2.4, -9.0, 2.4, -9.0)]
    room = Geometry(segs)
    rooms = [Room('box', (0.0, 0.0), (0.0, -1.0), max_steps=10)]
    mission, _ = default_mission(5, rooms=rooms, side_clearance=1.5, max_lateral=2.0)
    trace = ideal_run(mission, {}, geometry=room, t_max=300.0)
    goals = []
    for p in trace:
        if p[5] == 'explore' and p[7] is not None and (not goals or goals[-1] != p[7]):
            goals.append(p[7])
    lateral = [g[0] for g in goals]
    assert len(lateral) >= 4
    signs = [math.copysign(1, v) for v in lateral if abs(v) > 0.3]
    assert all(a != b for a, b in zip(signs, signs[1:]))          # left, right, left ...
    assert all(0.5 <= abs(v) <= 2.4 - 1.5 + 0.15 for v in lateral if abs(v) > 0.3)
    assert min(g[1] for g in goals) > -9.0 + 1.2                  # stops before the far wall
    assert mission.outcome == 'not_found'


def test_target_read_in_transit_counts_for_that_room():
    mission, _ = default_mission(582)
    ideal_run(mission, {582: (4.0, -1.3)})             # on the way to room 1
    assert mission.outcome == 'found' and mission.found_in_room == 'room1'
    assert mission.rooms_visited == []


def test_time_limit_aborts():
    mission, _ = default_mission(8, max_time=20.0)
    ideal_run(mission, IDEAL_MARKERS)
    assert mission.done and mission.outcome == 'aborted'
    assert 'time limit' in mission.reason
    assert mission.result()['outcome'] == 'aborted'


# ------------------------------------------------------------------ lidar helpers


def test_scan_free_distance_and_polar_memory():
    r = np.full(720, np.inf)
    r[300:420] = 1.0                                   # something 1 m ahead of the laser
    scan = Scan(r, -1.57, INC, (0.0, 0.0, 0.0), LASER_POSE, 0.1, 30.0)
    assert scan.free_distance((0.0, 0.0), 0.0, math.radians(5)) == pytest.approx(1.15, abs=0.01)
    assert scan.free_distance((0.0, 0.0), math.pi / 2, math.radians(5)) > 29.0
    assert scan.free_distance((0.0, 0.0), math.pi, math.radians(5)) is None   # behind
    assert scan.min_range_toward(0.0, math.radians(10)) == pytest.approx(1.0)
    assert scan.min_range_toward(math.pi, math.radians(10)) is None
    mem = PolarMemory((0.0, 0.0))
    for yaw in np.linspace(0, 2 * math.pi, 8, endpoint=False):
        mem.add(Scan(np.full(720, 2.0), -1.57, INC, (0.0, 0.0, yaw), (0, 0, 0), 0.1, 30.0))
    assert mem.coverage() == 1.0
    assert mem.free_distance(-math.pi / 2, math.radians(10)) == pytest.approx(2.0)


# ------------------------------------------------------------------ kinematic world


@pytest.fixture(scope='module')
def rooms_geometry():
    return Geometry.from_world(WORLD)


def test_kinematic_mission_582_room1_no_contact(rooms_geometry):
    mission, controller = default_mission(582)
    res = run_mission(mission, controller, rooms_geometry, t_max=200.0)
    assert mission.outcome == 'found' and mission.found_in_room == 'room1'
    assert res['min_clearance'] > 0.15
    x, y, _ = res['robot'].pose
    assert math.hypot(x, y) < 0.3


def test_kinematic_room_explored_to_its_far_side(rooms_geometry):
    geometry = Geometry.from_world(WORLD)
    geometry.markers = []                              # nothing to read: explore it all
    mission, controller = default_mission(99, rooms=[ROOMS[0]])
    goals, details = [], set()

    def record(t, robot, m, cmd):
        details.add(m.detail)
        if cmd.goal:
            goals.append(cmd.goal)
    res = run_mission(mission, controller, geometry, t_max=300.0, on_step=record)
    assert mission.outcome == 'not_found'
    assert any('far side reached' in d for d in details)
    deepest = min(g[1] for g in goals if g[0] > 5.5)
    # the far wall is at y = -9.9: stop about far_side_distance before it
    assert -9.9 + 1.2 < deepest < -9.9 + 2.6
    assert res['min_clearance'] > 0.15


def test_local_minimum_is_escaped_and_the_goal_reached():
    rooms = [Room('behind', (6.0, 0.0), (1.0, 0.0), max_steps=0)]
    mission, controller = default_mission(1, rooms=rooms)
    reached = []
    run_mission(mission, controller, u_trap(), t_max=300.0,
                on_step=lambda t, r, m, c: reached.append(t) if m.rooms_visited and not reached else None)
    assert reached, "the robot stayed trapped"
    assert mission.minima, "no local minimum was detected in the trap"
    assert mission.minima[0].escape == 'bracket'
    assert mission.outcome == 'not_found'            # then home through the trap again


# ------------------------------------------------------------------ parameters and id


@pytest.mark.parametrize("value, expected", [(8, 8), ("26", 26), (" 582 ", 582), (0, 0),
                                             (1023, 1023), (8.0, 8)])
def test_marker_id_accepted(value, expected):
    assert parse_marker_id(value) == expected


@pytest.mark.parametrize("value, why", [("abc", "not an integer"), (-1, "out of range"),
                                        (5000, "out of range"), (8.5, "not an integer"),
                                        (True, "expected"), ([8], "expected"),
                                        ("", "not an integer")])
def test_marker_id_refused_in_one_line(value, why):
    with pytest.raises(ParamError) as err:
        parse_marker_id(value, 'parameter ~marker_id')
    msg = str(err.value)
    assert why in msg and '0..1023' in msg and '~marker_id' in msg and '\n' not in msg


class Tty(io.StringIO):
    def isatty(self):
        return True


@pytest.mark.parametrize("param", ['', 'ask', ' ASK '])
def test_marker_id_asked_on_a_terminal_until_valid(param):
    out = io.StringIO()
    got = navnode.resolve_marker_id(lambda n, d=None: param, Tty("abc\n-5\n26\n"), out)
    assert got == 26
    text = out.getvalue()
    assert text.count(navnode.PROMPT) == 3
    assert "not an integer" in text and "out of range" in text


def test_marker_id_unset_without_terminal_or_bad_param_is_an_error():
    with pytest.raises(ParamError, match="not a terminal"):
        navnode.resolve_marker_id(lambda n, d=None: '', io.StringIO("8\n"), io.StringIO())
    with pytest.raises(ParamError, match="'ask' and stdin is not a terminal"):
        navnode.resolve_marker_id(lambda n, d=None: 'ask', io.StringIO("8\n"), io.StringIO())
    with pytest.raises(ParamError, match="~marker_id"):
        navnode.resolve_marker_id(lambda n, d=None: 'abc', Tty("8\n"), io.StringIO())
    with pytest.raises(ParamError, match="end of input"):
        navnode.resolve_marker_id(lambda n, d=None: '', Tty(""), io.StringIO())


def test_yaml_defaults_and_report_profile():
    cfg = navnode.read_params(yaml_store())
    assert [r.name for r in cfg['mission']['rooms']] == ['room1', 'room2', 'room3']
    assert cfg['mission']['rooms'][0].goal == (7.8, -2.5)
    assert cfg['mission']['base'] == (0.0, 0.0)
    rep = navnode.read_params(yaml_store('report'))
    g, c, m = rep['gains'], rep['controller'], rep['mission']
    assert (g['k_a'], g['k_r'], g['k_d']) == (1.6, 0.08, 2.5)
    assert (c['b'], c['k1'], c['k2']) == (0.1, 0.1, 0.1)
    assert g['sector'] == pytest.approx(math.pi / 2)
    assert m['rotate_speed'] == 0.5 and m['explore_step'] == 1.0
    assert c['max_wheel_accel'] == 0.0


@pytest.mark.parametrize("overrides, name", [
    ({'profile': 'fast'}, '~profile'),
    ({'k_a': -1.0}, '~k_a'),
    ({'world': ''}, '~world'),                            # and no ~rooms: nothing to visit
    ({'rooms': [{'name': 'a', 'goal': [1, 'x']}]}, '~rooms[0].goal'),
    ({'rooms': [{'name': 'a', 'goal': [1, 2], 'door': 3}]}, '~rooms[0]'),
    ({'base': [0]}, '~base'),
    ({'escape_side_rule': 'left'}, '~escape_side_rule'),
    ({'random_min': 3.0, 'random_max': 2.0}, '~random_min'),
    ({'max_stale_time': 0.2}, '~max_stale_time'),          # not above stale_timeout
    ({'max_stale_time': -1.0}, '~max_stale_time'),
])
def test_bad_parameters_are_one_line_errors(overrides, name):
    with pytest.raises(ParamError) as err:
        navnode.read_params(yaml_store(**overrides))
    assert name in str(err.value) and '\n' not in str(err.value)


def test_the_rooms_and_base_are_the_worlds_unless_set():
    cfg = navnode.read_params(yaml_store())['mission']          # rooms.world's own
    assert [(r.name, r.goal, r.max_steps) for r in cfg['rooms']] == [
        ('room1', (7.8, -2.5), 8), ('room2', (-7.5, -1.5), 8), ('room3', (7.5, 8.0), 8)]
    assert cfg['base'] == (0.0, 0.0)
    corridor = os.path.join(ROOT, 'worlds', 'corridor.world')
    cfg = navnode.read_params(yaml_store(world=corridor))['mission']
    assert [(r.name, r.goal, r.direction) for r in cfg['rooms']] == [
        ('south_west', (-2.5, -4.0), (0.0, -1.0)), ('north', (4.75, 3.5), (0.0, 1.0)),
        ('south_east', (4.75, -3.5), (0.0, -1.0))]
    assert cfg['base'] == (-6.0, 0.5)
    # ~rooms (config:= or the YAML) replaces the world's rooms, ~base its base, each alone
    cfg = navnode.read_params(yaml_store(world=corridor, rooms=[{'name': 'a', 'goal': [1, 2]}]))
    assert [r.name for r in cfg['mission']['rooms']] == ['a']
    assert cfg['mission']['base'] == (-6.0, 0.5)
    cfg = navnode.read_params(yaml_store(world=corridor, base=[1.0, 1.0]))['mission']
    assert cfg['base'] == (1.0, 1.0) and cfg['rooms'][0].name == 'south_west'


def test_a_world_without_a_mission_file_is_one_line(tmp_path):
    world = tmp_path / 'mine.world'
    world.write_text(open(WORLD).read())
    with pytest.raises(UserError) as err:
        navnode.read_params(yaml_store(world=str(world)))
    assert str(err.value) == (
        "%s: the world has no mission file (mine.mission.yaml beside it: its rooms, base "
        "and spawn pose; README 'Your own world')" % world)
    (tmp_path / 'mine.mission.yaml').write_text('rooms: [{name: a, arrival: [1, 2]}]\n')
    with pytest.raises(UserError, match=r"mine\.mission\.yaml: rooms\[0\]: interior missing"):
        navnode.read_params(yaml_store(world=str(world)))


def test_parse_rooms_defaults():
    rooms = parse_rooms([{'name': 'r', 'goal': [1, 2]}, {'name': 's', 'goal': [0, 0],
                                                         'direction': [3, 4], 'max_steps': 2}])
    assert rooms[0].direction == (0.0, -1.0) and rooms[0].max_steps == 10
    assert rooms[1].direction == pytest.approx((0.6, 0.8)) and rooms[1].max_steps == 2
    with pytest.raises(ParamError, match='unique'):
        parse_rooms([{'name': 'r', 'goal': [1, 2]}, {'name': 'r', 'goal': [0, 0]}])


# ------------------------------------------------------- a thread's error ends the mission
class FakePublisher:
    def __init__(self):
        self.sent = []

    def publish(self, msg):
        self.sent.append(msg.data)


def bare_node(monkeypatch, tmp_path, planner, controller):
    """A NavigationNode without ROS (rospy's clock and logging faked) whose planner and
    controller loops are ``planner`` and ``controller``."""
    import threading
    from apf_explorer import inputcheck
    from apf_explorer.navigation.idconfirm import IdConfirmation
    from apf_explorer.navigation.safety import CatchUp, InputWatch
    node = navnode.NavigationNode.__new__(navnode.NavigationNode)
    node.mission, _ = default_mission(8)
    node.cfg = {'result_file': str(tmp_path / 'result.json')}
    node._lock, node._status_lock = threading.Lock(), threading.Lock()
    node._finished = threading.Event()
    node._failure = node._exit_reason = node._wall_start = node._status_text = None
    node.watch = InputWatch(0.3)
    node._arrived = threading.Condition(node._lock)
    node.catchup = CatchUp(node.watch, ('/odom', '/scan'), 0.1, 1.0)
    node.refusals = inputcheck.Refusals()
    node._confirm = IdConfirmation(2, 5)
    for name in ('p_left', 'p_right', 'p_status', 'p_result'):
        setattr(node, name, FakePublisher())
    node._planner_loop, node._controller_loop = planner, controller
    errors = []
    monkeypatch.setattr(navnode.rospy, 'get_time', lambda: 12.5)
    monkeypatch.setattr(navnode.rospy, 'is_shutdown', lambda: False)
    monkeypatch.setattr(navnode.rospy, 'loginfo', lambda *a: None)
    monkeypatch.setattr(navnode.rospy, 'logerr', lambda fmt, *a: errors.append(fmt % a))
    return node, errors


def test_controller_error_stops_the_wheels_and_aborts_with_the_reason(monkeypatch, tmp_path,
                                                                      capsys, caplog):
    def controller():
        node.p_left.publish(types.SimpleNamespace(data=5.0))   # driving, then a bug
        return 1.0 / 0.0
    node, errors = bare_node(monkeypatch, tmp_path, lambda: node._finished.wait(10.0),
                             controller)
    assert node.run() == 1
    reason = "controller error: ZeroDivisionError: float division by zero"
    result = json.load(open(tmp_path / 'result.json'))
    assert result['outcome'] == 'aborted' and result['reason'] == reason
    assert node.p_left.sent[-1] == node.p_right.sent[-1] == 0.0
    assert node.p_status.sent[-1] == "done room=-: aborted: " + reason
    # one line for the user; the traceback goes to the node's log file only
    assert errors == ["navigation: %s; mission aborted, wheels stopped" % reason]
    out = capsys.readouterr()
    assert 'Traceback' not in out.out + out.err
    assert [r.exc_info[0] for r in caplog.records if r.name == 'apf_explorer.navigation'] \
        == [ZeroDivisionError]


def test_planner_user_error_aborts_and_is_raised_for_the_one_line_exit(monkeypatch, tmp_path):
    def planner():
        raise navnode.UserError("no tf from robot_footprint to the scan's frame hokuyo")
    node, errors = bare_node(monkeypatch, tmp_path, planner, lambda: node._finished.wait(10.0))
    with pytest.raises(navnode.UserError, match="no tf from"):
        node.run()
    result = json.load(open(tmp_path / 'result.json'))
    assert result['outcome'] == 'aborted'
    assert result['reason'] == "planner error: no tf from robot_footprint to the scan's frame hokuyo"
    assert errors == []                 # run_main prints the one line


# ------------------------------------------------------------------ global fallback (issue 14)


def test_global_fallback_plans_round_the_u_and_reaches_the_goal_without_escapes():
    rooms = [Room('behind', (6.0, 0.0), (1.0, 0.0), max_steps=0)]
    mission, controller = fallback_mission(1, rooms)
    geometry = u_trap()
    mission.set_map(raster(geometry, -2.0, -4.0, 12.0, 8.0))
    reached, paths, clear = [], [], []

    def watch(t, robot, m, cmd):
        if m.rooms_visited and not reached:
            reached.append(t)
        if m.detour is not None and not paths:
            paths.append(m.detour.points.copy())
    res = run_mission(mission, controller, geometry, t_max=300.0, on_step=watch)
    assert reached, "the robot stayed trapped"
    first = mission.minima[0]
    assert first.escape == 'global' and first.t < reached[0]
    assert reached[0] - first.t < 60.0               # issue 14: past the trap within 60 s
    assert all(m.escape == 'global' for m in mission.minima), mission.minima
    assert paths and paths[0][:, 1].__abs__().max() > 1.5   # round an arm of the U
    assert res['min_clearance'] > 0.15
    assert mission.plans and all(p[1] == 'ok' for p in mission.plans)
    r = mission.result()
    assert r['escapes']['global'] == len(mission.minima) and r['escapes']['bracket'] == 0


@pytest.mark.parametrize('variant', ['base_room1_mid_U', 'base_room1_mid_L'])
def test_generated_first_leg_trap_is_passed_on_the_map_without_contact(tmp_path, variant):
    """The cramped first leg (the trap between the spawn and cylinder 1, its gaps
    0.9-1.2 m): the fallback's path keeps to the gaps the APF gets through, the APF
    follows it, the mission finds 582 in room 1 and comes home past the trap again."""
    from apf_explorer.bench import montecarlo as mc
    from apf_explorer.worlds import generator as gen
    from apf_explorer.worlds.config import load_config, trap_variants
    cfg = load_config()
    index = [v.name for v in trap_variants(cfg)].index(variant)
    gw = gen.trap_world(100 + index, cfg, variant=index)
    path = str(tmp_path / 'trap.world')
    gen.save(gw, path)
    geometry = Geometry.from_world(path)
    trap = gw.metadata['trap']
    mission, controller = fallback_mission(trap['marker_id'], ROOMS)
    mission.set_map(raster(geometry, -12.0, -12.0, 24.0, 24.0))
    res = run_mission(mission, controller, geometry, t_max=300.0)
    assert mission.outcome == 'found' and mission.found_in_room == 'room1'
    poses = np.array(res['poses'])
    track = mc.Track(0.1 * np.arange(1, len(poses) + 1), poses[:, 0], poses[:, 1])
    timing = mc.trap_timing(trap, track, mission.result()['minima'])
    assert timing['escape_s'] is not None and timing['escape_s'] < 60.0   # issue 14
    assert all(m.escape == 'global' for m in mission.minima), mission.minima
    assert res['min_clearance'] > 0.2


def test_without_a_map_the_fallback_uses_the_reports_escapes():
    rooms = [Room('behind', (6.0, 0.0), (1.0, 0.0), max_steps=0)]
    mission, controller = fallback_mission(1, rooms)
    reached = []
    run_mission(mission, controller, u_trap(), t_max=300.0,
                on_step=lambda t, r, m, c: reached.append(t) if m.rooms_visited and not reached else None)
    assert reached and mission.minima and mission.minima[0].escape == 'bracket'


def test_report_profile_has_no_fallback_and_no_new_minimum_tests():
    rep = navnode.read_params(yaml_store('report'))['mission']
    assert rep['global_fallback'] is False and rep['oscillation_window'] == 0.0
    default = navnode.read_params(yaml_store())['mission']
    assert default['global_fallback'] is True and default['oscillation_window'] > 0.0


def test_oscillation_is_a_minimum_when_the_robot_stays_put_far_from_its_goal():
    mission, _ = default_mission(1, rooms=[Room('far', (8.0, 0.0), (1.0, 0.0))])
    samples = []
    pos = np.zeros(2)
    switch = mission.planner.gains.switch_radius
    hits = [oscillating(samples, 0.1 * k, pos + 0.05 * (k % 2), 8.0, mission.cfg, switch)
            for k in range(100)]
    window = mission.cfg.oscillation_window
    assert not any(hits[:int(window / 0.1)]) and hits[-1]
    samples = []
    moving = [oscillating(samples, 0.1 * k, np.array([0.05 * k, 0.0]), 8.0, mission.cfg,
                          switch) for k in range(100)]
    assert not any(moving)


# ------------------------------------------- the same minimum met twice (issue 14, trap_10)


def crossing_y(points, x=4.025):
    return float(points[np.argmin(np.abs(points[:, 0] - x)), 1])


@pytest.mark.parametrize('avoid', [True, False])
def test_a_minimum_met_twice_trusts_the_path_then_sends_later_paths_round_it(avoid):
    rooms = [Room('behind', (6.5, 2.0), (1.0, 0.0), max_steps=0)]
    mission, _ = fallback_mission(1, rooms, **({} if avoid else {'avoid_cost': 0.0}))
    cfg = mission.cfg
    assert 0.0 < cfg.repeat_eta_0 < cfg.detour_eta_0 and cfg.avoid_radius > 0.0
    mission.set_map(two_gap_grid())
    stuck, back = np.array([3.4, 2.0]), np.array([1.5, 2.0])   # before the near gap; 1.9 m back
    t = hold(mission, stuck, 0.0, cfg.oscillation_window + 1.0)
    first = mission.detour
    assert len(mission.minima) == 1 and first is not None
    assert 1.3 < crossing_y(first.points) < 2.7          # the near gap, the shortest way
    assert first.eta_0 == cfg.detour_eta_0 and not first.pinned and not first.avoid
    # the APF does not get through it: the same minimum, met again
    t = hold(mission, stuck + (0.1, 0.05), t, cfg.oscillation_window + 1.0)
    second = mission.detour
    assert len(mission.minima) == 2 and second is not first
    assert second.eta_0 == cfg.repeat_eta_0 and second.pinned     # trust the path more
    assert len(second.avoid) == (1 if avoid else 0)
    second_plan = second.plan
    # from where the robot backs off to, the replanned path keeps out of the minimum's
    # neighbourhood and takes the other gap (without the disc: the near gap again)
    hold(mission, back, t, 0.5)
    third = mission.detour
    assert third is second and third.plan is not second_plan      # replanned, off the path
    clearance = float(np.hypot(*(third.points - stuck).T).min())
    if avoid:
        assert clearance > cfg.avoid_radius
        assert 3.8 < crossing_y(third.points) < 5.2
    else:
        assert clearance < 0.7 and 1.3 < crossing_y(third.points) < 2.7


def test_report_profile_reads_no_repeat_handling_and_the_default_does():
    default = navnode.read_params(yaml_store())['mission']
    assert default['repeat_eta_0'] > 0.0 and default['avoid_radius'] > 0.0
    assert default['avoid_cost'] > 0.0
    gp = navnode.read_params(yaml_store())['global_planner']
    assert default['repeat_eta_0'] <= gp['robot_radius']   # the path's distance from walls
    assert navnode.read_params(yaml_store('report'))['mission']['global_fallback'] is False


def test_trap_beside_a_door_met_twice_is_passed_within_a_minute():
    """trap_10 of the 20-world trap run (room1_room2_door_U, world seed 767009): a U
    whose back leaves a 1.2 m gap to the end of room 2's north wall, the only way in.
    The first paths lead the APF into the gap, where the repulsion of its two sides
    holds it (with detour_eta_0 for every detour: the same minimum met again and again,
    a random escape, 70.9 s in the simulator); the path from the minimum met twice is
    followed with repeat_eta_0 and gets through. The mission up to room 2."""
    from apf_explorer.bench import montecarlo as mc
    from apf_explorer.worlds import generator as gen
    from apf_explorer.worlds.config import load_config, trap_variants
    cfg = load_config()
    index = [v.name for v in trap_variants(cfg)].index('room1_room2_door_U')
    gw = gen.trap_world(767009, cfg, variant=index)
    path = os.path.join(os.environ.get('TMPDIR', '/tmp'), 'trap10_%d.world' % os.getpid())
    gen.save(gw, path)
    try:
        geometry = Geometry.from_world(path)
    finally:
        os.remove(path)
    trap = gw.metadata['trap']
    mission, controller = fallback_mission(trap['marker_id'], ROOMS)
    mission.set_map(raster(geometry, -12.0, -12.0, 24.0, 24.0))
    res = run_mission(mission, controller, geometry, t_max=130.0)
    poses = np.array(res['poses'])
    track = mc.Track(0.1 * np.arange(1, len(poses) + 1), poses[:, 0], poses[:, 1])
    timing = mc.trap_timing(trap, track, mission.result()['minima'])
    assert timing['t_start'] is not None, "the trap was not met"
    assert timing['escape_s'] is not None and timing['escape_s'] < 60.0, timing
    assert 'room2' in mission.rooms_visited
    assert all(m.escape == 'global' for m in mission.minima), mission.minima
    assert res['min_clearance'] > 0.15
