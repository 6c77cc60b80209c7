"""What the mission does from one planner cycle to the next: its activities.

Each activity is an object with one ``step(obs)`` that returns the :class:`Command` for
the controller, or :class:`Done` saying why it ended (and, for a hand-over within a
leg, which activity takes over). The mission (:mod:`apf_explorer.navigation.mission`)
decides what follows a Done that hands over to nobody.

- :class:`GoTo`: the APF (report eqs. 17-35) toward a goal or a pass-through waypoint;
  watches for local minima (eq. 35, stall, oscillation, revisit) and answers one with a
  :class:`Detour` on the map (issue 14) or an :class:`Escape`.
- :class:`Rotate`: the exploration turn in place (section 6.1.5), the lidar gathered in
  a :class:`~apf_explorer.navigation.scan.PolarMemory`.
- :class:`Moves`: a blocking sequence of straight moves with fixed setpoints (the
  report's ``move()``).
- :class:`Escape`: a local minimum's answer without a map (section 6.1.6): the report's
  "[" / "]" manoeuvre or a random move, as :class:`Moves`; then the leg's GoTo again.
- :class:`RoomExploration`: where the next exploration step goes after a turn (the
  room's far side, the zig-zag between the side walls), or why the room is explored.

The activities share a :class:`Context`: the configuration, the APF planner, the global
planner and the latest map, the random generator, the records of plans and minima, and
the status line's detail text.
"""
import math
from dataclasses import dataclass, field
from typing import Any, List, Optional, Tuple

import numpy as np

from apf_explorer.geometry import wrap_angle
from apf_explorer.navigation.scan import PolarMemory, Scan, unit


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


@dataclass(frozen=True)
class Done:
    """An activity ended. ``why``: 'arrived', 'timed out' (GoTo), 'turned' (Rotate,
    ``memory`` what it saw), 'moved' (Moves), 'detour' (a GoTo now follows a path on the
    map: ``then`` is that GoTo), 'minimum' (``then``: the Escape), 'escaped' (``then``:
    the leg's GoTo again)."""
    why: str
    then: Any = None                  # the activity that takes over; None: the mission decides
    memory: Optional[PolarMemory] = None


@dataclass
class MinimumEvent:
    t: float
    position: Tuple[float, float]
    goal: Tuple[float, float]
    trigger: str                      # 'eq35', 'stall', 'oscillation' or 'revisit'
    escape: str                       # 'bracket', 'random' or 'global' (a planned path)


@dataclass
class Context:
    """What the activities share with the mission."""
    cfg: Any                          # MissionConfig
    planner: Any                      # ApfPlanner
    global_planner: Any = None        # GlobalPlanner, used if cfg.global_fallback
    rng: Any = None                   # numpy Generator (random escapes)
    grid: Any = None                  # latest GridMap (Mission.set_map), planning frame
    detail: str = ''                  # the status line's detail
    last_step: Any = None             # the planner's last ApfStep
    plans: List[tuple] = field(default_factory=list)        # (t, status, length, seconds)
    minima: List[MinimumEvent] = field(default_factory=list)


class Activity:
    """The interface: ``step(obs) -> Command | Done``; ``detour`` the :class:`Detour`
    being followed, if any."""
    detour = None

    def step(self, obs):
        raise NotImplementedError


# --------------------------------------------------------------------------- GoTo


class Detour:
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


def oscillating(window, t, pos, dist, cfg, switch_radius):
    """No progress over a window: the robot stayed within ``oscillation_distance`` of
    where it was ``oscillation_window`` ago, and of everywhere in between, while its goal
    is farther (``dist``) than the APF's switch radius. ``window``: the (t, x, y) samples
    of the leg, updated here."""
    if cfg.oscillation_window <= 0.0:
        return False
    if not window or t - window[-1][0] >= 0.1:
        window.append((t, float(pos[0]), float(pos[1])))
    while len(window) > 1 and t - window[1][0] >= cfg.oscillation_window:
        window.pop(0)
    if t - window[0][0] < cfg.oscillation_window or dist <= switch_radius:
        return False
    xy = np.array([(x, y) for _, x, y in window])
    return float(np.max(np.hypot(*(xy - pos).T))) < cfg.oscillation_distance


