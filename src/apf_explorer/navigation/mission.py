"""The marker-search mission: rooms, exploration, local-minimum escape, going home.

Rospy-free state machine stepped by the navigation node's planner thread (100 Hz).
Technical report sections 6.1 (goals vector), 6.1.5 (room exploration), 6.1.6 (local
minima); the planner it drives is :class:`apf_explorer.navigation.apf.ApfPlanner`
(eqs. 17-35) and its commands go to the I/O-linearization controller (eqs. 36-45).

The only map knowledge is the list of goals: each room's arrival point (with the
direction in which the room extends, the report's "y decreased by 1") and the base.

Mission, in order of the rooms list (worst case: base, room 1, room 2, room 3, base):

1. *transit*: APF to the room's arrival point.
2. *explore*: turn 360 degrees in place (v = 0, w = 0.5 rad/s in the report; the turn is
   measured by integrating the odometry yaw, eq. 10), then move the goal one step
   (1 m) further into the room and repeat. The room is explored when the lidar, during
   the last turn, saw the room's far side nearer than ``far_side_distance`` + a
   minimum step, or after ``max_steps`` steps. Optional (``side_clearance`` > 0):
   alternate each step toward the left and the right side wall, stopping
   ``side_clearance`` from it as measured by the lidar, so that markers on the side
   walls come within the camera's reading range whatever the room's width (a centre
   line 2.4 m from both side walls, the report's, reads them only if the camera does
   beyond ~2.3 m); at the far side one more turn near the other side wall covers the
   far corners.
3. Any marker id read in the room that is not the target ends the room; the target
   ends the mission's search (found in that room). Ids are recorded wherever they are
   read; the target ends the search wherever it is read.
4. *leave*: retrace the robot's own way in (the arrival point, then the point of the
   odometry path ``retrace_distance`` before it), passing through without stopping,
   then go to the next room, or home when the target was found or every room was
   explored (outcome "not_found").
5. *home*: APF to the base; on arrival the mission is done.

Local minima (6.1.6): when eq. (35) fires, or when the robot has made no progress
toward its goal for ``stall_time`` (APF oscillations the report mentions, beyond
eq. 35), the planner is replaced by the report's "[" / "]" manoeuvre: back 1 m
(away from the goal), sideways 3 m, forward 1 m, each move ending early when the lidar
sees an obstacle nearer than 0.4 m in the direction of motion; then the setpoints are
reset to the robot and the APF resumes. The sideways direction is the report's "down"
(negative y) or, by default, the side where the lidar sees more free space. A new
minimum within ``same_radius`` of an earlier one on the same leg is escaped with a
random move instead (the assignment's "random solutions"): a random direction away
from the goal's side, a random length that grows with every repeat, so the robot
never stays trapped; the mission's time limit is the last resort (outcome "aborted").

Global fallback (issue 14; ``global_fallback``, the default profile's, off in
``profile:=report``): a minimum is also detected when the robot stayed within
``oscillation_distance`` over ``oscillation_window`` (oscillation), and when, after a
detour, it comes back to a minimum of the same leg (the same minimum met twice,
"revisit"). On a minimum the mission plans a path to its goal on the latest occupancy
grid (:mod:`apf_explorer.navigation.global_planner`: A*, obstacles inflated by the
robot's radius and a margin, unknown cells allowed at a cost) and gives the APF, as its
attractive goal, the path point ``lookahead`` ahead of the robot; the APF still repels
from every lidar return. It replans when a new map arrives and when the robot is more
than ``path_deviation`` off the path, and hands back to the plain APF (toward the real
goal) once the robot is ``release_distance`` past the minimum with a straight line to
the goal free on the map; a minimum met twice is followed to the goal. While a path is
followed the APF repels only from returns nearer than ``detour_eta_0`` and its setpoint
speed is clamped to ``detour_speed`` (the path already keeps off obstacles; the full
range of influence would stop the robot in front of the gaps the path leads through). Without a map or
a path, or after ``max_replans`` detours that did not get past, the escapes above run.

The same minimum met twice (a minimum within ``same_radius`` of an earlier one of the
leg) means the first path did not get the robot past it, for one of two reasons, and the
next detour answers both: (a) the path leads through a gap the APF does not pass (its
summed repulsion from both sides outweighs the pull toward the path: the robot oscillates
in front of the gap); that detour repels only from returns nearer than ``repeat_eta_0``
(the planner's ``robot_radius`` keeps the path that far from obstacles, so in the gaps
the path uses the APF repels only what the robot comes nearer to than the path does);
(b) the path leads back into the pocket; every later plan of the leg (that detour's
replans, later detours) is given a disc of ``avoid_radius`` round every minimum of the
leg met more than once, whose cells cost ``avoid_cost`` x repeats more per metre (a soft
block: a path from outside the disc goes round it when another way costs less, and still
through it when it is the only way; from inside it, every way out costs the same).
"""
import math
from dataclasses import dataclass
from typing import List, Optional, Tuple

import numpy as np

from apf_explorer.params import ParamError

TWO_PI = 2.0 * math.pi

#: Upper bound of marker ids in the original dictionary (DICT_ARUCO_ORIGINAL: 1024 ids).
ARUCO_ORIGINAL_MAX_ID = 1023

OUTCOMES = ('found', 'not_found', 'aborted')


def wrap(angle):
    """Wrap ``angle`` [rad] to [-pi, pi)."""
    return (angle + math.pi) % TWO_PI - math.pi


def unit(v):
    v = np.asarray(v, dtype=float)
    n = math.hypot(v[0], v[1])
    return v / n if n > 1e-12 else np.zeros(2)


# --------------------------------------------------------------------------- inputs


