"""Map scores that can fail (issue 15): an occupancy map against the world's true surfaces.

The old "agreement" (:func:`apf_explorer.mapping.grid.compare_with_truth`) counted the
known cells that agree with the truth; nearly all known cells are free, so a map with no
wall at all scored 97 %. These scores look at the walls instead:

- **occupied-cell precision**: the share of the map's occupied cells that lie within
  ``tolerance_cells`` (one cell) of a true surface: the cell's nearest side within one
  cell, i.e. its centre within 1.5 cells (0.075 m at 0.05 m; exact for walls along the
  grid, stricter for others);
- **wall recall**: of the true surface the lidar saw from the robot's ground-truth path
  (every ray of every sampled pose cast against the world within the lidar's field of
  view and the range the map is built from, its first hit: range *and* line of sight),
  the share with a mapped occupied cell within one cell (chessboard) of the hit's cell;
- **false-occupied rate**: of the true free space the map knows (cells outside every
  obstacle and more than one cell from one), the share it calls occupied;
- **wall displacement**: how far the mapped walls lie from the true ones: the
  ``DISPLACEMENT_PERCENTILE`` percentile and the maximum of the occupied cells'
  distances to the true surface [m].

The true surfaces are the world's footprints at the lidar's height
(:func:`apf_explorer.worlds.derived.footprints_2d`, the upright boxes and cylinders the planar
lidar meets), in the map frame (= world frame: the robot spawns at the origin). A cell's
distance to the surface is exact: to the nearest edge or circle outside the obstacles,
the depth below the surface inside one (0.1 m into a wall is 0.1 m off).

Goals (issue 15): precision >= 95 %, recall >= 90 % (imu odometry); the false-occupied
rate and the displacement have limits of their own (:data:`GOALS`). A score that cannot
be measured (no occupied cell, no surface seen) is a missed goal, never a pass.
Rospy-free; used by bench/map_accuracy, bench/mission (:mod:`apf_explorer.bench.mission`),
the bag report (:mod:`.report`) and test/unit/test_map_scores.py.
"""
import math
import os
from dataclasses import asdict, dataclass
from typing import Optional

import numpy as np

from apf_explorer.errors import UserError
from apf_explorer.geometry import wrap_angle
from apf_explorer.mapping.grid import LIDAR_HEIGHT, rasterize_footprints
from apf_explorer.package import package_path

PKG_DIR = package_path()
CONFIG_DIR = os.path.join(PKG_DIR, "config")

TOLERANCE_CELLS = 1           # [cells] "within one cell" of a true surface (issue 15)
OCCUPIED_MIN = 65             # [%] a cell value >= this is occupied (map_saver's --occ)
FREE_MAX = 25                 # [%] 0 <= value <= this is free (map_saver's --free)
DISPLACEMENT_PERCENTILE = 95.0   # [%] the robust "largest" displacement
PATH_STEP = 0.1               # [m] a ground-truth pose is sampled every this much travel
PATH_TURN = 0.1               # [rad] ... or this much turn, whichever comes first
HIT_NUDGE = 1e-3              # [m] a hit point is moved this far along its ray, into the
                              # obstacle, before its cell is taken (hits lie on cell edges)
POINT_CHUNK = 20000           # cells per block in the distance computation (memory)


@dataclass(frozen=True)
class MapGoals:
    """Pass/fail bounds of the scores (issue 15 for precision and recall; the other two
    are this module's: two cells of the 0.05 m map, and one known free cell in a hundred)."""
    precision_min: float = 0.95        # [-] issue 15
    recall_min: float = 0.90           # [-] issue 15, with imu odometry
    false_occupied_max: float = 0.01   # [-]
    displacement_max: float = 0.10     # [m] at DISPLACEMENT_PERCENTILE


GOALS = MapGoals()


@dataclass(frozen=True)
class LidarView:
    """What the lidar sees from a ground-truth pose: its field of view [rad], samples, the
    range the map is built from [m], its mount ahead of the robot's centre [m] and height."""
    angle_min: float = -1.57
    angle_max: float = 1.57
    samples: int = 720
    range_min: float = 0.10
    range_max: float = 20.0
    mount_x: float = 0.15
    height: float = LIDAR_HEIGHT


def _yaml(path):
    import yaml
    try:
        with open(path) as fh:
            doc = yaml.safe_load(fh)
    except (OSError, yaml.YAMLError) as err:
        raise UserError("%s: cannot read (%s)" % (path, str(err).splitlines()[0])) from None
    return doc if isinstance(doc, dict) else {}


