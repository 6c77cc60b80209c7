"""Occupancy grid with hit/miss counts and vectorised ray tracing (report chapter 7).

The rospy-free map of the ``slam_gmapping`` node, with gmapping's cell model (its
``PointAccumulator``): every cell counts ``visits`` (beams that crossed or ended in it)
and ``hits`` (beams that ended in it). A cell never visited is unknown (-1); otherwise
it is occupied (100) when ``hits / visits > occ_thresh`` and free (0) when not, exactly
what gmapping publishes. The report (chapter 7) builds "the 2d occupancy grid map of the
environment fusing laser data and pose data"; the chapter has no numbered equations.

Beam rules (gmapping's ``ScanMatcher::registerScan`` plus slam_gmapping's range
filter, with the no-return handling the issue asks for), see :func:`classify_beams`:

- NaN, 0, negative and -inf readings are skipped;
- a reading below the scan's ``range_min`` is treated as ``range_max`` (slam_gmapping);
- ``+inf``, a reading >= the scan's ``range_max`` or above ``maxRange`` is a beam that
  returned nothing: it clears the cells up to ``maxUrange`` and marks none;
- a reading above ``maxUrange`` is cut to ``maxUrange``: it clears, marks nothing;
- any other reading clears the cells it crosses and marks its end cell.

Ray tracing follows gmapping's ``GridLineTraversal`` (Bresenham from the laser's cell to
the end cell; every cell but the last counts a miss, the last a hit if marked), done for
all beams at once with integer numpy arithmetic: a 720-beam scan takes a few ms.

The grid grows (as gmapping's map does) when a beam reaches beyond it, in whole blocks,
up to ``max_size`` metres a side; whatever lies beyond that is clipped.

The second half of the module compares a map with the true geometry of a world
(``apf_explorer.worlds.derived.footprints_2d``): :func:`rasterize_footprints` and
:func:`compare_with_truth`, used by ``bench/map_accuracy`` and the tests.

Per cell the grid also sums the hit points and the directions of the beams that ended
there (gmapping keeps the former, ``PointAccumulator::acc``): the scan matcher measures
to each cell's mean hit point and only matches a beam with cells seen from its side.

Coordinates: metres in the map frame; cell (row i, column j) spans
``[ox + j*res, ox + (j+1)*res) x [oy + i*res, oy + (i+1)*res)``; row 0 is the bottom
(lowest y) row, as in nav_msgs/OccupancyGrid.
"""
import math

import numpy as np

#: [m] height of the hokuyo above the ground (URDF): a planar scan sees the obstacles
#: whose footprint spans it, which is what a map is compared with
LIDAR_HEIGHT = 0.2

UNKNOWN, FREE, OCCUPIED = -1, 0, 100