class Scan:
    """One lidar scan placed in the odometry frame (all rays, not only the APF sector).

    ``ranges`` as in sensor_msgs/LaserScan; ``pose`` (x, y, yaw) of the robot when the
    scan was taken; ``laser_pose`` (x, y, yaw) of the lidar on the robot. Rays with no
    return (inf, or beyond range_max) count as free up to range_max; NaN and readings
    below range_min are dropped.
    """

    def __init__(self, ranges, angle_min, angle_increment, pose, laser_pose=(0.0, 0.0, 0.0),
                 range_min=0.0, range_max=30.0, stamp=0.0):
        r = np.asarray(ranges, dtype=float)
        self.stamp = stamp
        self.pose = tuple(float(v) for v in pose)
        self.laser_pose = tuple(float(v) for v in laser_pose)
        self.angle_min = float(angle_min)
        self.angle_increment = float(angle_increment)
        self.range_min = float(range_min)
        self.range_max = float(range_max)
        self.raw = r
        x, y, yaw = self.pose
        c, s = math.cos(yaw), math.sin(yaw)
        self.origin = np.array([x + c * laser_pose[0] - s * laser_pose[1],
                                y + s * laser_pose[0] + c * laser_pose[1]])
        self.rel_angles = angle_min + np.arange(r.size) * angle_increment + laser_pose[2]
        valid = ~np.isnan(r) & (r >= range_min)
        hit = valid & (r <= range_max)
        self.valid = valid
        self.hit = hit
        self.ranges = np.where(hit, r, range_max)
        self.world_angles = self.rel_angles + yaw
        self.endpoints = self.origin + self.ranges[:, None] * np.column_stack(
            (np.cos(self.world_angles), np.sin(self.world_angles)))

    def sector_points(self, sector):
        """Returns (hits only) within +-sector/2 of the heading: the APF's fake obstacles."""
        keep = self.hit & (np.abs(self.rel_angles) <= sector / 2.0 + 1e-9)
        return self.endpoints[keep]

    def min_range_toward(self, angle, half_width):
        """Smallest lidar range [m] of the rays pointing within +-half_width of the world
        direction ``angle``; None when no ray points there (behind the lidar)."""
        sel = self.valid & (np.abs(wrap(self.world_angles - angle)) <= half_width)
        if not np.any(sel):
            return None
        return float(self.ranges[sel].min())

    def free_distance(self, centre, angle, half_width):
        """Free distance [m] from ``centre`` in the world direction ``angle``: the nearest
        ray endpoint whose bearing from ``centre`` is within +-half_width (no-return rays
        end at range_max). None when the scan says nothing about that direction."""
        d = self.endpoints[self.valid] - np.asarray(centre, dtype=float)
        if d.size == 0:
            return None
        bearing = np.arctan2(d[:, 1], d[:, 0])
        sel = np.abs(wrap(bearing - angle)) <= half_width
        if not np.any(sel):
            return None
        return float(np.hypot(d[sel, 0], d[sel, 1]).min())


class PolarMemory:
    """Free distance around a point, gathered from several scans (e.g. during a turn).

    ``bins`` sectors of equal width; each keeps the nearest endpoint seen in it.
    """

    def __init__(self, centre, bins=360):
        self.centre = np.asarray(centre, dtype=float)
        self.bins = bins
        self.dist = np.full(bins, np.nan)

    def add(self, scan):
        d = scan.endpoints[scan.valid] - self.centre
        if d.size == 0:
            return
        bearing = np.arctan2(d[:, 1], d[:, 0])
        dist = np.hypot(d[:, 0], d[:, 1])
        idx = ((bearing + math.pi) / TWO_PI * self.bins).astype(int) % self.bins
        order = np.argsort(-dist)            # nearest written last wins
        cur = self.dist[idx[order]]
        self.dist[idx[order]] = np.fmin(cur, dist[order])

    def free_distance(self, angle, half_width):
        """Nearest endpoint [m] within +-half_width of ``angle``; None if never seen."""
        centres = -math.pi + (np.arange(self.bins) + 0.5) * TWO_PI / self.bins
        sel = np.abs(wrap(centres - angle)) <= half_width + math.pi / self.bins
        vals = self.dist[sel]
        vals = vals[~np.isnan(vals)]
        if vals.size == 0:
            return None
        return float(vals.min())

    def coverage(self):
        """Fraction of the bins that have been seen."""
        return float(np.mean(~np.isnan(self.dist)))


@dataclass
class Observation:
    """What the mission gets every planner cycle."""
    t: float                          # simulated time [s]
    pose: Tuple[float, float, float]  # (x, y, yaw) from odometry
    velocity: Tuple[float, float]     # world-frame (vx, vy) [m/s] from odometry
    scan: Optional[Scan]              # latest scan (None = none yet)
    seen_ids: Tuple[int, ...] = ()    # marker ids read since the previous cycle
    dt: Optional[float] = None        # [s] since the previous cycle (None = nominal)


@dataclass
class Command:
    """What the controller should do until the next planner cycle."""
    mode: str                               # 'track', 'rotate' or 'stop'
    sp_q: Tuple[float, float] = (0.0, 0.0)  # position setpoint (track)
    sp_v: Tuple[float, float] = (0.0, 0.0)  # velocity setpoint (track)
    w: float = 0.0                          # steering velocity (rotate) [rad/s]
    force: Tuple[float, float] = (0.0, 0.0)  # total APF force f_t, for display
    goal: Optional[Tuple[float, float]] = None


# --------------------------------------------------------------------------- config


@dataclass
class Room:
    name: str
    goal: Tuple[float, float]                    # arrival point [m]
    direction: Tuple[float, float] = (0.0, -1.0)  # into the room (unit vector)
    max_steps: int = 10                          # exploration steps at most


