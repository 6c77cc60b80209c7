"""The mission's behaviour, step by step, against a golden trace (issue 16, item 3).

Each scenario steps a :class:`~apf_explorer.navigation.mission.Mission` on a scripted
world (the ideal robot of test_mission.py, or the kinematic world of kinematic_world.py)
and records, after every step, the :class:`Command` (mode, setpoints, steering velocity,
APF force, goal) and the status line; at the end the result record (without the
planner's wall-clock milliseconds). The trace of the mission as it was before the
refactoring into activities and a state table is in data/mission_golden.json; a
refactored mission must reproduce it exactly (floats to 1e-9, far below any change a
logic difference makes, above last-bit noise of another numpy build).

The scenarios between them cover every state and transition: transit, explore (turns,
steps, the zig-zag and its sweep, the far side, max_steps, the step timeout), leave
(retrace, passing through, a target read while leaving), home, done (found, not_found,
time limit, abort()), markers read in transit, local minima (eq. 35, stall,
oscillation, revisit) and their answers (bracket, random, detour on the map: follow,
replan on a new map and off the path, release, pinned, avoidance discs), and a scan
missing for the first cycles.

Regenerate (only for an intended change of behaviour, saying why in the commit):
``MISSION_GOLDEN_REGEN=1 python3 -m pytest test/unit/test_mission_golden.py``.
"""
import hashlib
import json
import math
import os

import numpy as np
import pytest

from apf_explorer.navigation.mission import Observation, Room, Scan

from kinematic_world import LASER_POSE, Geometry, lidar_ranges, run_mission
from idealrobot import (IDEAL_MARKERS, WORLD, fallback_mission, hold, ideal_move, ideal_scan,
                        raster, two_gap_grid, u_trap)
from navconfig import ROOMS, default_mission

GOLDEN = os.path.join(os.path.dirname(__file__), 'data', 'mission_golden.json')
REGEN = os.environ.get('MISSION_GOLDEN_REGEN') == '1'
CHECKPOINT = 500          # a digest every so many steps: where a difference begins


def _num(v):
    return None if v is None else round(float(v), 9)


def _pair(p):
    return None if p is None else [_num(p[0]), _num(p[1])]


class Recorder:
    """Wraps ``mission.step``: every command and status line, as JSON-ready rows."""

    def __init__(self, mission):
        self.mission = mission
        self.rows = []
        inner = mission.step

        def step(obs):
            cmd = inner(obs)
            self.rows.append([cmd.mode, _pair(cmd.sp_q), _pair(cmd.sp_v), _num(cmd.w),
                              _pair(cmd.force), _pair(cmd.goal), mission.status])
            return cmd
        mission.step = step

    def summary(self):
        digest = hashlib.sha256()
        checkpoints, statuses = [], []
        last = None
        for i, row in enumerate(self.rows):
            digest.update(json.dumps(row).encode())
            if (i + 1) % CHECKPOINT == 0:
                checkpoints.append(digest.hexdigest()[:16])
            if row[-1] != last:
                statuses.append([i, row[-1]])
                last = row[-1]
        result = self.mission.result()
        result['plans'] = [{k: v for k, v in p.items() if k != 'ms'} for p in result['plans']]
        return {'steps': len(self.rows), 'sha256': digest.hexdigest(),
                'checkpoints': checkpoints, 'statuses': statuses,
                'result': json.loads(json.dumps(result))}


def scripted_run(mission, markers=None, geometry=None, t_max=600.0, dt=0.01, seen=None,
                 no_scan_steps=0, events=()):
    """The ideal robot of test_mission.ideal_run (where the setpoints put it), with a
    scripted marker reader ``seen(t, pose, mission) -> ids`` (default: within 1.2 m of
    ``markers``), no scan for the first ``no_scan_steps`` cycles, and ``events``:
    (t, callable(mission)) run once before the first step at or after t."""
    x = y = yaw = 0.0
    vel = (0.0, 0.0)
    markers = markers or {}
    events = sorted(events, key=lambda e: e[0])
    if seen is None:
        def seen(t, pose, m):
            return tuple(i for i, p in markers.items()
                         if math.hypot(pose[0] - p[0], pose[1] - p[1]) < 1.2)
    k = 0
    scan = None
    while k * dt < t_max and not mission.done:
        t = k * dt
        while events and events[0][0] <= t:
            events.pop(0)[1](mission)
        if k >= no_scan_steps and (scan is None or k % 4 == 0):
            scan = ideal_scan(geometry, (x, y, yaw))
        cmd = mission.step(Observation(t, (x, y, yaw), vel, scan, seen(t, (x, y, yaw), mission),
                                       dt))
        x, y, yaw, vel = ideal_move(cmd, x, y, yaw, vel, dt)
        k += 1
    for _ in range(3):                 # a done mission only stops
        mission.step(Observation(k * dt, (x, y, yaw), vel, scan, (), dt))