def lidar_view_from_config(config_dir=CONFIG_DIR, mount_x=LidarView.mount_x):
    """The :class:`LidarView` of config/sim.yaml (lidar_* field of view, samples, range)
    and config/mapping.yaml (maxUrange: the map uses beams up to there)."""
    sim = _yaml(os.path.join(config_dir, "sim.yaml"))
    mapping = _yaml(os.path.join(config_dir, "mapping.yaml"))
    d = LidarView()
    try:
        rng = float(sim.get("lidar_range_max", d.range_max))
        urange = float(mapping.get("maxUrange", 0.0) or 0.0)
        view = LidarView(float(sim.get("lidar_angle_min", d.angle_min)),
                         float(sim.get("lidar_angle_max", d.angle_max)),
                         int(sim.get("lidar_samples", d.samples)),
                         float(sim.get("lidar_range_min", d.range_min)),
                         min(rng, urange) if urange > 0 else rng, float(mount_x))
    except (TypeError, ValueError) as err:
        raise UserError("%s: lidar parameters: %s" % (config_dir, err)) from None
    if not (view.samples >= 2 and view.range_max > view.range_min >= 0
            and view.angle_max > view.angle_min):
        raise UserError("%s: lidar parameters %s: expected samples >= 2, range_max > "
                        "range_min >= 0, angle_max > angle_min" % (config_dir, view))
    return view


# ------------------------------------------------------------------------ the truth


class TrueWorld:
    """The world's obstacles at the lidar's height: footprints for distances and
    rasters, the planar ray caster for what the lidar sees."""

    def __init__(self, world, height=LIDAR_HEIGHT):
        from apf_explorer.sim import raycast2d
        from apf_explorer.worlds.derived import footprints_2d
        self.world = world
        self.height = float(height)
        self.footprints = [fp for fp in footprints_2d(world)
                           if fp.zmin <= self.height <= fp.zmax]
        self._raycaster = raycast2d.PlanarRaycaster(world) if raycast2d.supports(world) \
            else None

    @classmethod
    def from_sdf(cls, path, height=LIDAR_HEIGHT):
        """UserError (one line) for a missing or unreadable world."""
        from apf_explorer.worlds.sdf_reader import load_world
        if not os.path.isfile(path):
            raise UserError("world %s: no such file" % path)
        return cls(load_world(path), height)

    def raster(self, origin_x, origin_y, resolution, width, height):
        """bool (height x width): cells whose centre is inside an obstacle."""
        return rasterize_footprints(self.footprints, origin_x, origin_y, resolution, width,
                                    height)

    def inside(self, points):
        """bool per point (N x 2): inside an obstacle."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        return self._distance_block(pts, inside_only=True) if len(pts) else np.zeros(0, bool)

    def surface_distance(self, points):
        """[m] distance of each point (N x 2) to the true surface: outside the obstacles
        to the nearest one, inside the depth below the surface of the obstacles it is in
        (a lower bound where obstacles overlap, exact elsewhere)."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        out = np.empty(len(pts))
        for k in range(0, len(pts), POINT_CHUNK):
            out[k:k + POINT_CHUNK] = self._distance_block(pts[k:k + POINT_CHUNK])
        return out

    def _distance_block(self, p, inside_only=False):
        outside = np.full(len(p), np.inf)
        depth = np.zeros(len(p))
        inside_any = np.zeros(len(p), bool)
        for fp in self.footprints:
            if fp.kind == "circle":
                r = np.hypot(p[:, 0] - fp.centre[0], p[:, 1] - fp.centre[1])
                boundary, inside = np.abs(r - fp.radius), r <= fp.radius
            else:
                pts = np.asarray(fp.points, dtype=float)
                boundary = np.full(len(p), np.inf)
                inside = np.ones(len(p), bool)
                for a, b in zip(pts, np.roll(pts, -1, axis=0)):
                    e = b - a
                    w = p - a
                    u = np.clip((w @ e) / max(float(e @ e), 1e-18), 0.0, 1.0)
                    boundary = np.minimum(boundary, np.hypot(w[:, 0] - u * e[0],
                                                             w[:, 1] - u * e[1]))
                    inside &= e[0] * w[:, 1] - e[1] * w[:, 0] >= 0.0    # CCW outline
            outside = np.minimum(outside, boundary)
            depth = np.where(inside, np.maximum(depth, boundary), depth)
            inside_any |= inside
        if inside_only:
            return inside_any
        return np.where(inside_any, depth, outside)

    def seen_points(self, poses, view=LidarView()):
        """(N x 2) [m] the first hits of the lidar's rays from each pose (x, y, yaw) within
        ``view``: the true surface seen from the path."""
        if self._raycaster is None:
            raise UserError("the world has shapes other than upright boxes and cylinders: "
                            "the seen surface cannot be cast (apf_explorer.sim.raycast2d)")
        angles = np.linspace(view.angle_min, view.angle_max, view.samples)
        hits = []
        for x, y, yaw in np.asarray(poses, dtype=float).reshape(-1, 3):
            a = yaw + angles
            d = np.column_stack((np.cos(a), np.sin(a)))
            ox, oy = x + view.mount_x * math.cos(yaw), y + view.mount_x * math.sin(yaw)
            t = self._raycaster.cast((ox, oy, view.height), d, view.range_min,
                                     view.range_max)
            ok = np.isfinite(t)
            hits.append(np.column_stack((ox + (t[ok] + HIT_NUDGE) * d[ok, 0],
                                         oy + (t[ok] + HIT_NUDGE) * d[ok, 1])))
        return np.concatenate(hits) if hits else np.zeros((0, 2))