@dataclass
class MissionConfig:
    rooms: List[Room]
    base: Tuple[float, float] = (0.0, 0.0)
    target_id: int = 8
    arrive_tolerance: float = 0.3     # [m] a goal is reached within this distance ...
    arrive_speed: float = 0.15        # [m/s] ... at this speed or less
    pass_tolerance: float = 0.6       # [m] pass-through waypoints (retrace)
    rotate_speed: float = 0.5         # [rad/s] the report's 0.5
    rotate_angle: float = TWO_PI      # [rad] one full turn
    explore_step: float = 1.0         # [m] the report's "y decreased by 1"
    min_step: float = 0.4             # [m] a shorter remaining step means "far side"
    far_side_distance: float = 1.8    # [m] closest approach to the room's far side
    far_side_width: float = math.radians(10.0)   # [rad] half width of that look-up
    side_clearance: float = 0.0       # [m] zig-zag to this distance from side walls; 0 = off
    max_lateral: float = 2.0          # [m] largest sideways offset from the arrival line
    explore_leg_timeout: float = 40.0  # [s] an exploration step that takes longer ends there
    retrace: bool = True              # leave a room the way the robot came in
    retrace_distance: float = 3.5     # [m] of odometry path before the arrival point
    escape_back: float = 1.0          # [m] the report's manoeuvre: back ...
    escape_side: float = 3.0          # [m] ... sideways ("down 3 m") ...
    escape_forward: float = 1.0       # [m] ... forward
    escape_side_rule: str = 'open'    # 'open' | 'report' (negative y) | 'random'
    escape_speed: float = 0.3         # [m/s] setpoint speed of the moves
    escape_stop_range: float = 0.4    # [m] a move stops at a lidar range below this
    escape_stop_width: float = math.radians(45.0)  # [rad] half width, around the motion
    move_tolerance: float = 0.15      # [m] a move is complete this close to its end
    move_timeout: float = 6.0         # [s] beyond the move's nominal duration
    same_radius: float = 1.0          # [m] a minimum this close to an earlier one repeats it
    random_min: float = 1.0           # [m] random move length, first repeat
    random_max: float = 2.5           # [m]
    random_cap: float = 6.0           # [m] longest random move
    stall_time: float = 12.0          # [s] no progress for this long = trapped; 0 = off
    stall_progress: float = 0.3       # [m] progress that counts
    oscillation_window: float = 0.0   # [s] moved less than oscillation_distance over this
    oscillation_distance: float = 0.3  # [m]   window = trapped (oscillating); 0 = off
    global_fallback: bool = False     # on a local minimum: plan on the map (issue 14)
    lookahead: float = 1.0            # [m] of path ahead of the robot: the APF's goal
    release_distance: float = 1.0     # [m] plain APF again this far past the minimum ...
    path_deviation: float = 1.0       # [m] farther than this from the path: replan
    max_replans: int = 3              # failed detours on one leg before the escapes
    detour_eta_0: float = 0.0         # [m] APF range of influence on a detour; 0 = the APF's
    detour_speed: float = 0.0         # [m/s] APF setpoint speed clamp on a detour; 0 = the APF's
    repeat_eta_0: float = 0.0         # [m] ... on a detour from a minimum met twice; 0 = detour_eta_0
    avoid_radius: float = 0.0         # [m] a minimum met twice: its disc costs more to plan through
    avoid_cost: float = 0.0           # [-] extra cost per metre in it, per repeat; 0 = off
    max_time: float = 900.0           # [s] simulated; beyond it the mission aborts
    marker_max_id: int = ARUCO_ORIGINAL_MAX_ID


_ROOM_KEYS = {'name', 'goal', 'direction', 'max_steps'}


def _pair(value, what):
    if (not isinstance(value, (list, tuple)) or len(value) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                       and math.isfinite(v) for v in value)):
        raise ParamError("%s=%r: expected [x, y], two finite numbers" % (what, value))
    return (float(value[0]), float(value[1]))


def parse_rooms(value, name='~rooms'):
    """Check the ``rooms`` parameter: a non-empty list of {name, goal: [x, y],
    direction: [dx, dy] (optional, default [0, -1]), max_steps (optional)}."""
    if not isinstance(value, (list, tuple)) or not value:
        raise ParamError("parameter %s=%r: expected a non-empty list of rooms "
                         "({name, goal: [x, y], direction: [dx, dy], max_steps})"
                         % (name, value))
    rooms, names = [], set()
    for i, item in enumerate(value):
        where = "parameter %s[%d]" % (name, i)
        if not isinstance(item, dict) or 'name' not in item or 'goal' not in item:
            raise ParamError("%s=%r: expected a mapping with at least name and goal"
                             % (where, item))
        extra = set(item) - _ROOM_KEYS
        if extra:
            raise ParamError("%s: unknown key(s) %s (accepted: %s)"
                             % (where, ", ".join(sorted(extra)), ", ".join(sorted(_ROOM_KEYS))))
        room_name = item['name']
        if not isinstance(room_name, str) or not room_name.strip() or room_name in names:
            raise ParamError("%s.name=%r: expected a non-empty, unique name"
                             % (where, room_name))
        names.add(room_name)
        goal = _pair(item['goal'], where + ".goal")
        direction = _pair(item.get('direction', [0.0, -1.0]), where + ".direction")
        norm = math.hypot(*direction)
        if norm < 1e-9:
            raise ParamError("%s.direction=%r: expected a non-zero vector"
                             % (where, list(direction)))
        steps = item.get('max_steps', 10)
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
            raise ParamError("%s.max_steps=%r: expected an integer >= 0" % (where, steps))
        rooms.append(Room(room_name, goal, (direction[0] / norm, direction[1] / norm), steps))
    return rooms