# --------------------------------------------------------------------------- scenarios


def sc_ideal_all_rooms():
    m, _ = default_mission(8)
    rec = Recorder(m)
    scripted_run(m, IDEAL_MARKERS, no_scan_steps=5)
    return rec


def sc_ideal_not_found():
    m, _ = default_mission(99)
    rec = Recorder(m)
    scripted_run(m, IDEAL_MARKERS)
    return rec


def sc_found_in_transit():
    m, _ = default_mission(582)
    rec = Recorder(m)
    scripted_run(m, {582: (4.0, -1.3)})
    return rec


def sc_found_while_leaving():
    # room 1 ends on its non-target id; the target is read on the way out
    m, _ = default_mission(26)
    rec = Recorder(m)
    read = []

    def seen(t, pose, mission):
        ids = tuple(i for i, p in IDEAL_MARKERS.items()
                    if math.hypot(pose[0] - p[0], pose[1] - p[1]) < 1.2)
        if mission.state == 'leave' and not read:
            read.append(t)
            return ids + (26,)
        return ids
    scripted_run(m, seen=seen)
    return rec


def sc_max_steps_and_leg_timeout():
    rooms = [Room('only', (3.0, 0.0), (0.0, -1.0), max_steps=2),
             Room('other', (0.0, 4.0), (0.0, 1.0), max_steps=3)]
    m, _ = default_mission(5, rooms=rooms, explore_leg_timeout=1.5, retrace=False)
    rec = Recorder(m)
    scripted_run(m, {})
    return rec


def sc_zigzag_box():
    segs = [(-2.4, 1.0, -2.4, -9.0), (2.4, 1.0, 2.4, -9.0), (-2.4, -9.0, 2.4, -9.0)]
    rooms = [Room('box', (0.0, 0.0), (0.0, -1.0), max_steps=10)]
    m, _ = default_mission(5, rooms=rooms, side_clearance=1.5, max_lateral=2.0)
    rec = Recorder(m)
    scripted_run(m, {}, geometry=Geometry(segs), t_max=300.0)
    return rec


def sc_time_limit_and_abort():
    m, _ = default_mission(8, max_time=20.0)
    rec = Recorder(m)
    scripted_run(m, IDEAL_MARKERS)
    m2, _ = default_mission(8)
    rec2 = Recorder(m2)
    scripted_run(m2, IDEAL_MARKERS, t_max=60.0,
                 events=[(12.34, lambda mm: mm.abort(12.34, "operator stop"))])
    rec.rows += rec2.rows
    return rec


def sc_u_trap_escapes():
    rooms = [Room('behind', (6.0, 0.0), (1.0, 0.0), max_steps=0)]
    m, c = default_mission(1, rooms=rooms)
    rec = Recorder(m)
    run_mission(m, c, u_trap(), t_max=300.0)
    return rec


def sc_u_trap_fallback_with_new_maps():
    rooms = [Room('behind', (6.0, 0.0), (1.0, 0.0), max_steps=0)]
    m, c = fallback_mission(1, rooms)
    geometry = u_trap()
    grid = raster(geometry, -2.0, -4.0, 12.0, 8.0)
    m.set_map(grid)
    state = {'n': 0}

    def on_step(t, robot, mission, cmd):
        state['n'] += 1
        if state['n'] % 700 == 0:           # a new map version every 7 s
            g = raster(geometry, -2.0, -4.0, 12.0, 8.0)
            g.stamp = float(state['n'])
            mission.set_map(g)
    rec = Recorder(m)
    run_mission(m, c, geometry, t_max=300.0, on_step=on_step)
    return rec


def sc_fallback_without_map():
    rooms = [Room('behind', (6.0, 0.0), (1.0, 0.0), max_steps=0)]
    m, c = fallback_mission(1, rooms)
    rec = Recorder(m)
    run_mission(m, c, u_trap(), t_max=300.0)
    return rec


def sc_two_gaps_met_twice(avoid):
    rooms = [Room('behind', (6.5, 2.0), (1.0, 0.0), max_steps=0)]
    m, _ = fallback_mission(1, rooms, **({} if avoid else {'avoid_cost': 0.0}))
    m.set_map(two_gap_grid())
    rec = Recorder(m)
    win = m.cfg.oscillation_window
    stuck = np.array([3.4, 2.0])
    t = hold(m, stuck, 0.0, win + 1.0)
    t = hold(m, stuck + (0.1, 0.05), t, win + 1.0)
    t = hold(m, np.array([1.5, 2.0]), t, 0.5)
    t = hold(m, np.array([4.6, 4.5]), t, 1.0)         # through the far gap: released?
    t = hold(m, np.array([3.5, 2.1]), t, win + 1.0)   # back at the minimum: revisit
    hold(m, np.array([6.5, 2.0]), t, 1.0)             # at the goal: home
    return rec


