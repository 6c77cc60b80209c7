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

Where the parts live: this module is the state machine (:data:`TRANSITIONS`); what the
robot does in each state are the activities of :mod:`apf_explorer.navigation.activities`
(:class:`GoTo`, :class:`Rotate`, :class:`Moves`, :class:`Escape`, each with
``step(obs) -> Command | Done``, and :class:`RoomExploration`); the scan geometry is
:mod:`apf_explorer.navigation.scan`; the configuration and its checks
:mod:`apf_explorer.navigation.mission_config`; the result record the supervisor reads
:mod:`apf_explorer.navigation.result`. The names other modules import from here
(Observation, Command, Scan, MissionConfig, parse_rooms ...) are re-exported.
"""
import math

import numpy as np

from apf_explorer.navigation.activities import (Command, Context, Done, GoTo,  # noqa: F401
                                                MinimumEvent, Observation, Rotate,
                                                RoomExploration)
from apf_explorer.navigation.mission_config import (ARUCO_ORIGINAL_MAX_ID,  # noqa: F401
                                                    MissionConfig, Room, parse_marker_id,
                                                    parse_rooms)
from apf_explorer.navigation.result import OUTCOMES, MissionResult  # noqa: F401
from apf_explorer.navigation.scan import PolarMemory, Scan  # noqa: F401

#: The states: start (before the first cycle), transit (to a room's arrival point),
#: explore (turns and steps into the room), leave (retracing the way in), home (to the
#: base), done (the outcome is known; the robot stops).
STATES = ('start', 'transit', 'explore', 'leave', 'home', 'done')

#: (state, event) -> the handler, and the states it leads to. Events: 'begin' (the first
#: cycle), the ``why`` of an activity's :class:`Done` ('arrived', 'timed out', 'turned'),
#: 'target' (the target id read for the first time), 'other id' (another id read before
#: the target). An event without a row changes nothing. In every state but done, the
#: time limit and :meth:`Mission.abort` lead to done ('aborted').
TRANSITIONS = {
    ('start', 'begin'): '_first_leg',                # -> transit | home
    ('transit', 'arrived'): '_enter_room',           # -> explore: the first turn
    ('transit', 'target'): '_target_in_room',        # -> leave
    ('explore', 'arrived'): '_turn',                 # -> explore: a turn after a step
    ('explore', 'timed out'): '_turn',               # -> explore: the step took too long
    ('explore', 'turned'): '_after_turn',            # -> explore: a step | leave: explored
    ('explore', 'target'): '_target_in_room',        # -> leave
    ('explore', 'other id'): '_other_id_in_room',    # -> leave
    ('leave', 'arrived'): '_next_waypoint',          # -> leave | transit | home
    ('leave', 'target'): '_target_while_leaving',    # -> leave, then home
    ('home', 'arrived'): '_at_base',                 # -> done: found | not_found
}


class Trail:
    """The odometry path: its length [m] and its points every >= 5 cm."""

    def __init__(self):
        self.length = 0.0
        self.points = []
        self._last = None

    def add(self, pos):
        if self._last is not None:
            self.length += float(math.hypot(*(pos - self._last)))
        self._last = pos
        if not self.points or math.hypot(*(pos - self.points[-1])) >= 0.05:
            self.points.append(pos.copy())

    def point_back(self, distance):
        """The path point ``distance`` of path before the current position."""
        acc = 0.0
        for a, b in zip(reversed(self.points[:-1]), reversed(self.points[1:])):
            acc += math.hypot(*(b - a))
            if acc >= distance:
                return a.copy()
        return self.points[0].copy() if self.points else None


class Mission:
    """Stepped once per planner cycle with an :class:`Observation`; returns a
    :class:`Command`. ``planner`` is an :class:`~apf_explorer.navigation.apf.ApfPlanner`.

    Read-only state for the node: ``state`` (one of :data:`STATES`), ``room`` (name or
    None), ``detail`` (human-readable), ``status`` (the three in one line, for people),
    ``done``, ``outcome``, ``reason``, ``found_in_room``, ``rooms_visited``, ``ids_seen``,
    ``minima`` (list of :class:`MinimumEvent`), ``path_length``, ``detour``,
    ``last_step`` (the planner's last :class:`~apf_explorer.navigation.apf.ApfStep`);
    :meth:`result` the typed record.
    """

    def __init__(self, config, planner, rng=None, global_planner=None):
        self.cfg = config
        self.planner = planner
        self.global_planner = global_planner   # GlobalPlanner, used if global_fallback
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.ctx = Context(config, planner, global_planner, self.rng,
                           detail='waiting for odometry and lidar')
        self.plans = self.ctx.plans       # (t, status, length [m], seconds) of each plan
        self.minima = self.ctx.minima
        self.state = 'start'
        self.room = None
        self.done = False
        self.outcome = None
        self.reason = ''
        self.found = False
        self.found_in_room = None
        self.rooms_visited = []
        self.rooms_entered = []           # (t [s], room name) of each arrival
        self.ids_seen = []
        self.t_start = None
        self.t_end = None
        self._trail = Trail()
        self._activity = None
        self._room_index = -1
        self._exploration = None          # RoomExploration of the room being explored
        self._pending = []                # waypoints before the next goal
        self._pending_next = 'room'       # after them: 'room' (the next one) or 'home'
        self._entry = {}                  # room name -> retrace waypoint

    # -- public ---------------------------------------------------------------------
    @property
    def status(self):
        return "%s room=%s: %s" % (self.state, self.room or '-', self.detail)

    @property
    def detail(self):
        return self.ctx.detail

    @detail.setter
    def detail(self, text):
        self.ctx.detail = text

    @property
    def grid(self):
        return self.ctx.grid

    @property
    def last_step(self):
        return self.ctx.last_step

    @property
    def path_length(self):
        return self._trail.length

    @property
    def local_minima(self):
        return len(self.minima)

    def set_map(self, grid):
        """The latest occupancy grid (a :class:`~apf_explorer.navigation.global_planner.
        GridMap` in the odometry frame); may be called from another thread."""
        self.ctx.grid = grid

    @property
    def detour(self):
        """The :class:`~apf_explorer.navigation.activities.Detour` being followed (path
        points, target), or None."""
        return None if self._activity is None else self._activity.detour

    def abort(self, t, reason):
        """End the mission now (outcome 'aborted')."""
        if not self.done:
            self._finish(t, 'aborted', reason)

    def step(self, obs):
        """One planner cycle. Returns the :class:`Command` for the controller."""
        self._trail.add(np.array(obs.pose[:2], dtype=float))
        if self.done:
            return Command('stop')
        if self.t_start is None:
            self.t_start = obs.t
            self._event('begin', obs)
        if obs.t - self.t_start > self.cfg.max_time:
            self._finish(obs.t, 'aborted', "time limit of %.0f s (simulated) reached"
                         % self.cfg.max_time)
            return Command('stop')
        self._markers(obs)
        if self.done:
            return Command('stop')
        for _ in range(4):                 # an activity ending hands over at once
            out = self._activity.step(obs)
            if not isinstance(out, Done):
                return out
            if out.then is not None:       # a hand-over within the leg
                self._activity = out.then
            else:
                self._event(out.why, obs, out)
            if self.done:
                return Command('stop')
        return Command('track', tuple(obs.pose[:2]), (0.0, 0.0))   # hold

    def result(self, wall_time=None):
        """The result record (JSON-ready dict, :class:`MissionResult`'s fields)."""
        return MissionResult(
            target_id=self.cfg.target_id,
            outcome=self.outcome,
            reason=self.reason,
            found_in_room=self.found_in_room,
            rooms_visited=list(self.rooms_visited),
            ids_seen=list(self.ids_seen),
            sim_time_s=(None if self.t_start is None or self.t_end is None
                        else round(self.t_end - self.t_start, 3)),
            wall_time_s=None if wall_time is None else round(wall_time, 3),
            path_length_m=round(self.path_length, 3),
            local_minima=len(self.minima),
            escapes={'bracket': sum(1 for m in self.minima if m.escape == 'bracket'),
                     'random': sum(1 for m in self.minima if m.escape == 'random'),
                     'global': sum(1 for m in self.minima if m.escape == 'global')},
            plans=[{'t': round(t, 2), 'status': st, 'length_m': round(length, 2),
                    'ms': round(1000.0 * sec, 1)} for t, st, length, sec in self.plans],
            minima=[{'t': round(m.t, 2), 'x': round(m.position[0], 3),
                     'y': round(m.position[1], 3), 'trigger': m.trigger,
                     'escape': m.escape} for m in self.minima],
            rooms_entered=[{'t': round(t, 2), 'room': name} for t, name in self.rooms_entered],
        ).to_dict()

    # -- the state table --------------------------------------------------------------
    def _event(self, event, obs, info=None):
        handler = TRANSITIONS.get((self.state, event))
        if handler is not None:
            getattr(self, handler)(obs, info)
        elif event not in ('target', 'other id'):
            raise RuntimeError("mission: no transition for %r in state %r" % (event, self.state))

    def _first_leg(self, obs, _):
        self._start_leg(obs, next_room=True)

    def _enter_room(self, obs, _):
        room = self.cfg.rooms[self._room_index]
        self.rooms_visited.append(room.name)
        self.rooms_entered.append((obs.t, room.name))
        back = self._trail.point_back(self.cfg.retrace_distance)
        if back is not None:
            self._entry[room.name] = back
        self.state = 'explore'
        self._exploration = RoomExploration(self.cfg, room)
        self._turn(obs, None)

    def _turn(self, obs, _):
        self.detail = "exploring %s: turning 360 deg (step %d)" % (self.room,
                                                                  self._exploration.steps)
        self._activity = Rotate(self.cfg.rotate_angle, self.cfg.rotate_speed, obs.pose[:2])

    def _after_turn(self, obs, done):
        room = self._exploration.room
        goal, what = self._exploration.after_turn(done.memory)
        if goal is None:
            self._leave_room(obs, "%s explored, %d not read (%s)"
                             % (room.name, self.cfg.target_id, what))
            return
        self.detail = "exploring %s: %s to (%.2f, %.2f)" % (room.name, what, goal[0], goal[1])
        self._goto(obs, goal, stop=True, timeout=self.cfg.explore_leg_timeout)

    def _next_waypoint(self, obs, _):
        if self._pending:
            self._goto(obs, self._pending.pop(0), stop=False)
            return
        self._start_leg(obs, next_room=self._pending_next == 'room')

    def _at_base(self, obs, _):
        cfg = self.cfg
        pos = obs.pose[:2]
        if self.found:
            self._finish(obs.t, 'found', "found %d in %s; at base (%.2f, %.2f)"
                         % (cfg.target_id, self.found_in_room, pos[0], pos[1]))
        else:
            self._finish(obs.t, 'not_found', "%d not in any of %s; at base (%.2f, %.2f)"
                         % (cfg.target_id, ", ".join(r.name for r in cfg.rooms),
                            pos[0], pos[1]))

    def _target_in_room(self, obs, mid):
        self._leave_room(obs, "found %d in %s" % (mid, self.room))

    def _other_id_in_room(self, obs, mid):
        self._leave_room(obs, "read %d in %s (not the target)" % (mid, self.room))

    def _target_while_leaving(self, obs, mid):
        self._pending_next = 'home'
        self.detail = "found %d in %s, leaving it" % (mid, self.room)

    # -- markers ------------------------------------------------------------------------
    def _markers(self, obs):
        for mid in obs.seen_ids:
            mid = int(mid)
            if mid not in self.ids_seen:
                self.ids_seen.append(mid)
            if mid == self.cfg.target_id and not self.found:
                self.found = True
                self.found_in_room = self.room if self.state != 'home' else None
                self._event('target', obs, mid)
            elif mid != self.cfg.target_id and not self.found:
                self._event('other id', obs, mid)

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

    def _goto(self, obs, goal, stop=True, timeout=None):
        tol = self.cfg.arrive_tolerance if stop else self.cfg.pass_tolerance
        self._activity = GoTo(self.ctx, goal, stop, tol, timeout)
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
        self._next_waypoint(obs, None)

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