class GoTo(Activity):
    """APF toward a goal (``stop``: arrive slowly; else a pass-through waypoint); Done
    'arrived' within ``tolerance``, 'timed out' after ``timeout`` [s] (None: never)."""

    def __init__(self, ctx, goal, stop=True, tolerance=0.3, timeout=None):
        self.ctx = ctx
        self.goal = np.asarray(goal, dtype=float)
        self.stop = stop
        self.tolerance = tolerance
        self.timeout = timeout
        self.started = None
        self.best = float('inf')
        self.best_t = None
        self.window = []                  # (t, x, y) samples for the oscillation test
        self.replans = 0                  # detours since the last one that got past
        self.detour = None                # Detour while a global path is followed
        self.released = False             # a detour of this leg handed back to the APF
        self.left_minima = False          # ... and the robot has left the minima since
        self.minima = []                  # (position, count) of this leg's minima
        self.leg_detail = None            # the leg's detail line while a detour runs

    def step(self, obs):
        ctx, cfg = self.ctx, self.ctx.cfg
        pos = np.array(obs.pose[:2], dtype=float)
        if self.started is None:
            self.started = obs.t
            self.best, self.best_t = float('inf'), obs.t
        dist = float(math.hypot(*(self.goal - pos)))
        speed = float(math.hypot(*obs.velocity))
        if dist < self.tolerance and (not self.stop or speed <= cfg.arrive_speed):
            return Done('arrived')
        if self.timeout is not None and obs.t - self.started > self.timeout:
            return Done('timed out')
        obstacles = (obs.scan.sector_points(ctx.planner.gains.sector)
                     if obs.scan is not None else np.zeros((0, 2)))
        target = self.goal if self.detour is None else self._follow(obs, pos)
        eta_0 = clamp = None
        if self.detour is not None:
            eta_0 = self.detour.eta_0
            clamp = cfg.detour_speed if cfg.detour_speed > 0.0 else None
        step = ctx.planner.step(pos, obs.velocity, target, obstacles, obs.dt, eta_0, clamp)
        ctx.last_step = step
        progress = dist if self.detour is None else self.detour.remaining()
        if progress < self.best - cfg.stall_progress:
            self.best, self.best_t = progress, obs.t
        trigger = None
        if step.local_minimum:
            trigger = 'eq35'
        elif (cfg.stall_time > 0 and obs.t - self.best_t > cfg.stall_time
              and dist >= self.tolerance):
            trigger = 'stall'
        elif oscillating(self.window, obs.t, pos, dist, cfg, ctx.planner.gains.switch_radius):
            trigger = 'oscillation'
        elif self._revisiting(pos):
            trigger = 'revisit'
        if trigger is not None:
            repeat = self._note_minimum(pos)
            if self._plan_detour(obs, pos, trigger, repeat):
                return Done('detour', then=self)
            return Done('minimum', then=Escape(ctx, self, obs, trigger, repeat))
        return Command('track', tuple(step.sp_q), tuple(step.sp_v),
                       force=tuple(step.f_t), goal=tuple(target))

    def resume(self, obs):
        """Back from an escape: progress and the oscillation window start afresh."""
        self.best, self.best_t = float('inf'), obs.t
        self.window, self.replans = [], 0

    def restore_detail(self):
        """The leg's own detail line again (a detour's line replaced it)."""
        if self.leg_detail is not None:
            self.ctx.detail, self.leg_detail = self.leg_detail, None

    # -- local minima ---------------------------------------------------------------
    def _revisiting(self, pos):
        """Back at a minimum of this leg after a detour handed over to the APF: the
        same minimum met twice (caught at once, without waiting for a stall)."""
        if not self.released or not self.minima:
            return False
        near = min(math.hypot(*(pos - where)) for where, _ in self.minima)
        if not self.left_minima:
            self.left_minima = near > self.ctx.cfg.same_radius
            return False
        return near < 0.5 * self.ctx.cfg.same_radius

    def _note_minimum(self, pos):
        """Record a minimum of this leg; returns how often it was met before (0: new)."""
        for i, (where, count) in enumerate(self.minima):
            if math.hypot(*(pos - where)) < self.ctx.cfg.same_radius:
                self.minima[i] = (where, count + 1)
                return count + 1
        self.minima.append((np.array(pos, dtype=float), 0))
        return 0

    # -- global fallback (issue 14) ---------------------------------------------------
    def _plan(self, obs, pos, avoid=()):
        ctx = self.ctx
        plan = ctx.global_planner.plan(ctx.grid, pos, self.goal, avoid)
        ctx.plans.append((obs.t, plan.status, plan.length, plan.seconds))
        return plan

    def _repeated_discs(self):
        """(centre, radius, extra cost) of the leg's minima met more than once."""
        cfg = self.ctx.cfg
        if cfg.avoid_radius <= 0.0 or cfg.avoid_cost <= 0.0:
            return ()
        return tuple((where.copy(), cfg.avoid_radius, cfg.avoid_cost * count)
                     for where, count in self.minima if count > 0)

    def _plan_detour(self, obs, pos, trigger, repeat):
        """On a minimum: a path to the goal on the latest map, followed by the APF
        (True), or False (no fallback, no map, no path, too many detours: the escapes)."""
        ctx, cfg = self.ctx, self.ctx.cfg
        if not cfg.global_fallback or ctx.global_planner is None or ctx.grid is None:
            return False
        if self.replans >= cfg.max_replans:
            return False
        avoid = self._repeated_discs()
        plan = self._plan(obs, pos, avoid)
        if not plan.ok:
            return False
        self.replans += 1
        pinned = repeat > 0 or self.released
        eta_0 = cfg.repeat_eta_0 if repeat > 0 and cfg.repeat_eta_0 > 0.0 else cfg.detour_eta_0
        ctx.minima.append(MinimumEvent(obs.t, (float(pos[0]), float(pos[1])),
                                       (float(self.goal[0]), float(self.goal[1])),
                                       trigger, 'global'))
        self.detour = Detour(plan, pos, pinned, avoid, eta_0 if eta_0 > 0.0 else None)
        self.best, self.best_t = float('inf'), obs.t
        self.window = []
        self.released = False
        ctx.planner.reset(pos)
        if self.leg_detail is None:
            self.leg_detail = ctx.detail
        ctx.detail = ("local minimum at (%.2f, %.2f) (%s): following a %.1f m path on the "
                      "map%s" % (pos[0], pos[1], trigger, plan.length,
                                 " to the goal (met twice)" if pinned else ""))
        return True

    def _follow(self, obs, pos):
        """The APF's attractive goal on the detour: the path point ``lookahead`` ahead
        of the robot's nearest path point. Replans on a new map or when the robot is
        off the path; hands back to the plain APF once past the obstacle."""
        ctx, cfg = self.ctx, self.ctx.cfg
        d = self.detour
        grid = ctx.grid
        if grid is not None and grid.stamp != d.stamp:
            plan = self._plan(obs, pos, d.avoid)   # the map changed
            if plan.ok:
                d.set_plan(plan)
            else:
                d.stamp = grid.stamp
        pts, arc = d.points, d.arc
        hi = int(np.searchsorted(arc, arc[d.index] + cfg.lookahead + 1.0)) + 1
        j = d.index + int(np.argmin(np.hypot(*(pts[d.index:hi] - pos).T)))
        d.index = j
        if math.hypot(*(pts[j] - pos)) > cfg.path_deviation:
            plan = self._plan(obs, pos, d.avoid)
            if plan.ok:
                d.set_plan(plan)
                pts, arc = d.points, d.arc
        if (not d.pinned and grid is not None
                and math.hypot(*(pos - d.minimum)) > cfg.release_distance
                and arc[d.index] > cfg.release_distance
                and ctx.global_planner.line_free(grid, pos, self.goal)):
            self.detour = None              # past the obstacle: the plain APF again
            self.released, self.left_minima, self.replans = True, False, 0
            self.best, self.best_t = float('inf'), obs.t
            self.restore_detail()
            return self.goal
        k = int(np.searchsorted(arc, arc[d.index] + cfg.lookahead))
        d.target = pts[min(k, len(pts) - 1)]
        return d.target