def sc_two_gaps_release_revisit():
    rooms = [Room('behind', (6.5, 2.0), (1.0, 0.0), max_steps=0)]
    m, _ = fallback_mission(1, rooms)
    m.set_map(two_gap_grid())
    rec = Recorder(m)
    win = m.cfg.oscillation_window
    stuck = np.array([3.4, 2.0])
    t = hold(m, stuck, 0.0, win + 1.0)                # a detour through the near gap
    t = hold(m, np.array([4.7, 2.0]), t, 1.0)         # past the wall: released
    t = hold(m, stuck, t, win + 1.0)                  # back at the minimum: revisit
    hold(m, np.array([6.5, 2.0]), t, 1.0)
    return rec


def sc_held_robot(rule, profile):
    """The robot held still inside the U (it never moves): stall (report profile) or
    oscillation, the report's manoeuvre timing out move by move, then random moves."""
    rooms = [Room('behind', (6.0, 0.0), (1.0, 0.0), max_steps=0)]
    m, _ = default_mission(1, rooms=rooms, profile=profile, escape_side_rule=rule)
    rec = Recorder(m)
    geometry = u_trap()
    pose = (2.2, 0.4, 0.0)
    ranges, amin, inc = lidar_ranges(geometry, pose)
    scan = Scan(ranges, amin, inc, pose, LASER_POSE, 0.1, 30.0)
    t = 0.0
    for _ in range(12000):
        m.step(Observation(t, pose, (0.0, 0.0), scan, (), 0.01))
        t += 0.01
    return rec


def sc_kinematic_rooms_582():
    geometry = Geometry.from_world(WORLD)
    m, c = default_mission(582)
    rec = Recorder(m)
    run_mission(m, c, geometry, t_max=200.0)
    return rec


def sc_generated_trap_fallback():
    from apf_explorer.worlds import generator as gen
    cfg = gen.load_config()
    index = [v.name for v in gen.trap_variants(cfg)].index('base_room1_mid_U')
    gw = gen.trap_world(100 + index, cfg, variant=index)
    path = os.path.join(os.environ.get('TMPDIR', '/tmp'), 'golden_trap_%d.world' % os.getpid())
    gen.save(gw, path)
    try:
        geometry = Geometry.from_world(path)
    finally:
        os.remove(path)
    m, c = fallback_mission(gw.metadata['trap']['marker_id'], ROOMS)
    m.set_map(raster(geometry, -12.0, -12.0, 24.0, 24.0))
    rec = Recorder(m)
    run_mission(m, c, geometry, t_max=300.0)
    return rec


SCENARIOS = {
    'ideal_all_rooms': sc_ideal_all_rooms,
    'ideal_not_found': sc_ideal_not_found,
    'found_in_transit': sc_found_in_transit,
    'found_while_leaving': sc_found_while_leaving,
    'max_steps_and_leg_timeout': sc_max_steps_and_leg_timeout,
    'zigzag_box': sc_zigzag_box,
    'time_limit_and_abort': sc_time_limit_and_abort,
    'u_trap_escapes': sc_u_trap_escapes,
    'u_trap_fallback_with_new_maps': sc_u_trap_fallback_with_new_maps,
    'fallback_without_map': sc_fallback_without_map,
    'two_gaps_met_twice_avoid': lambda: sc_two_gaps_met_twice(True),
    'two_gaps_met_twice_no_avoid': lambda: sc_two_gaps_met_twice(False),
    'two_gaps_release_revisit': sc_two_gaps_release_revisit,
    'held_robot_open_report': lambda: sc_held_robot('open', 'report'),
    'held_robot_random_report': lambda: sc_held_robot('random', 'report'),
    'held_robot_report_default': lambda: sc_held_robot('report', 'default'),
    'kinematic_rooms_582': sc_kinematic_rooms_582,
    'generated_trap_fallback': sc_generated_trap_fallback,
}


def _load():
    if os.path.exists(GOLDEN):
        with open(GOLDEN) as f:
            return json.load(f)
    return {}


@pytest.mark.parametrize('name', sorted(SCENARIOS))
def test_mission_reproduces_the_golden_trace(name):
    got = SCENARIOS[name]().summary()
    if REGEN:
        data = _load()
        data[name] = got
        with open(GOLDEN, 'w') as f:
            json.dump(data, f, indent=0, sort_keys=True)
            f.write('\n')
        pytest.skip('golden trace of %s written' % name)
    want = _load()[name]
    assert got['steps'] == want['steps']
    # the first status change and checkpoint that differ say where behaviour departs
    assert got['statuses'] == want['statuses']
    assert got['checkpoints'] == want['checkpoints']
    assert got['sha256'] == want['sha256']
    assert got['result'] == want['result']