def classify_beams(ranges, range_min, range_max, max_range, max_urange):
    """Per-beam (valid, length, mark) following the rules in the module docstring.

    ranges: readings [m] (any float array, inf/NaN allowed). Returns three arrays of
    len(ranges): ``valid`` (bool: the beam is used), ``length`` [m] (how far it is
    traced; 0 where not valid) and ``mark`` (bool: its end cell is marked occupied).
    """
    r = np.asarray(ranges, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(r) | (r == np.inf)
        valid &= r > 0.0
        r = np.where(valid & (r < range_min), range_max, r)
        no_return = valid & ((r >= range_max) | (r > max_range))
        length = np.where(no_return, max_urange, np.minimum(r, max_urange))
        mark = valid & ~no_return & (r <= max_urange)
    length = np.where(valid, length, 0.0)
    return valid, length, mark


class OccupancyGrid:
    """Hit/miss-count occupancy grid; see the module docstring for the cell model.

    resolution [m] (gmapping's ``delta``), xmin/ymin/xmax/ymax [m]: the initial extent,
    occ_thresh (0..1): hits / visits above it is occupied; max_size [m]: the grid never
    grows wider or taller than this; grow_step [m]: growth comes in blocks this large.
    """

    def __init__(self, resolution=0.05, xmin=-12.0, ymin=-12.0, xmax=12.0, ymax=12.0,
                 occ_thresh=0.25, max_size=100.0, grow_step=2.0):
        if not resolution > 0:
            raise ValueError("resolution must be > 0")
        if not (xmax > xmin and ymax > ymin):
            raise ValueError("need xmax > xmin and ymax > ymin")
        if not 0.0 <= occ_thresh < 1.0:
            raise ValueError("occ_thresh must be in [0, 1)")
        self.resolution = float(resolution)
        self.occ_thresh = float(occ_thresh)
        self.max_cells = max(int(round(max_size / self.resolution)), 1)
        self.grow_cells = max(int(round(grow_step / self.resolution)), 1)
        self.origin_x, self.origin_y = float(xmin), float(ymin)
        width = int(math.ceil((xmax - xmin) / self.resolution - 1e-9))
        height = int(math.ceil((ymax - ymin) / self.resolution - 1e-9))
        if width > self.max_cells or height > self.max_cells:
            raise ValueError("the initial extent is larger than max_size")
        self.hits = np.zeros((height, width), np.int32)
        self.visits = np.zeros((height, width), np.int32)
        # sums of the hit points' coordinates [m] (gmapping's PointAccumulator::acc):
        # the scan matcher measures distances to each occupied cell's mean hit point
        self.sum_x = np.zeros((height, width), np.float64)
        self.sum_y = np.zeros((height, width), np.float64)
        # sums of the unit directions of the beams that ended in each cell: which side
        # of a surface the robot saw (both faces of a thin wall are told apart by it)
        self.sum_ux = np.zeros((height, width), np.float64)
        self.sum_uy = np.zeros((height, width), np.float64)
        self.version = 0     # incremented by every change (integrate, reset, growth)

    # -- geometry --------------------------------------------------------------------
    @property
    def width(self):
        return self.hits.shape[1]

    @property
    def height(self):
        return self.hits.shape[0]

    def bounds(self):
        """(xmin, ymin, xmax, ymax) [m] of the grid as it is now."""
        return (self.origin_x, self.origin_y, self.origin_x + self.width * self.resolution,
                self.origin_y + self.height * self.resolution)

    def cell_of(self, x, y):
        """Column and row indices (int arrays, may lie outside) of the points (x, y)."""
        j = np.floor((np.asarray(x, dtype=np.float64) - self.origin_x) / self.resolution)
        i = np.floor((np.asarray(y, dtype=np.float64) - self.origin_y) / self.resolution)
        return j.astype(np.int64), i.astype(np.int64)

    def cell_centres(self):
        """(xs, ys): 1-D arrays of the column and row centre coordinates [m]."""
        res = self.resolution
        return (self.origin_x + (np.arange(self.width) + 0.5) * res,
                self.origin_y + (np.arange(self.height) + 0.5) * res)

    def reset(self):
        """Forget everything (keeps the current extent)."""
        self.hits[:] = 0
        self.visits[:] = 0
        for a in (self.sum_x, self.sum_y, self.sum_ux, self.sum_uy):
            a[:] = 0.0
        self.version += 1

    def ensure_contains(self, jmin, imin, jmax, imax):
        """Grow so that columns jmin..jmax and rows imin..imax exist (clipped at max_size).

        Indices are relative to the current origin; returns the (column, row) shift the
        existing cells underwent (how much every old index grew).
        """
        h, w = self.height, self.width
        step, cap = self.grow_cells, self.max_cells
        add_left = 0 if jmin >= 0 else -(-(-jmin) // step) * step
        add_right = 0 if jmax < w else -(-(jmax - w + 1) // step) * step
        add_bottom = 0 if imin >= 0 else -(-(-imin) // step) * step
        add_top = 0 if imax < h else -(-(imax - h + 1) // step) * step
        # clip at max_size, keeping the already existing cells
        room_x, room_y = max(cap - w, 0), max(cap - h, 0)
        if add_left + add_right > room_x:
            add_left = min(add_left, room_x)
            add_right = min(add_right, room_x - add_left)
        if add_bottom + add_top > room_y:
            add_bottom = min(add_bottom, room_y)
            add_top = min(add_top, room_y - add_bottom)
        if not (add_left or add_right or add_bottom or add_top):
            return 0, 0
        pad = ((add_bottom, add_top), (add_left, add_right))
        self.hits = np.pad(self.hits, pad)
        self.visits = np.pad(self.visits, pad)
        self.sum_x = np.pad(self.sum_x, pad)
        self.sum_y = np.pad(self.sum_y, pad)
        self.sum_ux = np.pad(self.sum_ux, pad)
        self.sum_uy = np.pad(self.sum_uy, pad)
        self.origin_x -= add_left * self.resolution
        self.origin_y -= add_bottom * self.resolution
        self.version += 1
        return add_left, add_bottom

    # -- updating --------------------------------------------------------------------
    def integrate(self, origin, ends, mark):
        """Trace beams from ``origin`` (x, y) [m] to ``ends`` (N x 2) [m].

        Every cell a beam crosses counts a miss; its end cell counts a hit where
        ``mark`` is true and nothing otherwise (gmapping clears all cells but the last).
        Returns the number of cells updated (misses + hits).
        """
        ends = np.asarray(ends, dtype=np.float64).reshape(-1, 2)
        mark = np.asarray(mark, dtype=bool).reshape(-1)
        if len(ends) == 0:
            return 0
        j0, i0 = self.cell_of(origin[0], origin[1])
        j1, i1 = self.cell_of(ends[:, 0], ends[:, 1])
        sj, si = self.ensure_contains(min(int(j0), int(j1.min())), min(int(i0), int(i1.min())),
                                      max(int(j0), int(j1.max())), max(int(i0), int(i1.max())))
        j0, i0, j1, i1 = j0 + sj, i0 + si, j1 + sj, i1 + si
        dj, di = j1 - j0, i1 - i0
        n = np.maximum(np.abs(dj), np.abs(di))           # cells before the end cell
        total = int(n.sum())
        h, w = self.height, self.width
        updated = 0
        if total:
            beam = np.repeat(np.arange(len(n)), n)
            k = np.arange(total, dtype=np.int64) - np.repeat(np.cumsum(n) - n, n)
            nb = n[beam]
            # nearest cell to the exact line, in integers: floor(k*d/n + 1/2)
            cj = j0 + (2 * k * dj[beam] + nb) // (2 * nb)
            ci = i0 + (2 * k * di[beam] + nb) // (2 * nb)
            # every cell of a line lies between its two ends: clip only if an end is off
            if (min(int(j0), int(j1.min())) < 0 or min(int(i0), int(i1.min())) < 0
                    or max(int(j0), int(j1.max())) >= w or max(int(i0), int(i1.max())) >= h):
                inside = (cj >= 0) & (cj < w) & (ci >= 0) & (ci < h)
                cj, ci = cj[inside], ci[inside]
            flat = ci * w + cj
            self.visits.reshape(-1)[:] += np.bincount(flat, minlength=h * w).astype(np.int32)
            updated += len(flat)
        if mark.any():
            ej, ei = j1[mark], i1[mark]
            pts = ends[mark]
            inside = (ej >= 0) & (ej < w) & (ei >= 0) & (ei < h)
            flat = ei[inside] * w + ej[inside]
            pts = pts[inside]
            np.add.at(self.hits.reshape(-1), flat, 1)
            np.add.at(self.visits.reshape(-1), flat, 1)
            np.add.at(self.sum_x.reshape(-1), flat, pts[:, 0])
            np.add.at(self.sum_y.reshape(-1), flat, pts[:, 1])
            ux, uy = pts[:, 0] - origin[0], pts[:, 1] - origin[1]
            norm = np.maximum(np.hypot(ux, uy), 1e-12)
            np.add.at(self.sum_ux.reshape(-1), flat, ux / norm)
            np.add.at(self.sum_uy.reshape(-1), flat, uy / norm)
            updated += len(flat)
        self.version += 1
        return updated

    def integrate_scan(self, pose, beam_origin, beam_dirs, lengths, valid, mark):
        """Integrate one scan seen from the base ``pose`` (x, y, theta) in the map frame.

        beam_origin (2,): the laser's position in the base frame [m]; beam_dirs (N x 2):
        unit beam directions in the base frame; lengths [m], valid, mark: from
        :func:`classify_beams`. Returns the number of cells updated.
        """
        x, y, th = pose
        c, s = math.cos(th), math.sin(th)
        ox = x + c * beam_origin[0] - s * beam_origin[1]
        oy = y + s * beam_origin[0] + c * beam_origin[1]
        d = np.asarray(beam_dirs, dtype=np.float64)[valid]
        r = np.asarray(lengths, dtype=np.float64)[valid]
        wx = c * d[:, 0] - s * d[:, 1]
        wy = s * d[:, 0] + c * d[:, 1]
        ends = np.column_stack((ox + r * wx, oy + r * wy))
        return self.integrate((ox, oy), ends, np.asarray(mark)[valid])

    # -- reading -------------------------------------------------------------------
    def occupancy(self):
        """int8 array (height x width), row 0 at the bottom: -1 unknown, 0 free, 100 occupied."""
        out = np.full(self.hits.shape, UNKNOWN, np.int8)
        seen = self.visits > 0
        occupied = self.hits > self.occ_thresh * self.visits
        out[seen] = FREE
        out[seen & occupied] = OCCUPIED
        return out

    def occupied_mask(self):
        """bool array: cells that :meth:`occupancy` calls occupied."""
        return (self.visits > 0) & (self.hits > self.occ_thresh * self.visits)

    def mean_hits(self):
        """(mx, my): mean hit point [m] of every cell (the cell centre where no hit)."""
        xs, ys = self.cell_centres()
        with np.errstate(invalid="ignore", divide="ignore"):
            mx = np.where(self.hits > 0, self.sum_x / self.hits, xs[None, :])
            my = np.where(self.hits > 0, self.sum_y / self.hits, ys[:, None])
        return mx, my

    def mean_directions(self):
        """(ux, uy): mean unit direction of the beams that ended in each cell (0 if none);
        its length is 1 when all came from one side, about 0 when from opposite sides."""
        with np.errstate(invalid="ignore", divide="ignore"):
            ux = np.where(self.hits > 0, self.sum_ux / self.hits, 0.0)
            uy = np.where(self.hits > 0, self.sum_uy / self.hits, 0.0)
        return ux, uy

    def probability(self):
        """float array: hits / visits, -1 where never visited."""
        with np.errstate(invalid="ignore", divide="ignore"):
            p = self.hits / self.visits
        return np.where(self.visits > 0, p, -1.0)


# --------------------------------------------------------------------- ground truth


def rasterize_footprints(footprints, origin_x, origin_y, resolution, width, height,
                         zmin=None, zmax=None):
    """bool (height x width): cells whose centre lies inside an obstacle footprint.

    footprints: ``apf_explorer.worlds.derived.Footprint`` objects (convex polygons and circles),
    in the map frame. With ``zmin``/``zmax`` [m] only obstacles that overlap that height
    band count (a planar lidar at height z sees the ones with zmin <= z <= zmax).
    """
    xs = origin_x + (np.arange(width) + 0.5) * resolution
    ys = origin_y + (np.arange(height) + 0.5) * resolution
    gx, gy = np.meshgrid(xs, ys)
    out = np.zeros((height, width), bool)
    for fp in footprints:
        if zmin is not None and fp.zmax < zmin:
            continue
        if zmax is not None and fp.zmin > zmax:
            continue
        if fp.kind == "circle":
            cx, cy = fp.centre
            r = fp.radius
            j0, j1 = np.searchsorted(xs, [cx - r, cx + r])
            i0, i1 = np.searchsorted(ys, [cy - r, cy + r])
            sub = (gx[i0:i1, j0:j1] - cx) ** 2 + (gy[i0:i1, j0:j1] - cy) ** 2 <= r * r
            out[i0:i1, j0:j1] |= sub
            continue
        pts = np.asarray(fp.points, dtype=np.float64)
        j0, j1 = np.searchsorted(xs, [pts[:, 0].min(), pts[:, 0].max()])
        i0, i1 = np.searchsorted(ys, [pts[:, 1].min(), pts[:, 1].max()])
        if j1 <= j0 or i1 <= i0:
            continue
        px, py = gx[i0:i1, j0:j1], gy[i0:i1, j0:j1]
        inside = np.ones(px.shape, bool)
        for k in range(len(pts)):               # counter-clockwise convex outline
            ax, ay = pts[k]
            bx, by = pts[(k + 1) % len(pts)]
            inside &= (bx - ax) * (py - ay) - (by - ay) * (px - ax) >= -1e-12
        out[i0:i1, j0:j1] |= inside
    return out


def _dilate(mask, cells):
    """Binary dilation with a (2 cells + 1) square, in numpy."""
    if cells <= 0:
        return mask.copy()
    out = mask.copy()
    h, w = mask.shape
    for di in range(-cells, cells + 1):
        for dj in range(-cells, cells + 1):
            if di == 0 and dj == 0:
                continue
            src = mask[max(0, -di):h - max(0, di), max(0, -dj):w - max(0, dj)]
            out[max(0, di):h - max(0, -di), max(0, dj):w - max(0, -dj)] |= src
    return out


def compare_with_truth(occupancy, truth, tolerance_cells=1, seen_cells=2):
    """Agreement of a map with the true obstacle raster of the same geometry.

    occupancy: int8 (-1/0/100) map; truth: bool raster of :func:`rasterize_footprints`.

    - ``agreement``: over the cells the map knows, the share that agree with the truth,
      a cell of tolerance at edges: a map-occupied cell agrees if a true obstacle cell
      lies within ``tolerance_cells`` (chessboard distance), a map-free cell if a true
      free cell does;
    - ``wall_coverage``: of the obstacle surface cells the robot saw (true obstacle
      cells next to true free space that have a map-known free cell within
      ``seen_cells``), the share with a map-occupied cell within ``tolerance_cells``;
    - ``occupied_precision``: the share of map-occupied cells within tolerance of an
      obstacle; ``free_error``: the share of map-free cells deep inside obstacles.

    Returns a dict of those figures and the cell counts behind them.
    """
    occupancy = np.asarray(occupancy)
    truth = np.asarray(truth, bool)
    if occupancy.shape != truth.shape:
        raise ValueError("map %s and truth %s differ in shape" % (occupancy.shape, truth.shape))
    known = occupancy >= 0
    occ = occupancy == OCCUPIED
    free = occupancy == FREE
    near_obstacle = _dilate(truth, tolerance_cells)
    near_free = _dilate(~truth, tolerance_cells)
    occ_ok = occ & near_obstacle
    free_ok = free & near_free
    n_known, n_occ, n_free = int(known.sum()), int(occ.sum()), int(free.sum())
    surface = truth & _dilate(~truth, 1)
    seen = surface & _dilate(free & ~truth, seen_cells)
    covered = seen & _dilate(occ, tolerance_cells)
    n_seen = int(seen.sum())
    return {
        "known_cells": n_known, "occupied_cells": n_occ, "free_cells": n_free,
        "agreeing_cells": int(occ_ok.sum() + free_ok.sum()),
        "agreement": (float(occ_ok.sum() + free_ok.sum()) / n_known) if n_known else float("nan"),
        "occupied_precision": float(occ_ok.sum()) / n_occ if n_occ else float("nan"),
        "free_error": float((free & ~near_free).sum()) / n_free if n_free else float("nan"),
        "seen_wall_cells": n_seen, "covered_wall_cells": int(covered.sum()),
        "wall_coverage": float(covered.sum()) / n_seen if n_seen else float("nan"),
    }