def parse_marker_id(value, name='~marker_id', max_id=ARUCO_ORIGINAL_MAX_ID):
    """The target id from a parameter or an answer: an int in 0..max_id.

    Accepts ints and strings of an integer (e.g. from a terminal); raises ParamError
    with one line otherwise.
    """
    accepted = "an integer id in 0..%d (DICT_ARUCO_ORIGINAL)" % max_id
    if isinstance(value, bool):
        raise ParamError("%s=%r: expected %s" % (name, value, accepted))
    if isinstance(value, str):
        text = value.strip()
        try:
            value = int(text, 10)
        except ValueError:
            raise ParamError("%s=%r: not an integer; expected %s" % (name, text, accepted))
    if isinstance(value, float):
        if not value.is_integer():
            raise ParamError("%s=%r: not an integer; expected %s" % (name, value, accepted))
        value = int(value)
    if not isinstance(value, int):
        raise ParamError("%s=%r: expected %s" % (name, value, accepted))
    if not 0 <= value <= max_id:
        raise ParamError("%s=%d: out of range; expected %s" % (name, value, accepted))
    return value


# --------------------------------------------------------------------------- activities


class _GoTo:
    """APF toward a goal (or a pass-through waypoint)."""

    def __init__(self, goal, stop=True, tolerance=0.3, timeout=None):
        self.goal = np.asarray(goal, dtype=float)
        self.stop = stop
        self.tolerance = tolerance
        self.timeout = timeout
        self.started = None
        self.best = float('inf')
        self.best_t = None
        self.window = []                  # (t, x, y) samples for the oscillation test
        self.replans = 0                  # detours since the last one that got past
        self.detour = None                # _Detour while a global path is followed
        self.released = False             # a detour of this leg handed back to the APF
        self.left_minima = False          # ... and the robot has left the minima since


class _Detour:
    """A global path followed by the APF: its points are the attractive goals."""

    def __init__(self, plan, minimum, pinned, avoid=(), eta_0=None):
        self.set_plan(plan)
        self.minimum = np.asarray(minimum, dtype=float)  # where the APF was trapped
        self.pinned = pinned              # the same minimum met twice: follow to the goal
        self.avoid = tuple(avoid)         # (centre, radius, cost) discs of every (re)plan
        self.eta_0 = eta_0                # [m] APF range of influence (None: the APF's)
        self.target = self.points[-1]

    def set_plan(self, plan):
        self.plan = plan
        self.points = plan.points
        seg = np.hypot(*np.diff(self.points, axis=0).T) if len(self.points) > 1 else []
        self.arc = np.concatenate(([0.0], np.cumsum(seg)))
        self.index = 0
        self.stamp = plan.stamp

    def remaining(self):
        return float(self.arc[-1] - self.arc[self.index])


class _Rotate:
    def __init__(self, angle, w, centre):
        self.angle = angle
        self.w = w
        self.turned = 0.0
        self.last_yaw = None
        self.memory = PolarMemory(centre)


class _Moves:
    """A blocking sequence of straight moves with fixed setpoints (the report's move())."""

    def __init__(self, moves, speed, kind):
        self.moves = list(moves)          # [(direction (2,), length)]
        self.speed = speed
        self.kind = kind                  # 'bracket' or 'random'
        self.index = -1
        self.start = None
        self.t0 = None
        self.stops = []                   # why each move ended


@dataclass
class MinimumEvent:
    t: float
    position: Tuple[float, float]
    goal: Tuple[float, float]
    trigger: str                      # 'eq35', 'stall', 'oscillation' or 'revisit'
    escape: str                       # 'bracket', 'random' or 'global' (a planned path)


# --------------------------------------------------------------------------- mission