# --------------------------------------------------------------------------- Rotate


class Rotate(Activity):
    """Turn in place at ``w`` [rad/s] until the odometry yaw has turned ``angle`` [rad]
    (integrated, eq. 10); Done 'turned' with what the lidar saw from ``centre``."""

    def __init__(self, angle, w, centre):
        self.angle = angle
        self.w = w
        self.turned = 0.0
        self.last_yaw = None
        self.memory = PolarMemory(centre)

    def step(self, obs):
        yaw = obs.pose[2]
        if self.last_yaw is not None:
            self.turned += abs(wrap_angle(yaw - self.last_yaw))
        self.last_yaw = yaw
        if obs.scan is not None:
            self.memory.add(obs.scan)
        if self.turned >= self.angle:
            return Done('turned', memory=self.memory)
        return Command('rotate', w=self.w)


# --------------------------------------------------------------------------- Moves, Escape


class Moves(Activity):
    """A blocking sequence of straight moves with fixed setpoints (the report's move()):
    each ends early on a lidar range below ``escape_stop_range`` toward the motion,
    after ``move_timeout`` beyond its nominal duration, or done within
    ``move_tolerance``; Done 'moved' after the last."""

    def __init__(self, cfg, moves, speed, kind):
        self.cfg = cfg
        self.moves = list(moves)          # [(direction (2,), length)]
        self.speed = speed
        self.kind = kind                  # 'bracket' or 'random'
        self.index = -1
        self.start = None
        self.t0 = None
        self.stops = []                   # why each move ended

    def step(self, obs):
        cfg = self.cfg
        pos = np.array(obs.pose[:2], dtype=float)
        while True:
            if self.start is None:
                self.index += 1
                if self.index >= len(self.moves):
                    return Done('moved')
                self.start, self.t0 = pos.copy(), obs.t
            direction, length = self.moves[self.index]
            direction = np.asarray(direction, dtype=float)
            tau = obs.t - self.t0
            nominal = length / self.speed
            end = self.start + direction * length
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
                s = min(tau, nominal) * self.speed
                sp_q = self.start + direction * s
                sp_v = direction * self.speed if tau < nominal else np.zeros(2)
                return Command('track', tuple(sp_q), tuple(sp_v))
            self.stops.append(reason)
            self.start = None


