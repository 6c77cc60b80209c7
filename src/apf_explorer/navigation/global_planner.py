"""Global fallback planner: A* on the live occupancy grid (issue 14), rospy-free.

The report's APF (eqs. 17-35) stays the planner that runs every cycle; when it meets a
local minimum the mission asks this module for a path to its goal on the latest /map
(nav_msgs/OccupancyGrid from the mapping node) and feeds the path's points to the APF as
intermediate attractive goals (:mod:`apf_explorer.navigation.mission`).

* **Grid** (:class:`GridMap`): the OccupancyGrid's int8 cells (-1 unknown, 0..100),
  row 0 at the map origin, with the origin's pose (x, y, yaw) in the planning frame (the
  odometry frame: the node composes the grid's origin with tf odom <- map).
* **Costs** (:func:`cost_grid`): a cell whose value is >= ``occupied_threshold`` is an
  obstacle. Cells nearer than ``robot_radius`` to an obstacle (the robot's centre
  cannot be there) are not enterable; within a further ``margin`` the cost per metre
  rises linearly from 1 up to 1 + ``margin_cost`` at the lethal edge (the path keeps
  away from walls where it can, but may pass a narrow gap); unknown cells cost
  ``unknown_cost`` more per metre (allowed: the map is built while exploring). The
  distance to the nearest obstacle is an exact Euclidean distance transform truncated at
  ``robot_radius + margin`` (:func:`obstacle_distance`: a row pass with running
  maxima of obstacle indices, then a min over the column offsets, Felzenszwalb's
  separable form).
* **Search** (:func:`astar`): A* on the 8-connected grid (no corner cutting), edge cost
  = step length x mean cost of its two cells, octile heuristic (admissible). A small C
  kernel (``astar_kernel.c``, compiled on first use with the system's C compiler into the
  user cache, loaded with ctypes) runs it; without a compiler the same search runs in
  Python (:func:`astar_python`, also the kernel's oracle in the unit tests).
* **Places to avoid** (``avoid`` of :meth:`GlobalPlanner.plan`): discs (centre, radius,
  extra cost per metre) added to the costs of one search, e.g. round a local minimum the
  robot met twice: the path leaves the disc by the shortest way and goes round it where
  another way costs less; the cells stay enterable (a soft block: when the only way
  passes there, the path still does).
* A start inside the lethal band (the robot pressed near an obstacle by the APF) plans
  from the nearest enterable cell within ``start_search_radius``; a goal inside it (a
  goal near a wall) is replaced by the nearest enterable cell within
  ``goal_search_radius``.
"""
import ctypes
import heapq
import math
import os
import time
from dataclasses import dataclass
from typing import Optional

import numpy as np

from apf_explorer import ckernel
from apf_explorer.params import ParamError

KERNEL_SOURCE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "astar_kernel.c")
SQRT2 = math.sqrt(2.0)