class Mission:
    """Stepped once per planner cycle with an :class:`Observation`; returns a
    :class:`Command`. ``planner`` is an :class:`~apf_explorer.navigation.apf.ApfPlanner`.

    Read-only state for the node: ``state`` (transit, explore, leave, home, done),
    ``room`` (name or None), ``detail`` (human-readable), ``status`` (the three in one
    line), ``done``, ``outcome``, ``reason``, ``found_in_room``, ``rooms_visited``,
    ``ids_seen``, ``minima`` (list of :class:`MinimumEvent`), ``path_length``,
    ``last_step`` (the planner's last :class:`~apf_explorer.navigation.apf.ApfStep`).
    """

    def __init__(self, config, planner, rng=None, global_planner=None):
        self.cfg = config
        self.planner = planner
        self.global_planner = global_planner   # GlobalPlanner, used if global_fallback
        self.grid = None                  # latest GridMap (set_map), planning frame
        self.plans = []                   # (t, status, length [m], seconds) of each plan
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.state = 'start'
        self.room = None
        self.detail = 'waiting for odometry and lidar'
        self.done = False
        self.outcome = None
        self.reason = ''
        self.found = False
        self.found_in_room = None
        self.rooms_visited = []
        self.ids_seen = []
        self.minima = []
        self.path_length = 0.0
        self.t_start = None
        self.t_end = None
        self.last_step = None
        self._room_index = -1
        self._room_steps = 0
        self._explore_goal = None
        self._side = 1
        self._swept = False
        self._activity = None
        self._leg_minima = []             # (position, count) of this leg's minima
        self._pending = []                # waypoints before the next goal
        self._pending_next = 'room'       # after them: 'room' (the next one) or 'home'
        self._path = []                   # odometry positions (every >= 5 cm)
        self._entry = {}                  # room name -> retrace waypoint
        self._last_pos = None
        self._leg_after_escape = None
        self._leg_detail = None           # the leg's detail line while a detour runs

    # -- public ---------------------------------------------------------------------
    @property
    def status(self):
        return "%s room=%s: %s" % (self.state, self.room or '-', self.detail)

    @property
    def local_minima(self):
        return len(self.minima)

    def set_map(self, grid):
        """The latest occupancy grid (a :class:`~apf_explorer.navigation.global_planner.
        GridMap` in the odometry frame); may be called from another thread."""
        self.grid = grid

    @property
    def detour(self):
        """The :class:`_Detour` being followed (path points, target), or None."""
        act = self._activity
        if isinstance(act, _Moves) and self._leg_after_escape is not None:
            act = self._leg_after_escape[0]
        return getattr(act, 'detour', None)

    def abort(self, t, reason):
        """End the mission now (outcome 'aborted')."""
        if not self.done:
            self._finish(t, 'aborted', reason)

    def step(self, obs):
        """One planner cycle. Returns the :class:`Command` for the controller."""
        pos = np.array(obs.pose[:2], dtype=float)
        self._track_path(pos)
        if self.done:
            return Command('stop')
        if self.t_start is None:
            self.t_start = obs.t
            self._start_leg(obs, next_room=True)
        if obs.t - self.t_start > self.cfg.max_time:
            self._finish(obs.t, 'aborted', "time limit of %.0f s (simulated) reached"
                         % self.cfg.max_time)
            return Command('stop')
        self._markers(obs)
        if self.done:
            return Command('stop')
        for _ in range(4):                 # an activity ending hands over at once
            cmd = self._run_activity(obs)
            if cmd is not None:
                return cmd
            if self.done:
                return Command('stop')
        return self._hold(obs)

    def result(self, wall_time=None):
        """The result record (JSON-ready dict)."""
        return {
            'target_id': self.cfg.target_id,
            'outcome': self.outcome,
            'reason': self.reason,
            'found_in_room': self.found_in_room,
            'rooms_visited': list(self.rooms_visited),
            'ids_seen': list(self.ids_seen),
            'sim_time_s': (None if self.t_start is None or self.t_end is None
                           else round(self.t_end - self.t_start, 3)),
            'wall_time_s': None if wall_time is None else round(wall_time, 3),
            'path_length_m': round(self.path_length, 3),
            'local_minima': len(self.minima),
            'escapes': {'bracket': sum(1 for m in self.minima if m.escape == 'bracket'),
                        'random': sum(1 for m in self.minima if m.escape == 'random'),
                        'global': sum(1 for m in self.minima if m.escape == 'global')},
            'plans': [{'t': round(t, 2), 'status': st, 'length_m': round(length, 2),
                       'ms': round(1000.0 * sec, 1)} for t, st, length, sec in self.plans],
            'minima': [{'t': round(m.t, 2), 'x': round(m.position[0], 3),
                        'y': round(m.position[1], 3), 'trigger': m.trigger,
                        'escape': m.escape} for m in self.minima],
        }

    # -- bookkeeping ------------------------------------------------------------------
    def _track_path(self, pos):
        if self._last_pos is not None:
            self.path_length += float(math.hypot(*(pos - self._last_pos)))
        self._last_pos = pos
        if not self._path or math.hypot(*(pos - self._path[-1])) >= 0.05:
            self._path.append(pos.copy())

    def _path_point_back(self, distance):
        """The odometry path point ``distance`` of path before the current position."""
        acc = 0.0
        for a, b in zip(reversed(self._path[:-1]), reversed(self._path[1:])):
            acc += math.hypot(*(b - a))
            if acc >= distance:
                return a.copy()
        return self._path[0].copy() if self._path else None

    def _finish(self, t, outcome, reason):
        self.done = True
        self.outcome = outcome
        self.reason = reason
        self.t_end = t
        self.state = 'done'
        self._activity = None
        if outcome == 'found':
            self.detail = "found %d in %s, back at base" % (self.cfg.target_id,
                                                            self.found_in_room or 'transit')
        elif outcome == 'not_found':
            self.detail = "%d not found in any room, back at base" % self.cfg.target_id
        else:
            self.detail = "aborted: %s" % reason

    # -- markers ------------------------------------------------------------------------
    def _markers(self, obs):
        for mid in obs.seen_ids:
            mid = int(mid)
            if mid not in self.ids_seen:
                self.ids_seen.append(mid)
            if mid == self.cfg.target_id and not self.found:
                self.found = True
                self.found_in_room = self.room if self.state != 'home' else None
                if self.state in ('transit', 'explore'):
                    self._leave_room(obs, "found %d in %s" % (mid, self.room))
                elif self.state == 'leave':
                    self._pending_next = 'home'
                    self.detail = "found %d in %s, leaving it" % (mid, self.room)
            elif (mid != self.cfg.target_id and self.state == 'explore'
                  and not self.found):
                self._leave_room(obs, "read %d in %s (not the target)" % (mid, self.room))

    # -- legs ----------------------------------------------------------------------------
    def _start_leg(self, obs, next_room):
        """Go to the next room (next_room=True) or home."""
        if next_room and not self.found and self._room_index + 1 < len(self.cfg.rooms):
            self._room_index += 1
            room = self.cfg.rooms[self._room_index]
            self.state, self.room = 'transit', room.name
            self.detail = "going to %s (%.2f, %.2f)" % (room.name, room.goal[0], room.goal[1])
            self._goto(obs, room.goal, stop=True)
        else:
            self.state = 'home'
            self.room = None
            why = ("found %d in %s" % (self.cfg.target_id, self.found_in_room)
                   if self.found else "%d not found in any room" % self.cfg.target_id)
            self.detail = "going home: %s" % why
            self._goto(obs, self.cfg.base, stop=True)

    def _goto(self, obs, goal, stop=True, tolerance=None, timeout=None):
        tol = tolerance if tolerance is not None else (
            self.cfg.arrive_tolerance if stop else self.cfg.pass_tolerance)
        self._activity = _GoTo(goal, stop, tol, timeout)
        self._leg_minima = []
        self._leg_detail = None
        self.planner.reset(obs.pose[:2])

    def _leave_room(self, obs, why):
        room = self.cfg.rooms[self._room_index]
        arrived = self.state != 'transit'    # read on the way in: nothing to retrace
        self.state = 'leave'
        self.detail = "%s: leaving it" % why
        self._pending_next = 'home' if self.found else 'room'
        pos = np.array(obs.pose[:2])
        self._pending = []
        if self.cfg.retrace and arrived:
            goal = np.array(room.goal)
            if math.hypot(*(pos - goal)) > self.cfg.pass_tolerance:
                self._pending.append(goal)
            entry = self._entry.get(room.name)
            if entry is not None:
                self._pending.append(entry)
        self._next_waypoint(obs)

    def _next_waypoint(self, obs):
        if self._pending:
            wp = self._pending.pop(0)
            self._goto(obs, wp, stop=False)
            return
        self._start_leg(obs, next_room=self._pending_next == 'room')

    # -- activities ------------------------------------------------------------------
    def _hold(self, obs):
        return Command('track', tuple(obs.pose[:2]), (0.0, 0.0))

    def _run_activity(self, obs):
        act = self._activity
        if isinstance(act, _GoTo):
            return self._run_goto(act, obs)
        if isinstance(act, _Rotate):
            return self._run_rotate(act, obs)
        if isinstance(act, _Moves):
            return self._run_moves(act, obs)
        return None

    def _run_goto(self, act, obs):
        cfg = self.cfg
        pos = np.array(obs.pose[:2], dtype=float)
        if act.started is None:
            act.started = obs.t
            act.best, act.best_t = float('inf'), obs.t
        dist = float(math.hypot(*(act.goal - pos)))
        speed = float(math.hypot(*obs.velocity))
        if dist < act.tolerance and (not act.stop or speed <= cfg.arrive_speed):
            self._arrived(obs)
            return None
        if act.timeout is not None and obs.t - act.started > act.timeout:
            self._arrived(obs, timed_out=True)
            return None
        obstacles = (obs.scan.sector_points(self.planner.gains.sector)
                     if obs.scan is not None else np.zeros((0, 2)))
        target = act.goal if act.detour is None else self._follow(act, obs, pos)
        eta_0 = clamp = None
        if act.detour is not None:
            eta_0 = act.detour.eta_0
            clamp = cfg.detour_speed if cfg.detour_speed > 0.0 else None
        step = self.planner.step(pos, obs.velocity, target, obstacles, obs.dt, eta_0, clamp)
        self.last_step = step
        progress = dist if act.detour is None else act.detour.remaining()
        if progress < act.best - cfg.stall_progress:
            act.best, act.best_t = progress, obs.t
        trigger = None
        if step.local_minimum:
            trigger = 'eq35'
        elif (cfg.stall_time > 0 and obs.t - act.best_t > cfg.stall_time
              and dist >= act.tolerance):
            trigger = 'stall'
        elif self._oscillating(act, obs, pos, dist):
            trigger = 'oscillation'
        elif self._revisiting(act, pos):
            trigger = 'revisit'
        if trigger is not None:
            repeat = self._note_minimum(pos)
            if not self._plan_detour(obs, act, pos, trigger, repeat):
                self._escape(obs, act, step, trigger, repeat)
            return None
        return Command('track', tuple(step.sp_q), tuple(step.sp_v),
                       force=tuple(step.f_t), goal=tuple(target))

    # -- global fallback (issue 14) ---------------------------------------------------
    def _oscillating(self, act, obs, pos, dist):
        """No progress over a window: the robot stayed within ``oscillation_distance``
        of where it was ``oscillation_window`` ago, and of everywhere in between, while
        its goal is farther than the APF's switch radius."""
        cfg = self.cfg
        if cfg.oscillation_window <= 0.0:
            return False
        win = act.window
        if not win or obs.t - win[-1][0] >= 0.1:
            win.append((obs.t, float(pos[0]), float(pos[1])))
        while len(win) > 1 and obs.t - win[1][0] >= cfg.oscillation_window:
            win.pop(0)
        if obs.t - win[0][0] < cfg.oscillation_window or dist <= self.planner.gains.switch_radius:
            return False
        xy = np.array([(x, y) for _, x, y in win])
        return float(np.max(np.hypot(*(xy - pos).T))) < cfg.oscillation_distance

    def _revisiting(self, act, pos):
        """Back at a minimum of this leg after a detour handed over to the APF: the
        same minimum met twice (caught at once, without waiting for a stall)."""
        if not act.released or not self._leg_minima:
            return False
        near = min(math.hypot(*(pos - where)) for where, _ in self._leg_minima)
        if not act.left_minima:
            act.left_minima = near > self.cfg.same_radius
            return False
        return near < 0.5 * self.cfg.same_radius

    def _plan(self, obs, pos, goal, avoid=()):
        plan = self.global_planner.plan(self.grid, pos, goal, avoid)
        self.plans.append((obs.t, plan.status, plan.length, plan.seconds))
        return plan

    def _repeated_discs(self):
        """(centre, radius, extra cost) of the leg's minima met more than once."""
        cfg = self.cfg
        if cfg.avoid_radius <= 0.0 or cfg.avoid_cost <= 0.0:
            return ()
        return tuple((where.copy(), cfg.avoid_radius, cfg.avoid_cost * count)
                     for where, count in self._leg_minima if count > 0)

    def _plan_detour(self, obs, act, pos, trigger, repeat):
        """On a minimum: a path to the goal on the latest map, followed by the APF
        (True), or False (no fallback, no map, no path, too many detours: the escapes)."""
        cfg = self.cfg
        if not cfg.global_fallback or self.global_planner is None or self.grid is None:
            return False
        if act.replans >= cfg.max_replans:
            return False
        avoid = self._repeated_discs()
        plan = self._plan(obs, pos, act.goal, avoid)
        if not plan.ok:
            return False
        act.replans += 1
        pinned = repeat > 0 or act.released
        eta_0 = cfg.repeat_eta_0 if repeat > 0 and cfg.repeat_eta_0 > 0.0 else cfg.detour_eta_0
        self.minima.append(MinimumEvent(obs.t, (float(pos[0]), float(pos[1])),
                                        (float(act.goal[0]), float(act.goal[1])),
                                        trigger, 'global'))
        act.detour = _Detour(plan, pos, pinned, avoid, eta_0 if eta_0 > 0.0 else None)
        act.best, act.best_t = float('inf'), obs.t
        act.window = []
        act.released = False
        self.planner.reset(pos)
        if self._leg_detail is None:
            self._leg_detail = self.detail
        self.detail = ("local minimum at (%.2f, %.2f) (%s): following a %.1f m path on the "
                       "map%s" % (pos[0], pos[1], trigger, plan.length,
                                  " to the goal (met twice)" if pinned else ""))
        return True

    def _follow(self, act, obs, pos):
        """The APF's attractive goal on the detour: the path point ``lookahead`` ahead
        of the robot's nearest path point. Replans on a new map or when the robot is
        off the path; hands back to the plain APF once past the obstacle."""
        cfg = self.cfg
        d = act.detour
        grid = self.grid
        if grid is not None and grid.stamp != d.stamp:
            plan = self._plan(obs, pos, act.goal, d.avoid)   # the map changed
            if plan.ok:
                d.set_plan(plan)
            else:
                d.stamp = grid.stamp
        pts, arc = d.points, d.arc
        hi = int(np.searchsorted(arc, arc[d.index] + cfg.lookahead + 1.0)) + 1
        j = d.index + int(np.argmin(np.hypot(*(pts[d.index:hi] - pos).T)))
        d.index = j
        if math.hypot(*(pts[j] - pos)) > cfg.path_deviation:
            plan = self._plan(obs, pos, act.goal, d.avoid)
            if plan.ok:
                d.set_plan(plan)
                pts, arc = d.points, d.arc
        if (not d.pinned and grid is not None
                and math.hypot(*(pos - d.minimum)) > cfg.release_distance
                and arc[d.index] > cfg.release_distance
                and self.global_planner.line_free(grid, pos, act.goal)):
            act.detour = None               # past the obstacle: the plain APF again
            act.released, act.left_minima, act.replans = True, False, 0
            act.best, act.best_t = float('inf'), obs.t
            if self._leg_detail is not None:
                self.detail, self._leg_detail = self._leg_detail, None
            return act.goal
        k = int(np.searchsorted(arc, arc[d.index] + cfg.lookahead))
        d.target = pts[min(k, len(pts) - 1)]
        return d.target

    def _arrived(self, obs, timed_out=False):
        cfg = self.cfg
        if self.state == 'transit':
            room = cfg.rooms[self._room_index]
            self.rooms_visited.append(room.name)
            back = self._path_point_back(cfg.retrace_distance)
            if back is not None:
                self._entry[room.name] = back
            self.state = 'explore'
            self._room_steps = 0
            self._swept = False
            self._explore_goal = np.array(room.goal, dtype=float)
            self._side = 1
            self._start_rotation(obs)
        elif self.state == 'explore':
            self._start_rotation(obs)
        elif self.state == 'leave':
            self._next_waypoint(obs)
        elif self.state == 'home':
            pos = obs.pose[:2]
            if self.found:
                self._finish(obs.t, 'found', "found %d in %s; at base (%.2f, %.2f)"
                             % (cfg.target_id, self.found_in_room, pos[0], pos[1]))
            else:
                self._finish(obs.t, 'not_found', "%d not in any of %s; at base (%.2f, %.2f)"
                             % (cfg.target_id, ", ".join(r.name for r in cfg.rooms),
                                pos[0], pos[1]))

    def _start_rotation(self, obs):
        self.detail = "exploring %s: turning 360 deg (step %d)" % (self.room, self._room_steps)
        self._activity = _Rotate(self.cfg.rotate_angle, self.cfg.rotate_speed, obs.pose[:2])

    def _run_rotate(self, act, obs):
        yaw = obs.pose[2]
        if act.last_yaw is not None:
            act.turned += abs(wrap(yaw - act.last_yaw))
        act.last_yaw = yaw
        if obs.scan is not None:
            act.memory.add(obs.scan)
        if act.turned >= act.angle:
            self._rotation_done(obs, act.memory)
            return None
        return Command('rotate', w=act.w)

    def _rotation_done(self, obs, memory):
        cfg = self.cfg
        room = cfg.rooms[self._room_index]
        direction = np.array(room.direction)
        heading = math.atan2(direction[1], direction[0])
        far = memory.free_distance(heading, cfg.far_side_width)
        if far is None:
            far = 0.0
        available = far - cfg.far_side_distance
        at_far_side = available < cfg.min_step
        if self._room_steps >= room.max_steps or (at_far_side and not self._can_sweep()):
            why = ("far side reached (%.1f m ahead)" % far if at_far_side
                   else "%d steps done" % self._room_steps)
            self._leave_room(obs, "%s explored, %d not read (%s)"
                             % (room.name, cfg.target_id, why))
            return
        self._room_steps += 1
        if at_far_side:
            # zig-zag: the last turn was near one side wall; turn once more near the
            # other one, along the far side, before calling the room explored.
            self._swept = True
            step, what = 0.0, "last step along the far side"
        else:
            step, what = min(cfg.explore_step, available), "step %d" % self._room_steps
        goal = self._explore_goal + step * direction
        if cfg.side_clearance > 0.0:
            goal = self._lateral(goal, room, memory)
        self._explore_goal = goal
        self.detail = "exploring %s: %s to (%.2f, %.2f)" % (room.name, what, goal[0], goal[1])
        self._goto(obs, goal, stop=True, timeout=cfg.explore_leg_timeout)

    def _can_sweep(self):
        return self.cfg.side_clearance > 0.0 and not self._swept and self._room_steps > 0

    def _lateral(self, goal, room, memory):
        """Zig-zag: move the step's goal toward one side wall, alternately."""
        cfg = self.cfg
        d = np.array(room.direction)
        left = np.array([-d[1], d[0]])
        side = self._side
        self._side = -self._side
        centre = memory.centre
        origin = np.array(room.goal, dtype=float)
        on_line = goal - float(np.dot(goal - origin, left)) * left   # back on the arrival line
        best = on_line
        # The largest offset toward ``side`` such that the point side_clearance further
        # sideways was seen free from the turn's centre (what the lidar saw).
        for k in range(1, int(cfg.max_lateral / 0.1) + 1):
            cand = on_line + side * 0.1 * k * left
            vec = cand + side * cfg.side_clearance * left - centre
            free = memory.free_distance(math.atan2(vec[1], vec[0]), math.radians(2.0))
            if free is None or free < math.hypot(*vec):
                break
            best = cand
        return best

    # -- local minima ---------------------------------------------------------------
    def _note_minimum(self, pos):
        """Record a minimum of this leg; returns how often it was met before (0: new)."""
        for i, (where, count) in enumerate(self._leg_minima):
            if math.hypot(*(pos - where)) < self.cfg.same_radius:
                self._leg_minima[i] = (where, count + 1)
                return count + 1
        self._leg_minima.append((np.array(pos, dtype=float), 0))
        return 0

    def _escape(self, obs, goto, step, trigger, repeat):
        cfg = self.cfg
        pos = np.array(obs.pose[:2], dtype=float)
        goto.detour = None
        if self._leg_detail is not None:
            self.detail, self._leg_detail = self._leg_detail, None
        toward = unit(goto.goal - pos)
        if not toward.any():
            toward = np.array([math.cos(obs.pose[2]), math.sin(obs.pose[2])])
        if repeat == 0:
            side = self._escape_side(obs, toward)
            moves = [(-toward, cfg.escape_back), (side, cfg.escape_side),
                     (toward, cfg.escape_forward)]
            kind = 'bracket'
        else:
            base = math.atan2(-toward[1], -toward[0])
            angle = base + self.rng.uniform(-math.pi / 2.0, math.pi / 2.0)
            length = min(cfg.random_cap, self.rng.uniform(cfg.random_min, cfg.random_max)
                         * repeat)
            moves = [(np.array([math.cos(angle), math.sin(angle)]), length)]
            kind = 'random'
        self.minima.append(MinimumEvent(obs.t, (float(pos[0]), float(pos[1])),
                                        (float(goto.goal[0]), float(goto.goal[1])),
                                        trigger, kind))
        self._leg_after_escape = (goto, self.detail)
        self.detail = "escaping a local minimum at (%.2f, %.2f) (%s, %s)" % (
            pos[0], pos[1], trigger, 'report manoeuvre' if kind == 'bracket'
            else 'random move, repeat %d' % repeat)
        self._activity = _Moves(moves, cfg.escape_speed, kind)

    def _escape_side(self, obs, toward):
        cfg = self.cfg
        left = np.array([-toward[1], toward[0]])
        right = -left
        rule = cfg.escape_side_rule
        if rule == 'random':
            return left if self.rng.uniform() < 0.5 else right
        down = left if left[1] < right[1] else right
        if rule == 'report' or obs.scan is None:
            return down
        pos = obs.pose[:2]
        fl = obs.scan.free_distance(pos, math.atan2(left[1], left[0]), math.radians(10))
        fr = obs.scan.free_distance(pos, math.atan2(right[1], right[0]), math.radians(10))
        if fl is None and fr is None:
            return down
        if fr is None or (fl is not None and fl > fr + 0.1):
            return left
        if fl is None or fr > fl + 0.1:
            return right
        return down

    def _run_moves(self, act, obs):
        cfg = self.cfg
        pos = np.array(obs.pose[:2], dtype=float)
        while True:
            if act.start is None:
                act.index += 1
                if act.index >= len(act.moves):
                    self._escape_done(obs)
                    return None
                act.start, act.t0 = pos.copy(), obs.t
            direction, length = act.moves[act.index]
            direction = np.asarray(direction, dtype=float)
            tau = obs.t - act.t0
            nominal = length / act.speed
            end = act.start + direction * length
            reason = None
            if obs.scan is not None:
                near = obs.scan.min_range_toward(math.atan2(direction[1], direction[0]),
                                                 cfg.escape_stop_width)
                if near is not None and near < cfg.escape_stop_range:
                    reason = 'obstacle %.2f m' % near
            if reason is None and tau >= nominal and math.hypot(*(end - pos)) < cfg.move_tolerance:
                reason = 'done'
            if reason is None and tau > nominal + cfg.move_timeout:
                reason = 'timeout'
            if reason is None:
                s = min(tau, nominal) * act.speed
                sp_q = act.start + direction * s
                sp_v = direction * act.speed if tau < nominal else np.zeros(2)
                return Command('track', tuple(sp_q), tuple(sp_v))
            act.stops.append(reason)
            act.start = None

    def _escape_done(self, obs):
        goto, detail = self._leg_after_escape
        self._leg_after_escape = None
        self._activity = goto
        goto.best, goto.best_t = float('inf'), obs.t
        goto.window, goto.replans = [], 0
        self.detail = detail
        self.planner.reset(obs.pose[:2])