def escape_side(cfg, rng, obs, toward):
    """The report's manoeuvre's sideways direction (unit (2,)) for ``escape_side_rule``:
    'report' the "down" side (negative y), 'random', or 'open' the side where the lidar
    sees more free space (down when it cannot tell)."""
    left = np.array([-toward[1], toward[0]])
    right = -left
    rule = cfg.escape_side_rule
    if rule == 'random':
        return left if rng.uniform() < 0.5 else right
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


class Escape(Activity):
    """A local minimum of ``goto``'s leg answered without a map: the report's "[" / "]"
    manoeuvre the first time (back, sideways, forward), a random move away from the
    goal's side, longer with every ``repeat``, after that; then Done 'escaped', handing
    back to ``goto`` with the APF reset to the robot."""

    def __init__(self, ctx, goto, obs, trigger, repeat):
        cfg = ctx.cfg
        self.ctx = ctx
        self.goto = goto
        pos = np.array(obs.pose[:2], dtype=float)
        goto.detour = None
        goto.restore_detail()
        toward = unit(goto.goal - pos)
        if not toward.any():
            toward = np.array([math.cos(obs.pose[2]), math.sin(obs.pose[2])])
        if repeat == 0:
            side = escape_side(cfg, ctx.rng, obs, toward)
            moves = [(-toward, cfg.escape_back), (side, cfg.escape_side),
                     (toward, cfg.escape_forward)]
            kind = 'bracket'
        else:
            base = math.atan2(-toward[1], -toward[0])
            angle = base + ctx.rng.uniform(-math.pi / 2.0, math.pi / 2.0)
            length = min(cfg.random_cap, ctx.rng.uniform(cfg.random_min, cfg.random_max)
                         * repeat)
            moves = [(np.array([math.cos(angle), math.sin(angle)]), length)]
            kind = 'random'
        ctx.minima.append(MinimumEvent(obs.t, (float(pos[0]), float(pos[1])),
                                       (float(goto.goal[0]), float(goto.goal[1])),
                                       trigger, kind))
        self.leg_detail = ctx.detail
        ctx.detail = "escaping a local minimum at (%.2f, %.2f) (%s, %s)" % (
            pos[0], pos[1], trigger, 'report manoeuvre' if kind == 'bracket'
            else 'random move, repeat %d' % repeat)
        self.moves = Moves(cfg, moves, cfg.escape_speed, kind)

    def step(self, obs):
        out = self.moves.step(obs)
        if not isinstance(out, Done):
            return out
        self.goto.resume(obs)
        self.ctx.detail = self.leg_detail
        self.ctx.planner.reset(obs.pose[:2])
        return Done('escaped', then=self.goto)


