"""The ideal robot of the mission tests (wherever the setpoints say; fast: checks the
mission's transitions) and the small worlds and grids they share: used by test_mission,
test_mission_golden and test_mission_result (a helper module, not a test module)."""
import math
import os

import numpy as np

from kinematic_world import LASER_POSE, Geometry, lidar_ranges
from navconfig import yaml_store

from apf_explorer.navigation import node as navnode
from apf_explorer.navigation.apf import ApfGains, ApfPlanner
from apf_explorer.navigation.controller import IoLinController
from apf_explorer.navigation.mission import Mission, MissionConfig, Observation, Scan

WORLD = os.path.join(os.path.dirname(__file__), '..', '..', 'worlds', 'rooms.world')


INC = 3.14 / 719


def free_scan(pose):
    return Scan(np.full(720, np.inf), -1.57, INC, pose, LASER_POSE, 0.1, 30.0)


def ideal_scan(geometry, pose):
    """The lidar of the ideal robot at ``pose``: ``geometry`` cast (None: nothing seen)."""
    if geometry is None:
        return free_scan(pose)
    ranges, amin, inc = lidar_ranges(geometry, pose)
    return Scan(ranges, amin, inc, pose, LASER_POSE, 0.1, 30.0)


def ideal_move(cmd, x, y, yaw, vel, dt):
    """The ideal robot after ``cmd``: at the setpoint (heading toward it), or turned."""
    if cmd.mode == 'track':
        nx, ny = cmd.sp_q
        if math.hypot(nx - x, ny - y) > 1e-6:
            yaw = math.atan2(ny - y, nx - x)
        x, y, vel = nx, ny, cmd.sp_v
    elif cmd.mode == 'rotate':
        yaw = math.remainder(yaw + cmd.w * dt, 2 * math.pi)
        vel = (0.0, 0.0)
    return x, y, yaw, vel


def ideal_run(mission, markers, read=1.2, t_max=600.0, dt=0.01, geometry=None):
    """The robot is where the setpoints put it; a marker is read within ``read`` m;
    the lidar sees ``geometry`` (None: nothing). Returns the list of
    (t, x, y, yaw, mode, state, room, goal)."""
    x = y = yaw = 0.0
    vel = (0.0, 0.0)
    trace = []
    t = 0.0
    scan = ideal_scan(geometry, (x, y, yaw))
    while t < t_max and not mission.done:
        if int(round(t / dt)) % 4 == 0:
            scan = ideal_scan(geometry, (x, y, yaw))
        seen = tuple(i for i, p in markers.items() if math.hypot(x - p[0], y - p[1]) < read)
        cmd = mission.step(Observation(t, (x, y, yaw), vel, scan, seen, dt))
        x, y, yaw, vel = ideal_move(cmd, x, y, yaw, vel, dt)
        trace.append((t, x, y, yaw, cmd.mode, mission.state, mission.room, cmd.goal))
        t += dt
    return trace


# markers where the ideal robot passes while exploring each room (step 3 of 1.5 m)
IDEAL_MARKERS = {582: (7.8, -7.0), 26: (-7.5, -6.0), 8: (7.5, 5.0)}


def u_trap():
    """A cup open toward the start, the goal behind its bottom (a classic APF trap)."""
    segs = [(3.0, -1.5, 3.0, 1.5), (1.5, 1.5, 3.0, 1.5), (1.5, -1.5, 3.0, -1.5)]
    g = Geometry(segs)
    g.polygons = []
    g.markers = []
    return g


def raster(geometry, x0, y0, width, height, res=0.05):
    """An occupancy grid of the geometry's segments and circles' outlines (what a
    perfect mapper would give)."""
    from apf_explorer.navigation.global_planner import GridMap
    h, w = int(round(height / res)), int(round(width / res))
    ys, xs = np.mgrid[0:h, 0:w]
    cx, cy = x0 + (xs + 0.5) * res, y0 + (ys + 0.5) * res
    occ = np.zeros((h, w), bool)
    for p, e in zip(geometry.p, geometry.e):
        t = np.clip(((cx - p[0]) * e[0] + (cy - p[1]) * e[1]) / float(e @ e), 0.0, 1.0)
        occ |= np.hypot(cx - p[0] - t * e[0], cy - p[1] - t * e[1]) <= res * 0.75
    for c, r in zip(geometry.c, geometry.r):
        occ |= np.abs(np.hypot(cx - c[0], cy - c[1]) - r) <= res * 0.75
    return GridMap(np.where(occ, 100, 0).astype(np.int8), res, (x0, y0, 0.0))


def fallback_mission(target, rooms, **overrides):
    from apf_explorer.navigation.global_planner import GlobalPlanner, PlannerConfig
    cfg = navnode.read_params(yaml_store(**overrides))
    m = dict(cfg['mission'], rooms=rooms)
    return (Mission(MissionConfig(target_id=target, **m), ApfPlanner(ApfGains(**cfg['gains'])),
                    rng=np.random.default_rng(0),
                    global_planner=GlobalPlanner(PlannerConfig(**cfg['global_planner']))),
            IoLinController(**cfg['controller']))


def two_gap_grid():
    """8 x 6 m, a wall across at x = 4 m with two 1.4 m gaps: one on the line from the
    start to the goal (y 1.3 .. 2.7 m), one 2.5 m north of it (y 3.8 .. 5.2 m)."""
    from apf_explorer.navigation.global_planner import GridMap
    d = np.zeros((120, 160), dtype=np.int8)
    d[:, 80] = 100
    d[26:54, 80] = 0
    d[76:104, 80] = 0
    return GridMap(d, 0.05)


def hold(mission, pos, t, seconds, dt=0.01):
    """Steps ``mission`` with the robot held still at ``pos`` (free lidar); returns t."""
    pose = (float(pos[0]), float(pos[1]), 0.0)
    scan = free_scan(pose)
    for _ in range(int(round(seconds / dt))):
        mission.step(Observation(t, pose, (0.0, 0.0), scan, (), dt))
        t += dt
    return t