def sample_path(poses, step=PATH_STEP, turn=PATH_TURN):
    """The poses (x, y, yaw) of a dense path kept every ``step`` metres of travel or
    ``turn`` radians of turn since the last kept one (the first and last always)."""
    p = np.asarray(poses, dtype=float).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    if len(p) <= 2:
        return p
    keep = [0]
    for k in range(1, len(p)):
        last = p[keep[-1]]
        dyaw = abs(wrap_angle(p[k, 2] - last[2]))
        if math.hypot(p[k, 0] - last[0], p[k, 1] - last[1]) >= step or dyaw >= turn:
            keep.append(k)
    if keep[-1] != len(p) - 1:
        keep.append(len(p) - 1)
    return p[keep]


# ------------------------------------------------------------------------- scoring


@dataclass
class MapScores:
    """The scores of one map (fractions 0..1, distances in metres; None: not measurable)
    and the counts behind them."""
    precision: Optional[float]
    recall: Optional[float]
    false_occupied: Optional[float]
    displacement_m: Optional[float]          # at DISPLACEMENT_PERCENTILE
    displacement_max_m: Optional[float]
    occupied_cells: int
    precise_cells: int
    seen_wall_cells: int
    recalled_wall_cells: int
    known_free_space_cells: int
    false_occupied_cells: int
    resolution: float
    tolerance_cells: int = TOLERANCE_CELLS
    percentile: float = DISPLACEMENT_PERCENTILE
    path_poses: int = 0

    def as_dict(self):
        return asdict(self)


def _dilate(mask, cells):
    """Chessboard dilation by ``cells`` (a (2 cells + 1) square), in numpy."""
    out = mask.copy()
    h, w = mask.shape
    for di in range(-cells, cells + 1):
        for dj in range(-cells, cells + 1):
            if di or dj:
                out[max(0, di):h + min(0, di), max(0, dj):w + min(0, dj)] |= \
                    mask[max(0, -di):h + min(0, -di), max(0, -dj):w + min(0, -dj)]
    return out


def _cell_centres(origin, resolution, rows, cols):
    """World (x, y) of the centres of cells (rows, cols) of a map with ``origin``
    (x, y, yaw)."""
    ox, oy, yaw = origin
    u, v = (np.asarray(cols) + 0.5) * resolution, (np.asarray(rows) + 0.5) * resolution
    c, s = math.cos(yaw), math.sin(yaw)
    return np.column_stack((ox + c * u - s * v, oy + s * u + c * v))


def _cells_of(points, origin, resolution):
    """(rows, cols) of the cells holding world points (N x 2)."""
    ox, oy, yaw = origin
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = points[:, 0] - ox, points[:, 1] - oy
    cols = np.floor((c * dx + s * dy) / resolution).astype(np.int64)
    rows = np.floor((-s * dx + c * dy) / resolution).astype(np.int64)
    return rows, cols


def check_grid(occupancy, resolution, origin):
    """(int array rows x cols, float resolution, (x, y, yaw)); UserError for bad input."""
    grid = np.asarray(occupancy)
    if grid.ndim != 2 or grid.size == 0:
        raise UserError("map: expected a 2-D grid of cells, got shape %s" % (grid.shape,))
    if not (isinstance(resolution, (int, float)) and math.isfinite(resolution)
            and resolution > 0):
        raise UserError("map resolution %r: expected a number > 0 [m]" % (resolution,))
    origin = tuple(float(v) for v in (list(origin) + [0.0, 0.0, 0.0])[:3])
    if not all(math.isfinite(v) for v in origin):
        raise UserError("map origin %r: expected finite x, y, yaw" % (origin,))
    return grid.astype(np.int16), float(resolution), origin