# --------------------------------------------------------------------------- exploration


class RoomExploration:
    """Where the exploration of ``room`` goes after each turn (section 6.1.5): one step
    (``explore_step``) further into the room, as far as the lidar saw free; with
    ``side_clearance`` > 0 alternately toward the left and the right side wall; the
    room explored at its far side (after one more turn near the other side wall when
    zig-zagging) or after ``max_steps`` steps."""

    def __init__(self, cfg, room):
        self.cfg = cfg
        self.room = room
        self.steps = 0                    # steps taken into the room
        self.swept = False                # the last turn along the far side was made
        self.goal = np.array(room.goal, dtype=float)
        self.side = 1                     # the zig-zag's next side: +1 left, -1 right

    def after_turn(self, memory):
        """(None, why) when the room is explored, else (goal, what) of the next step."""
        cfg, room = self.cfg, self.room
        direction = np.array(room.direction)
        heading = math.atan2(direction[1], direction[0])
        far = memory.free_distance(heading, cfg.far_side_width)
        if far is None:
            far = 0.0
        available = far - cfg.far_side_distance
        at_far_side = available < cfg.min_step
        if self.steps >= room.max_steps or (at_far_side and not self._can_sweep()):
            why = ("far side reached (%.1f m ahead)" % far if at_far_side
                   else "%d steps done" % self.steps)
            return None, why
        self.steps += 1
        if at_far_side:
            # zig-zag: the last turn was near one side wall; turn once more near the
            # other one, along the far side, before calling the room explored.
            self.swept = True
            step, what = 0.0, "last step along the far side"
        else:
            step, what = min(cfg.explore_step, available), "step %d" % self.steps
        goal = self.goal + step * direction
        if cfg.side_clearance > 0.0:
            goal = self._lateral(goal, memory)
        self.goal = goal
        return goal, what

    def _can_sweep(self):
        return self.cfg.side_clearance > 0.0 and not self.swept and self.steps > 0

    def _lateral(self, goal, memory):
        """Zig-zag: move the step's goal toward one side wall, alternately."""
        cfg, room = self.cfg, self.room
        d = np.array(room.direction)
        left = np.array([-d[1], d[0]])
        side = self.side
        self.side = -self.side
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