@dataclass(frozen=True)
class PlannerConfig:
    """Costs and limits of the global planner (units in config/navigation.yaml)."""
    robot_radius: float = 0.30        # [m] cells nearer than this to an obstacle: lethal
    margin: float = 0.30              # [m] beyond it, a soft band of rising cost
    margin_cost: float = 8.0          # [-] extra cost per metre at the lethal edge
    unknown_cost: float = 1.0         # [-] extra cost per metre of unknown cells
    occupied_threshold: int = 50      # a cell value >= this (0..100) is an obstacle
    start_search_radius: float = 0.6  # [m] a lethal start plans from the nearest free cell
    goal_search_radius: float = 1.0   # [m] a lethal goal is moved to the nearest free cell

    def check(self, name="global planner"):
        for key in ("robot_radius", "margin", "margin_cost", "unknown_cost",
                    "start_search_radius", "goal_search_radius"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ParamError("parameter ~%s=%r: expected a number >= 0" % (key, v))
        if not 1 <= int(self.occupied_threshold) <= 100:
            raise ParamError("parameter ~occupied_threshold=%r: expected 1..100"
                             % (self.occupied_threshold,))
        return self


class GridMap:
    """An occupancy grid placed in the planning frame.

    ``data``: int8 (height, width), row 0 at the origin; ``resolution`` [m/cell];
    ``origin``: (x, y, yaw) of cell (0, 0)'s corner in the planning frame; ``stamp``
    identifies the map version (a new stamp means the map changed).
    """

    def __init__(self, data, resolution, origin=(0.0, 0.0, 0.0), stamp=0.0):
        self.data = np.asarray(data, dtype=np.int8)
        if self.data.ndim != 2:
            raise ValueError("grid data must be 2-D, got shape %s" % (self.data.shape,))
        self.resolution = float(resolution)
        self.origin = tuple(float(v) for v in origin)
        self.stamp = stamp
        c, s = math.cos(self.origin[2]), math.sin(self.origin[2])
        self._rot = np.array([[c, -s], [s, c]])

    @classmethod
    def from_flat(cls, flat, width, height, resolution, origin, stamp=0.0):
        """From an OccupancyGrid's flat ``data`` (bytes, array or numpy array)."""
        if isinstance(flat, (bytes, bytearray, memoryview)):
            arr = np.frombuffer(flat, dtype=np.int8)
        else:
            arr = np.asarray(flat).astype(np.int8, copy=False)
        if arr.size != width * height:
            raise ValueError("grid data has %d cells, expected %d x %d"
                             % (arr.size, width, height))
        return cls(arr.reshape(height, width), resolution, origin, stamp)

    @property
    def shape(self):
        return self.data.shape

    def to_cell(self, xy):
        """(row, col) floats of the planning-frame points ``xy`` (..., 2)."""
        p = np.asarray(xy, dtype=float) - np.array(self.origin[:2])
        local = p @ self._rot               # rotate by -yaw
        return local[..., 1] / self.resolution, local[..., 0] / self.resolution

    def cell_index(self, xy):
        """(row, col) ints of the cell containing ``xy``; None when outside the grid."""
        r, c = self.to_cell(xy)
        r, c = int(math.floor(r)), int(math.floor(c))
        h, w = self.shape
        return (r, c) if 0 <= r < h and 0 <= c < w else None

    def to_world(self, rows, cols):
        """Planning-frame centres (N, 2) of the cells (rows, cols)."""
        local = np.column_stack(((np.asarray(cols) + 0.5) * self.resolution,
                                 (np.asarray(rows) + 0.5) * self.resolution))
        return local @ self._rot.T + np.array(self.origin[:2])


def obstacle_distance(occupied, max_cells):
    """Euclidean distance [cells] from every cell to the nearest True cell of
    ``occupied``, exact up to ``max_cells``; cells farther get a value in
    (max_cells, max_cells + 1]."""
    occ = np.asarray(occupied, dtype=bool)
    h, w = occ.shape
    big = float(max_cells) + 1.0
    cols = np.arange(w, dtype=float)
    left = np.maximum.accumulate(np.where(occ, cols, -np.inf), axis=1)
    right = np.minimum.accumulate(np.where(occ, cols, np.inf)[:, ::-1], axis=1)[:, ::-1]
    dx = np.minimum(cols - left, right - cols)
    dx = np.minimum(dx, big)
    f = dx * dx
    k = int(math.ceil(max_cells))
    best = f.copy()
    for dy in range(1, k + 1):
        add = float(dy * dy)
        np.minimum(best[dy:], f[:-dy] + add, out=best[dy:])
        np.minimum(best[:-dy], f[dy:] + add, out=best[:-dy])
    return np.minimum(np.sqrt(best), big)


def cost_grid(grid, cfg):
    """float32 cost per metre of every cell of ``grid`` (:class:`GridMap`); inf = lethal."""
    res = grid.resolution
    occupied = grid.data >= cfg.occupied_threshold
    reach = (cfg.robot_radius + cfg.margin) / res
    dist = obstacle_distance(occupied, reach) * res            # [m]
    cost = np.ones(grid.shape, dtype=np.float32)
    if cfg.margin > 0.0:
        band = np.clip(1.0 - (dist - cfg.robot_radius) / cfg.margin, 0.0, 1.0)
        cost += (cfg.margin_cost * band).astype(np.float32)
    cost[grid.data < 0] += np.float32(cfg.unknown_cost)
    cost[(dist < cfg.robot_radius) | occupied] = np.inf
    return cost


# ------------------------------------------------------------------------------ search


def astar_python(cost, start, goal):
    """A* of the C kernel, in Python: list of (row, col) from start to goal, or None."""
    h, w = cost.shape
    flat = np.asarray(cost, dtype=np.float32).ravel()
    s, g = start[0] * w + start[1], goal[0] * w + goal[1]
    if not (np.isfinite(flat[s]) and np.isfinite(flat[g])):
        return None
    finite = np.isfinite(flat)
    min_cost = float(flat[finite].min())
    gr, gc = goal

    def octile(r, c):
        dr, dc = abs(r - gr), abs(c - gc)
        lo, hi = min(dr, dc), max(dr, dc)
        return (hi - lo) + SQRT2 * lo

    gcost = {s: 0.0}
    parent = {s: -1}
    closed = set()
    heap = [(min_cost * octile(*start), 0.0, s)]
    steps = ((-1, 0, 1.0), (1, 0, 1.0), (0, -1, 1.0), (0, 1, 1.0),
             (-1, -1, SQRT2), (-1, 1, SQRT2), (1, -1, SQRT2), (1, 1, SQRT2))
    while heap:
        _, neg_g, a = heapq.heappop(heap)
        if a in closed:
            continue
        closed.add(a)
        if a == g:
            break
        r, c = divmod(a, w)
        ga, ca = gcost[a], float(flat[a])
        for dr, dc, step in steps:
            rr, cc = r + dr, c + dc
            if not (0 <= rr < h and 0 <= cc < w):
                continue
            b = rr * w + cc
            if b in closed or not finite[b]:
                continue
            if dr and dc and not (finite[r * w + cc] and finite[rr * w + c]):
                continue
            ng = ga + step * 0.5 * (ca + float(flat[b]))
            if ng < gcost.get(b, math.inf):
                gcost[b] = ng
                parent[b] = a
                heapq.heappush(heap, (ng + min_cost * octile(rr, cc), -ng, b))
    if g not in closed:
        return None
    out = []
    v = g
    while v != -1:
        out.append(divmod(v, w))
        v = parent[v]
    return out[::-1]


def load_kernel():
    """The compiled A* (ctypes function, apf_explorer.ckernel); None when no C compiler
    is found or the build fails (Python is used then)."""
    return ckernel.load(KERNEL_SOURCE, "astar_grid", ctypes.c_int,
                        [ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_int,
                         ctypes.c_int, ctypes.c_float, ctypes.c_void_p,
                         ctypes.POINTER(ctypes.c_int)])


def astar(cost, start, goal, use_kernel=True):
    """A* from cell ``start`` to cell ``goal`` (row, col) on the float cost grid (inf =
    not enterable): list of (row, col), or None when the goal cannot be reached."""
    cost = np.ascontiguousarray(cost, dtype=np.float32)
    fn = load_kernel() if use_kernel else None
    if fn is None:
        return astar_python(cost, start, goal)
    h, w = cost.shape
    finite = cost[np.isfinite(cost)]
    if finite.size == 0:
        return None
    path = np.empty(h * w, dtype=np.int32)
    expanded = ctypes.c_int(0)
    n = fn(cost.ctypes.data, h, w, int(start[0] * w + start[1]), int(goal[0] * w + goal[1]),
           float(finite.min()), path.ctypes.data, ctypes.byref(expanded))
    if n < 0:
        raise MemoryError("A* kernel: out of memory on a %d x %d grid" % (h, w))
    if n == 0:
        return None
    rows, cols = np.divmod(path[:n], w)
    return list(zip(rows.tolist(), cols.tolist()))


def nearest_enterable(cost, cell, radius_cells):
    """The enterable cell nearest to ``cell`` within ``radius_cells``, or None."""
    h, w = cost.shape
    r0, c0 = cell
    k = int(math.ceil(radius_cells))
    rs, re = max(0, r0 - k), min(h, r0 + k + 1)
    cs, ce = max(0, c0 - k), min(w, c0 + k + 1)
    win = np.isfinite(cost[rs:re, cs:ce])
    if not win.any():
        return None
    rr, cc = np.nonzero(win)
    d2 = (rr + rs - r0) ** 2 + (cc + cs - c0) ** 2
    i = int(np.argmin(d2))
    if d2[i] > radius_cells ** 2 + 1e-9:
        return None
    return (int(rr[i] + rs), int(cc[i] + cs))


def add_discs(grid, cost, discs):
    """A copy of ``cost`` (the cost grid of ``grid``) with each disc's extra cost per metre
    added to its enterable cells (lethal ones stay lethal); ``discs``: iterable of
    (centre (x, y) [m], radius [m], extra [-])."""
    out = np.array(cost, dtype=np.float32, copy=True)
    h, w = out.shape
    res = grid.resolution
    for centre, radius, extra in discs:
        if radius <= 0.0 or extra <= 0.0:
            continue
        r0, c0 = grid.to_cell(np.asarray(centre, dtype=float))
        k = radius / res
        rs, re = max(0, int(math.floor(r0 - k))), min(h, int(math.ceil(r0 + k)) + 1)
        cs, ce = max(0, int(math.floor(c0 - k))), min(w, int(math.ceil(c0 + k)) + 1)
        if rs >= re or cs >= ce:
            continue
        rr, cc = np.mgrid[rs:re, cs:ce]
        inside = (rr + 0.5 - r0) ** 2 + (cc + 0.5 - c0) ** 2 <= k * k
        win = out[rs:re, cs:ce]
        win[inside] += np.float32(extra)        # inf + extra stays inf
    return out


# ----------------------------------------------------------------------------- planner


@dataclass
class Plan:
    """A planned path: ``points`` (N, 2) in the planning frame from the start's cell to
    the goal's, its ``length`` [m], the grid version it was planned on (``stamp``),
    ``status`` ('ok', or why there is no path: 'no map', 'start outside', 'start
    blocked', 'goal blocked', 'no path'), and how long it took [s of CPU wall]."""
    status: str
    points: Optional[np.ndarray] = None
    length: float = 0.0
    stamp: object = None
    seconds: float = 0.0

    @property
    def ok(self):
        return self.status == "ok"


class GlobalPlanner:
    """Plans on the latest :class:`GridMap`; the cost grid is cached per map version."""

    def __init__(self, cfg=None, use_kernel=True):
        self.cfg = (cfg or PlannerConfig()).check()
        self.use_kernel = use_kernel and load_kernel() is not None   # built now, not
        self._cached = (None, None)         # (grid, cost)               # at a minimum

    def costs(self, grid):
        if self._cached[0] is not grid:
            self._cached = (grid, cost_grid(grid, self.cfg))
        return self._cached[1]

    def blocked(self, grid, points):
        """True when any of ``points`` (N, 2) lies on a lethal cell of ``grid``."""
        cost = self.costs(grid)
        r, c = grid.to_cell(np.asarray(points, dtype=float))
        r, c = np.floor(r).astype(int), np.floor(c).astype(int)
        h, w = cost.shape
        inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
        return bool(np.any(~np.isfinite(cost[r[inside], c[inside]])))

    def line_free(self, grid, a, b):
        """True when the straight segment a-b crosses no lethal cell (outside the grid
        counts as free: unknown)."""
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        n = max(2, int(math.hypot(*(b - a)) / (0.5 * grid.resolution)) + 1)
        pts = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
        return not self.blocked(grid, pts)

    def plan(self, grid, start, goal, avoid=()):
        """A :class:`Plan` from ``start`` to ``goal`` (planning frame [m]) on ``grid``;
        ``avoid``: (centre (x, y) [m], radius [m], extra cost per metre [-]) discs whose
        cells cost that much more in this search (:func:`add_discs`)."""
        t0 = time.perf_counter()
        if grid is None:
            return Plan("no map")
        cost = self.costs(grid)
        if avoid:
            cost = add_discs(grid, cost, avoid)
        res = grid.resolution
        s = grid.cell_index(start)
        if s is None:
            return Plan("start outside", stamp=grid.stamp, seconds=time.perf_counter() - t0)
        if not np.isfinite(cost[s]):
            s = nearest_enterable(cost, s, self.cfg.start_search_radius / res)
            if s is None:
                return Plan("start blocked", stamp=grid.stamp,
                            seconds=time.perf_counter() - t0)
        g = grid.cell_index(goal)
        if g is None:
            # a goal beyond the map: aim at the nearest cell on the grid's edge
            r, c = grid.to_cell(goal)
            h, w = cost.shape
            g = (int(min(max(math.floor(r), 0), h - 1)), int(min(max(math.floor(c), 0), w - 1)))
        if not np.isfinite(cost[g]):
            g = nearest_enterable(cost, g, self.cfg.goal_search_radius / res)
            if g is None:
                return Plan("goal blocked", stamp=grid.stamp, seconds=time.perf_counter() - t0)
        cells = astar(cost, s, g, self.use_kernel)
        if cells is None:
            return Plan("no path", stamp=grid.stamp, seconds=time.perf_counter() - t0)
        rows, cols = zip(*cells)
        pts = grid.to_world(rows, cols)
        length = float(np.sum(np.hypot(*np.diff(pts, axis=0).T))) if len(pts) > 1 else 0.0
        return Plan("ok", pts, length, grid.stamp, time.perf_counter() - t0)