def score_map(occupancy, resolution, origin, truth, path=None, seen=None,
              view=LidarView(), tolerance_cells=TOLERANCE_CELLS):
    """:class:`MapScores` of an occupancy grid (rows x cols, row 0 at ``origin``; -1
    unknown, 0..100) against ``truth`` (:class:`TrueWorld`). The seen surface is cast
    from ``path`` (ground-truth poses x, y, yaw; sampled with :func:`sample_path`) or
    given as points ``seen`` (N x 2); with neither, recall is not measured."""
    grid, res, origin = check_grid(occupancy, resolution, origin)
    h, w = grid.shape
    occ = grid >= OCCUPIED_MIN
    known = grid >= 0
    # a cell lies within one cell of the surface when its nearest side does: its centre
    # within tolerance + half a cell (exact for walls along the grid, stricter otherwise)
    tol = res * (tolerance_cells + 0.5)

    rows, cols = np.nonzero(occ)
    dist = truth.surface_distance(_cell_centres(origin, res, rows, cols))
    n_occ = int(len(dist))
    precise = int((dist <= tol + 1e-9).sum())

    poses = 0
    if seen is None and path is not None:
        sampled = sample_path(path)
        poses = len(sampled)
        seen = truth.seen_points(sampled, view)
    n_seen = recalled = 0
    if seen is not None and len(seen):
        r, c = _cells_of(np.asarray(seen, dtype=float).reshape(-1, 2), origin, res)
        cells = np.unique(np.column_stack((r, c)), axis=0)
        n_seen = len(cells)
        inside = (cells[:, 0] >= 0) & (cells[:, 0] < h) & (cells[:, 1] >= 0) & \
            (cells[:, 1] < w)
        near = _dilate(occ, tolerance_cells)
        recalled = int(near[cells[inside, 0], cells[inside, 1]].sum())

    if abs(origin[2]) < 1e-12:
        obstacle = truth.raster(origin[0], origin[1], res, w, h)
    else:                                      # a turned map: the cells' own centres
        ii, jj = np.indices((h, w))
        obstacle = truth.inside(_cell_centres(origin, res, ii.ravel(),
                                              jj.ravel())).reshape(h, w)
    free_space = ~_dilate(obstacle, tolerance_cells) & known
    n_free = int(free_space.sum())
    n_false = int((free_space & occ).sum())

    return MapScores(
        precision=precise / n_occ if n_occ else None,
        recall=recalled / n_seen if n_seen else None,
        false_occupied=n_false / n_free if n_free else None,
        displacement_m=float(np.percentile(dist, DISPLACEMENT_PERCENTILE)) if n_occ else None,
        displacement_max_m=float(dist.max()) if n_occ else None,
        occupied_cells=n_occ, precise_cells=precise, seen_wall_cells=int(n_seen),
        recalled_wall_cells=recalled, known_free_space_cells=n_free,
        false_occupied_cells=n_false, resolution=res, tolerance_cells=int(tolerance_cells),
        path_poses=poses)


def score_map_file(map_yaml, truth, path=None, view=None):
    """:func:`score_map` of a map_server NAME.yaml, or None when the file is missing or
    unreadable (a run without a map)."""
    from apf_explorer.mapping.mapfile import MapFileError, load_map
    if not map_yaml or not os.path.exists(map_yaml):
        return None
    try:
        grid = load_map(map_yaml)
    except (MapFileError, OSError, ValueError):
        return None
    return score_map(grid.data, grid.resolution, grid.origin, truth, path=path,
                     view=view or lidar_view_from_config())


# --------------------------------------------------------------------------- goals


def check(scores, goals=GOALS):
    """[(goal, measured text, met)] of :class:`MapScores` (None: no map: every goal
    missed). A score that could not be measured misses its goal."""
    s = scores

    def pct(v):
        return "-" if v is None else "%.1f %%" % (100.0 * v)

    def met(v, ok):
        return v is not None and ok(v)

    get = (lambda k: None) if s is None else (lambda k: getattr(s, k))
    return [
        ("map precision >= %.0f %%" % (100 * goals.precision_min), pct(get("precision")),
         met(get("precision"), lambda v: v >= goals.precision_min)),
        ("map wall recall >= %.0f %%" % (100 * goals.recall_min), pct(get("recall")),
         met(get("recall"), lambda v: v >= goals.recall_min)),
        ("map false-occupied <= %.0f %%" % (100 * goals.false_occupied_max),
         pct(get("false_occupied")),
         met(get("false_occupied"), lambda v: v <= goals.false_occupied_max)),
        ("map displacement p%.0f <= %.2f m" % (DISPLACEMENT_PERCENTILE,
                                                goals.displacement_max),
         "-" if get("displacement_m") is None else "%.3f m" % get("displacement_m"),
         met(get("displacement_m"), lambda v: v <= goals.displacement_max)),
    ]


def passes(scores, goals=GOALS):
    return all(m for _, _, m in check(scores, goals))


def failures(scores, goals=GOALS):
    """One text per missed goal ('map precision >= 95 %: 41.2 %')."""
    return ["%s: %s" % (name, got) for name, got, m in check(scores, goals) if not m]
