"""Scan matching against the map built so far (report chapter 7, gmapping's scan matcher).

The rospy-free pose corrector of the ``slam_gmapping`` node. gmapping refines each
particle's odometry pose by hill climbing on a scan-to-map score (its ``ScanMatcher``:
``optimize`` with the parameters ``sigma``, ``lstep``, ``astep``, ``iterations``); this
module does the same for a single hypothesis:

- :class:`LikelihoodField`: the distance d(p) [m] from a point to the mean hit point
  of the nearest occupied cell of the map (gmapping measures to the cells' mean points
  too), capped at ``max_dist``;
- score of a base pose x = (x, y, theta) given the scan's end points q_i (base frame)::

      s(x) = 1/N sum_i exp(-d(R(theta) q_i + t)^2 / (2 sigma^2))      in [0, 1]

  (gmapping sums exp(-d^2 / sigma) over a 3x3-cell kernel; a Gaussian in the distance
  field keeps ``sigma`` a length in metres and needs no kernel). As gmapping accepts a
  cell only if the cell before it along the beam is free, a beam only matches cells
  the map saw from the same side (mean incoming beam direction): the two faces of a
  0.2 m wall, both mapped, are not confused;
- :meth:`ScanMatcher.match`: a small correlative search around the odometry
  prediction (``search_linear``, ``search_angular``) picks the start, then gmapping's
  ``optimize`` - try +-lstep in x and y and +-astep in theta, take the best improving
  move, halve the steps when none improves, stop after ``iterations`` halvings - runs
  first on ``coarse_levels`` coarser copies of the score (sigma and steps doubled per
  level), so that an offset of a few decimetres and degrees is still captured;
- :meth:`ScanMatcher.covariance`: the Gauss-Newton (Laplace) covariance of the matched
  pose, sigma^2 (sum_i J_i^T J_i)^-1 over the end points within 3 sigma of the map,
  J_i the point-to-line derivative along the local surface normal (fitted to the mean
  hit points around the matched cell); its Gaussian entropy is what the node publishes
  on ``~entropy`` (gmapping publishes the entropy of its particles' pose spread).

A match is accepted when its score reaches ``minimum_score`` and it stays within
``max_correction`` of the prediction; otherwise the caller keeps the odometry pose
(gmapping's "Scan Matching Failed, using odometry").

:class:`Mapper` is the node's whole mapping step (when to process a scan, prediction,
matching, the map -> odom correction, the map update), rospy-free so that the
benchmark can replay recorded runs through it. The report's chapter 7 describes gmapping
in words; it has no numbered equations.

Poses are (x [m], y [m], theta [rad]) in the map frame, composed with
:mod:`apf_explorer.geometry`'s SE(2) helpers.
"""
import math
import time

import numpy as np

from apf_explorer.geometry import se2_compose, se2_inverse, wrap_angle
from apf_explorer.mapping.grid import classify_beams

try:                                     # distance transform with labels (fast)
    import cv2
except ImportError:                      # pragma: no cover - the venv has opencv
    cv2 = None


NORMAL_REACH = 2   # [cells] neighbourhood radius for the surface normals


def _nearest_labels(occupied):
    """Index (into np.flatnonzero(occupied)) of the occupied cell nearest to every cell."""
    if cv2 is not None:
        _, labels = cv2.distanceTransformWithLabels(
            (~occupied).astype(np.uint8), cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)
        labels -= 1                           # cv2 numbers the zero pixels 1.. row-major
        return labels
    # fallback without OpenCV: brute force (small maps only)
    cells = np.argwhere(occupied)
    ii, jj = np.indices(occupied.shape)
    best = np.full(occupied.shape, np.inf)
    labels = np.zeros(occupied.shape, np.intp)
    for k, (i, j) in enumerate(cells):
        d = (ii - i) ** 2 + (jj - j) ** 2
        closer = d < best
        best[closer], labels[closer] = d[closer], k
    return labels


class LikelihoodField:
    """Distance from any point to the nearest occupied cell's mean hit point.

    gmapping's score looks, for each end point, for the best matching occupied cell
    near it and measures the distance to that cell's mean hit point (sub-cell
    accuracy). Here the nearest occupied cell of every cell comes from a distance
    transform with labels (OpenCV), and the distance is measured exactly from the query
    point to that cell's mean point.

    occupied: bool (rows x columns, row 0 at the bottom); origin_x/origin_y [m]: the
    outer corner of cell (0, 0); resolution [m]; mean_x/mean_y: the mean hit point [m]
    of every cell (None: the cell centres); max_dist [m]: distances are capped here,
    and points off the map read max_dist.
    """

    def __init__(self, occupied, origin_x, origin_y, resolution, mean_x=None, mean_y=None,
                 max_dist=1.0, dir_x=None, dir_y=None, sums=None, labels=None):
        occupied = np.asarray(occupied, bool)
        self.resolution = float(resolution)
        self.origin_x, self.origin_y = float(origin_x), float(origin_y)
        self.max_dist = float(max_dist)
        self.height, self.width = occupied.shape
        self.occupied = occupied
        self._sums = None
        flat = np.flatnonzero(occupied)
        self.occupied_cells = len(flat)
        if not len(flat):
            return
        self.cell_i, self.cell_j = np.divmod(flat, self.width)
        if sums is not None:
            # the grid's per-cell sums (sum_x, sum_y, sum_ux, sum_uy, hits): means only
            # where they are read (the occupied cells, and the normals' neighbourhoods),
            # not divided out over the whole region for every scan
            self._sums = tuple(np.asarray(a) for a in sums)
            sx, sy, sux, suy, hits = (a[self.cell_i, self.cell_j] for a in self._sums)
            self.point_x, self.point_y = sx / hits, sy / hits
            self.point_ux, self.point_uy = sux / hits, suy / hits
            self.has_directions = True
            self.labels = (_nearest_labels(occupied).ravel() if labels is None
                           else labels)
            return
        if mean_x is None or mean_y is None:
            self.mean_x = self.origin_x + (np.arange(self.width) + 0.5)[None, :] \
                * self.resolution + np.zeros(occupied.shape)
            self.mean_y = self.origin_y + (np.arange(self.height) + 0.5)[:, None] \
                * self.resolution + np.zeros(occupied.shape)
        else:
            self.mean_x, self.mean_y = np.asarray(mean_x), np.asarray(mean_y)
        self.point_x = self.mean_x.ravel()[flat]      # mean hit point of each occupied cell
        self.point_y = self.mean_y.ravel()[flat]
        self.has_directions = dir_x is not None and dir_y is not None
        if self.has_directions:                       # mean incoming beam direction
            self.point_ux = np.asarray(dir_x).ravel()[flat]
            self.point_uy = np.asarray(dir_y).ravel()[flat]
        self.labels = _nearest_labels(occupied).ravel() if labels is None else labels

    def _means_at(self, ci, cj):
        """Mean hit points (x, y) of the cells (ci, cj) (NaN for cells never hit when
        built from sums)."""
        if self._sums is None:
            return self.mean_x[ci, cj], self.mean_y[ci, cj]
        sx, sy, _, _, hits = self._sums
        with np.errstate(invalid="ignore", divide="ignore"):
            h = hits[ci, cj]
            return sx[ci, cj] / h, sy[ci, cj] / h

    @property
    def empty(self):
        return self.occupied_cells == 0

    def _label(self, x, y):
        """(index of the nearest occupied cell, inside-the-map mask) for points (x, y);
        the index of a point off the map is meaningless (callers mask it)."""
        # the cells of floor((x - origin) / resolution), in fewer passes over the arrays
        # than clipping both axes (this runs for every point of every candidate pose):
        # one unsigned comparison per axis (negative cells wrap to huge numbers)
        j = np.floor((np.asarray(x, dtype=np.float64) - self.origin_x) / self.resolution)
        i = np.floor((np.asarray(y, dtype=np.float64) - self.origin_y) / self.resolution)
        j = j.astype(np.intp)
        i = i.astype(np.intp)
        inside = j.view(np.uintp) < self.width
        inside &= i.view(np.uintp) < self.height
        i *= self.width
        i += j
        return np.take(self.labels, i, mode="clip"), inside

    def nearest(self, x, y):
        """(nx, ny, inside): the mean point of the occupied cell nearest to each point."""
        lab, inside = self._label(x, y)
        return self.point_x[lab], self.point_y[lab], inside

    def distance(self, x, y, ux=None, uy=None):
        """Distance [m] (capped at max_dist) to the nearest occupied cell's mean point.

        With the beam directions (ux, uy) of the points, a cell that the map saw only
        from the other side (mean incoming direction against the beam: dot < -0.3,
        gmapping's "the cell before the hit must be free" rule in another form) does not
        count: the point reads max_dist.
        """
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        if self.empty:
            return np.full(np.broadcast(x, y).shape, self.max_dist)
        lab, inside = self._label(x, y)
        d = np.hypot(x - self.point_x[lab], y - self.point_y[lab])
        if ux is not None and self.has_directions:
            inside = inside & (ux * self.point_ux[lab] + uy * self.point_uy[lab] >= -0.3)
        return np.where(inside, np.minimum(d, self.max_dist), self.max_dist)

    def gradient(self, x, y):
        """Gradient (dd/dx, dd/dy) of :meth:`distance`: unit vectors away from the
        nearest point (0 where the distance is capped or zero)."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        if self.empty:
            return np.zeros(x.shape), np.zeros(x.shape)
        nx, ny, inside = self.nearest(x, y)
        dx, dy = x - nx, y - ny
        d = np.hypot(dx, dy)
        ok = inside & (d > 1e-9) & (d < self.max_dist)
        safe = np.where(ok, d, 1.0)
        return np.where(ok, dx / safe, 0.0), np.where(ok, dy / safe, 0.0)

    def normals(self, x, y):
        """Surface normals (nx, ny, ok) at the nearest occupied cell of each point.

        The normal is the minor axis of the mean hit points of the occupied cells within
        NORMAL_REACH cells of it (ok False where fewer than 3 such cells: no line to fit).
        The sign is arbitrary. Used for the point-to-line covariance.
        """
        x = np.asarray(x, dtype=np.float64).ravel()
        y = np.asarray(y, dtype=np.float64).ravel()
        if self.empty:
            return np.zeros(len(x)), np.zeros(len(x)), np.zeros(len(x), bool)
        lab, inside = self._label(x, y)
        off = np.arange(-NORMAL_REACH, NORMAL_REACH + 1)
        ci = self.cell_i[lab][:, None, None] + off[None, :, None]
        cj = self.cell_j[lab][:, None, None] + off[None, None, :]
        valid = (ci >= 0) & (ci < self.height) & (cj >= 0) & (cj < self.width)
        ci, cj = np.clip(ci, 0, self.height - 1), np.clip(cj, 0, self.width - 1)
        w = (self.occupied[ci, cj] & valid).reshape(len(x), -1).astype(np.float64)
        mean_x, mean_y = self._means_at(ci, cj)
        px = np.where(w > 0, mean_x.reshape(len(x), -1), 0.0)
        py = np.where(w > 0, mean_y.reshape(len(x), -1), 0.0)
        n = w.sum(axis=1)
        safe = np.maximum(n, 1.0)
        mx, my = (w * px).sum(axis=1) / safe, (w * py).sum(axis=1) / safe
        ex, ey = px - mx[:, None], py - my[:, None]
        a = (w * ex * ex).sum(axis=1)
        b = (w * ex * ey).sum(axis=1)
        c = (w * ey * ey).sum(axis=1)
        phi = 0.5 * np.arctan2(2.0 * b, a - c)           # direction of the major axis
        ok = inside & (n >= 3)
        return -np.sin(phi), np.cos(phi), ok


class MatchResult:
    """What :meth:`ScanMatcher.match` found.

    pose: the matched base pose (x, y, theta); score: s(pose) in [0, 1];
    initial_score: s at the prediction; accepted: score >= minimum_score and the
    correction within bounds; reason: '' if accepted, else why not; evaluations: how
    many candidate poses were scored.
    """

    __slots__ = ("pose", "score", "initial_score", "accepted", "reason", "evaluations")

    def __init__(self, pose, score, initial_score, accepted, reason, evaluations):
        self.pose, self.score, self.initial_score = pose, score, initial_score
        self.accepted, self.reason, self.evaluations = accepted, reason, evaluations

    def __repr__(self):
        return ("MatchResult(pose=(%.4f, %.4f, %.4f), score=%.4f, initial=%.4f, "
                "accepted=%s%s)" % (self.pose + (self.score, self.initial_score, self.accepted,
                                                 ", " + self.reason if self.reason else "")))


class ScanMatcher:
    """Single-hypothesis hill-climbing scan-to-map matcher (gmapping's ``optimize``).

    sigma [m]: end-point error of the score; lstep [m], astep [rad]: initial steps;
    iterations: step halvings before stopping; coarse_levels: coarser passes first
    (sigma and steps x 2 per level); minimum_score (0..1): below it the match is
    refused; max_correction_linear [m], max_correction_angular [rad]: a matched pose
    farther than this from the prediction is refused; min_points: fewer usable end
    points than this and no match is tried; max_iterations: moves per level at most;
    lskip: use every (lskip + 1)-th beam only (gmapping's ``lskip``);
    search_linear [m], search_angular [rad]: half-widths of the correlative search
    around the prediction that picks the climb's start (0 and 0: climb from the
    prediction, as gmapping does).
    """

    def __init__(self, sigma=0.05, lstep=0.05, astep=0.05, iterations=5, coarse_levels=1,
                 minimum_score=0.3, max_correction_linear=0.5, max_correction_angular=0.6,
                 min_points=20, max_iterations=200, lskip=0, search_linear=0.2,
                 search_angular=0.1):
        if not (sigma > 0 and lstep > 0 and astep > 0):
            raise ValueError("sigma, lstep and astep must be > 0")
        if iterations < 0 or coarse_levels < 0:
            raise ValueError("iterations and coarse_levels must be >= 0")
        self.sigma, self.lstep, self.astep = float(sigma), float(lstep), float(astep)
        self.iterations, self.coarse_levels = int(iterations), int(coarse_levels)
        self.minimum_score = float(minimum_score)
        self.max_correction_linear = float(max_correction_linear)
        self.max_correction_angular = float(max_correction_angular)
        self.min_points = int(min_points)
        self.max_iterations = int(max_iterations)
        self.lskip = int(lskip)
        self.search_linear = float(search_linear)
        self.search_angular = float(search_angular)

    # -- scoring -----------------------------------------------------------------------
    @staticmethod
    def transform(poses, points):
        """End points (N x 2, base frame) seen from each pose (P x 3) -> (P x N) x, y."""
        poses = np.atleast_2d(np.asarray(poses, dtype=np.float64))
        c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
        px, py = points[:, 0][None, :], points[:, 1][None, :]
        return poses[:, 0:1] + c * px - s * py, poses[:, 1:2] + s * px + c * py

    @staticmethod
    def rotate(poses, dirs):
        """Beam directions (N x 2, base frame) seen from each pose -> (P x N) ux, uy."""
        if dirs is None:
            return None, None
        poses = np.atleast_2d(np.asarray(poses, dtype=np.float64))
        c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
        return c * dirs[:, 0][None, :] - s * dirs[:, 1][None, :], \
            s * dirs[:, 0][None, :] + c * dirs[:, 1][None, :]

    def scores(self, field, poses, points, sigma=None, dirs=None):
        """s(x) for each pose (P x 3) -> (P,) array, see the module docstring.

        dirs (N x 2, base frame): the beams' directions; with them, end points are only
        matched with cells seen from their side (LikelihoodField.distance).
        """
        sigma = sigma or self.sigma
        wx, wy = self.transform(poses, points)
        ux, uy = self.rotate(poses, dirs)
        d = field.distance(wx, wy, ux, uy)
        return np.exp(-(d * d) / (2.0 * sigma * sigma)).mean(axis=1)

    def _climb(self, field, pose, points, dirs, sigma, lstep, astep, budget):
        """gmapping's optimize at one sigma: returns (pose, score, evaluations)."""
        pose = np.asarray(pose, dtype=np.float64)
        best = float(self.scores(field, pose, points, sigma, dirs)[0])
        evaluations = 1
        halvings = 0
        moves = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
                         dtype=np.float64)
        while halvings <= self.iterations and evaluations < budget:
            steps = np.array([lstep, lstep, astep])
            candidates = pose + moves * steps
            s = self.scores(field, candidates, points, sigma, dirs)
            evaluations += len(candidates)
            k = int(np.argmax(s))
            if s[k] > best:
                best, pose = float(s[k]), candidates[k]
            else:
                halvings += 1
                lstep *= 0.5
                astep *= 0.5
        return pose, best, evaluations

    def _search(self, field, pose, points, dirs):
        """Correlative search: the best pose of a grid around ``pose`` at the coarsest
        sigma (spacing lstep * 2^coarse_levels and astep / 2, every 2nd end point).

        It catches the prediction errors a greedy climb misses (a few degrees of yaw
        with a decimetre of offset: the climb's first axis move can lead it astray).
        """
        level = 2.0 ** self.coarse_levels
        sigma = self.sigma * level
        lin = self.lstep * level
        ang = 0.5 * self.astep
        nl = int(math.floor(self.search_linear / lin + 1e-9))
        na = int(math.floor(self.search_angular / ang + 1e-9))
        offsets = np.arange(-nl, nl + 1) * lin
        dx, dy = [g.ravel() for g in np.meshgrid(offsets, offsets)]
        pts = points[::2]
        uv = None if dirs is None else dirs[::2]
        best, best_pose = -1.0, pose
        for k in range(-na, na + 1):
            th = pose[2] + k * ang
            c, s = math.cos(th), math.sin(th)
            rx = c * pts[:, 0] - s * pts[:, 1] + pose[0]
            ry = s * pts[:, 0] + c * pts[:, 1] + pose[1]
            ux = uy = None
            if uv is not None:
                ux = np.broadcast_to(c * uv[:, 0] - s * uv[:, 1], (len(dx), len(pts)))
                uy = np.broadcast_to(s * uv[:, 0] + c * uv[:, 1], (len(dx), len(pts)))
            d = field.distance(rx[None, :] + dx[:, None], ry[None, :] + dy[:, None], ux, uy)
            sc = np.exp(-(d * d) / (2.0 * sigma * sigma)).mean(axis=1)
            # prefer the smallest change among equal scores: the prediction is not worthless
            sc -= 1e-6 * (np.hypot(dx, dy) / lin + abs(k))
            i = int(np.argmax(sc))
            if sc[i] > best:
                best = float(sc[i])
                best_pose = np.array([pose[0] + dx[i], pose[1] + dy[i], th])
        return best_pose, (2 * na + 1) * len(dx)

    def match(self, field, predicted, points, dirs=None):
        """Refine the ``predicted`` base pose so that ``points`` (N x 2, base frame end
        points of the scan's marked beams, with their beam directions ``dirs`` N x 2 if
        known) fit ``field``. Returns a :class:`MatchResult`.
        """
        predicted = tuple(float(v) for v in predicted)
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if dirs is not None:
            dirs = np.asarray(dirs, dtype=np.float64).reshape(-1, 2)
        if field.empty:
            return MatchResult(predicted, 0.0, 0.0, False, "the map has no occupied cell", 0)
        if len(points) < self.min_points:
            return MatchResult(predicted, 0.0, 0.0, False,
                               "only %d end points (need %d)" % (len(points), self.min_points), 0)
        initial = float(self.scores(field, predicted, points, None, dirs)[0])
        pose = np.array(predicted)
        evaluations = 1
        if self.search_linear > 0 or self.search_angular > 0:
            pose, n = self._search(field, pose, points, dirs)
            evaluations += n
        for level in range(self.coarse_levels, -1, -1):
            f = 2.0 ** level
            pose, score, n = self._climb(field, pose, points, dirs, self.sigma * f,
                                         self.lstep * f, self.astep * f,
                                         self.max_iterations * 6)
            evaluations += n
        pose = (float(pose[0]), float(pose[1]), wrap_angle(float(pose[2])))
        dx, dy = pose[0] - predicted[0], pose[1] - predicted[1]
        dth = wrap_angle(pose[2] - predicted[2])
        if score < self.minimum_score:
            return MatchResult(pose, score, initial, False,
                               "score %.3f below minimum_score %.3f" % (score, self.minimum_score),
                               evaluations)
        if math.hypot(dx, dy) > self.max_correction_linear or abs(dth) > self.max_correction_angular:
            return MatchResult(pose, score, initial, False,
                               "correction (%.3f m, %.3f rad) beyond the limits (%.3f m, %.3f rad)"
                               % (math.hypot(dx, dy), dth, self.max_correction_linear,
                                  self.max_correction_angular), evaluations)
        return MatchResult(pose, score, initial, True, "", evaluations)

    # -- uncertainty -------------------------------------------------------------------
    def covariance(self, field, pose, points, prior_var=(1.0, 1.0, 1.0), dirs=None):
        """Gauss-Newton covariance (3 x 3) of ``pose`` from the end points near the map.

        Point-to-line: each end point within 3 sigma of the map constrains the pose
        along the surface normal there, J_i = n_i^T d p_i / d x, and
        cov = (sum_i J_i^T J_i / sigma^2 + diag(1 / prior_var))^-1. Directions the scan
        does not constrain (a corridor's length) keep the weak prior ``prior_var``
        ([m^2, m^2, rad^2]).
        """
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        wx, wy = self.transform(pose, points)
        wx, wy = wx[0], wy[0]
        ux, uy = self.rotate(pose, None if dirs is None else np.asarray(dirs).reshape(-1, 2))
        d = field.distance(wx, wy, None if ux is None else ux[0], None if uy is None else uy[0])
        near = d < 3.0 * self.sigma
        info = np.diag(1.0 / np.asarray(prior_var, dtype=np.float64))
        if near.any():
            nx, ny, ok = field.normals(wx[near], wy[near])
            rx, ry = wx[near][ok] - pose[0], wy[near][ok] - pose[1]
            nx, ny = nx[ok], ny[ok]
            jac = (nx, ny, -nx * ry + ny * rx)
            for a in range(3):                     # J^T J without BLAS (3 x 3)
                for b in range(a, 3):
                    v = float(np.dot(jac[a], jac[b])) / (self.sigma * self.sigma)
                    info[a, b] += v
                    if a != b:
                        info[b, a] += v
        return _inverse3(info)


def _inverse3(m):
    """Inverse of a symmetric positive definite 3 x 3 matrix (adjugate; no LAPACK call,
    whose thread pool is slow on a busy machine)."""
    a, b, c = m[0]
    _, d, e = m[1]
    f = m[2, 2]
    adj = np.array([[d * f - e * e, c * e - b * f, b * e - c * d],
                    [c * e - b * f, a * f - c * c, b * c - a * e],
                    [b * e - c * d, b * c - a * e, a * d - b * b]])
    det = a * adj[0, 0] + b * adj[0, 1] + c * adj[0, 2]
    return adj / det


def gaussian_entropy(cov):
    """Differential entropy [nats] of a Gaussian with covariance ``cov`` (k x k)."""
    cov = np.asarray(cov, dtype=np.float64)
    k = cov.shape[0]
    if k == 3:
        det = (cov[0, 0] * (cov[1, 1] * cov[2, 2] - cov[1, 2] * cov[2, 1])
               - cov[0, 1] * (cov[1, 0] * cov[2, 2] - cov[1, 2] * cov[2, 0])
               + cov[0, 2] * (cov[1, 0] * cov[2, 1] - cov[1, 1] * cov[2, 0]))
    else:
        det = float(np.linalg.det(cov))
    if not det > 0:
        return float("nan")
    return 0.5 * (k * math.log(2.0 * math.pi * math.e) + math.log(det))


# ------------------------------------------------------------------ the mapping step


class ScanUpdate:
    """What :meth:`Mapper.add_scan` did with one scan.

    processed: the scan went into the map; pose: the base pose in the map frame used
    for it; odom_pose: the odometry pose it came with; match: the MatchResult (None if
    no match was tried); entropy: Gaussian entropy [nats] of the matched pose (NaN if
    none); cpu_time [s]: process time spent on it.
    """

    __slots__ = ("processed", "pose", "odom_pose", "match", "entropy", "cpu_time")

    def __init__(self, processed, pose, odom_pose, match=None, entropy=float("nan"),
                 cpu_time=0.0):
        self.processed, self.pose, self.odom_pose = processed, pose, odom_pose
        self.match, self.entropy, self.cpu_time = match, entropy, cpu_time


class Mapper:
    """Single-hypothesis gmapping: odometry prediction -> scan matching -> map update.

    For every scan, with the odometry pose of the base at the scan's time:

    1. the travelled distance and the turned angle since the last processed scan are
       accumulated (gmapping sums the odometry increments); the scan is processed if
       it is the first, or they reach ``linear_update`` [m] / ``angular_update`` [rad],
       or ``temporal_update`` [s] (> 0) passed since the last processed one;
    2. prediction: pose = correction * odom_pose, correction being map <- odom;
    3. the scan's end points are matched against the map so far (``matcher``; None =
       odometry only); an accepted match replaces the prediction and the correction
       becomes pose * odom_pose^-1 (what tf map -> odom carries);
    4. the scan is ray traced into ``grid`` from that pose.

    The first scan is integrated at the odometry pose, so the map frame is the odom
    frame at the start (the correction starts as the identity), as in gmapping.
    """

    def __init__(self, grid, matcher=None, linear_update=0.2, angular_update=0.1,
                 temporal_update=-1.0, max_range=29.99, max_urange=10.0):
        self.grid = grid
        self.matcher = matcher
        self.linear_update = float(linear_update)
        self.angular_update = float(angular_update)
        self.temporal_update = float(temporal_update)
        self.max_range = float(max_range)
        self.max_urange = float(max_urange)
        if matcher is not None:
            # beyond 4 sigma of the coarsest level a point scores exp(-8): nothing
            self.field_max_dist = 4.0 * matcher.sigma * 2.0 ** matcher.coarse_levels
            self.field_margin = matcher.max_correction_linear
        else:
            self.field_max_dist, self.field_margin = 1.0, 0.0
        self.reset()

    def reset(self):
        """Back to the start: empty map, identity correction, nothing accumulated."""
        self.grid.reset()
        self._field_cache = None       # (grid layout, region, occupied, labels)
        self.correction = (0.0, 0.0, 0.0)
        self.last_odom = None          # odometry pose of the previous scan
        self.last_processed_time = None
        self.linear_distance = 0.0
        self.angular_distance = 0.0
        self.processed = 0
        self.matched = 0
        self.cpu_time = 0.0

    def pose_of(self, odom_pose):
        """The map pose the current correction gives for an odometry pose."""
        return se2_compose(self.correction, odom_pose)

    def field_around(self, pose, extent=None):
        """LikelihoodField of the grid's occupied cells within reach of ``pose``.

        extent [m]: how far from the pose the scan's end points lie (default: maxUrange);
        the field covers that plus the correction margin and the distance cap, so every
        point of every candidate pose reads what a field of the whole map would give.
        The nearest-cell labels (a distance transform) are kept while the occupied cells
        of a region containing this one do not change (a turn on the spot, a stop); the
        mean hit points are always read afresh.
        """
        g = self.grid
        if extent is None:
            extent = self.max_urange
        # whole metres, so that the next scans' regions often fit in this one
        reach = math.ceil(min(extent, self.max_urange) + self.field_margin
                          + self.field_max_dist + 2 * g.resolution)
        j0, i0 = g.cell_of(pose[0] - reach, pose[1] - reach)
        j1, i1 = g.cell_of(pose[0] + reach, pose[1] + reach)
        j0, i0 = max(int(j0), 0), max(int(i0), 0)
        j1, i1 = min(int(j1) + 1, g.width), min(int(i1) + 1, g.height)
        if j1 <= j0 or i1 <= i0:
            return LikelihoodField(np.zeros((1, 1), bool), g.origin_x, g.origin_y, g.resolution,
                                   max_dist=self.field_max_dist)
        layout = (g.origin_x, g.origin_y, g.width, g.height)    # changes when the map grows
        cache = self._field_cache
        if (cache is not None and cache[0] == layout and cache[1][0] <= i0 and cache[1][1] >= i1
                and cache[1][2] <= j0 and cache[1][3] >= j1):
            i0, i1, j0, j1 = cache[1]
        sl = (slice(i0, i1), slice(j0, j1))
        hits, visits = g.hits[sl], g.visits[sl]
        occupied = (visits > 0) & (hits > g.occ_thresh * visits)
        labels = None
        if cache is not None and cache[0] == layout and cache[1] == (i0, i1, j0, j1) \
                and np.array_equal(cache[2], occupied):
            labels = cache[3]
        field = LikelihoodField(occupied, g.origin_x + j0 * g.resolution,
                                g.origin_y + i0 * g.resolution, g.resolution,
                                max_dist=self.field_max_dist, labels=labels,
                                sums=(g.sum_x[sl], g.sum_y[sl], g.sum_ux[sl], g.sum_uy[sl], hits))
        if not field.empty:
            self._field_cache = (layout, (i0, i1, j0, j1), occupied, field.labels)
        return field

    def due(self, stamp, odom_pose):
        """Account for the motion to ``odom_pose`` (x, y, theta) at ``stamp`` [s] and say
        whether this scan is to be processed (step 1 of the class docstring). Call it
        for every scan, then :meth:`process` for those it accepts: the ranges of the
        others are never needed (the node does not even deserialise them)."""
        odom_pose = tuple(float(v) for v in odom_pose)
        if self.last_odom is not None:
            inc = se2_compose(se2_inverse(self.last_odom), odom_pose)
            self.linear_distance += math.hypot(inc[0], inc[1])
            self.angular_distance += abs(inc[2])
        self.last_odom = odom_pose
        return (self.last_processed_time is None
                or self.linear_distance >= self.linear_update
                or self.angular_distance >= self.angular_update
                or (self.temporal_update > 0
                    and stamp - self.last_processed_time >= self.temporal_update))

    def add_scan(self, stamp, odom_pose, ranges, range_min, range_max, beam_origin, beam_dirs):
        """Feed one scan. stamp [s]; odom_pose (x, y, theta) of the base in the odom frame;
        ranges [m]; range_min/range_max [m] of the scan; beam_origin (2,) and beam_dirs
        (N x 2): the laser position and the unit beam directions in the base frame.
        Returns a :class:`ScanUpdate`: :meth:`due`, then :meth:`process` if due.
        """
        t0 = time.process_time()
        if not self.due(stamp, odom_pose):
            return ScanUpdate(False, self.pose_of(self.last_odom), self.last_odom)
        return self.process(stamp, odom_pose, ranges, range_min, range_max, beam_origin,
                            beam_dirs, t0)

    def process(self, stamp, odom_pose, ranges, range_min, range_max, beam_origin, beam_dirs,
                t0=None):
        """Match and integrate a scan :meth:`due` accepted (steps 2-4); arguments as
        :meth:`add_scan`'s; t0: process time the update started (for cpu_time)."""
        if t0 is None:
            t0 = time.process_time()
        odom_pose = tuple(float(v) for v in odom_pose)
        valid, length, mark = classify_beams(ranges, range_min, range_max, self.max_range,
                                        self.max_urange)
        pose = self.pose_of(odom_pose)
        result, entropy = None, float("nan")
        if self.matcher is not None and self.last_processed_time is not None:
            dirs = np.asarray(beam_dirs, dtype=np.float64)
            sel = mark.copy()
            if self.matcher.lskip > 0:
                keep = np.zeros(len(sel), bool)
                keep[::self.matcher.lskip + 1] = True
                sel &= keep
            points = np.asarray(beam_origin, dtype=np.float64)[None, :] \
                + dirs[sel] * length[sel][:, None]
            field = self.field_around(pose, float(np.sqrt((points * points).sum(axis=1)).max())
                                      if len(points) else 0.0)
            result = self.matcher.match(field, pose, points, dirs[sel])
            if result.accepted:
                pose = result.pose
                self.correction = se2_compose(pose, se2_inverse(odom_pose))
                self.matched += 1
                entropy = gaussian_entropy(self.matcher.covariance(field, pose, points,
                                                                   dirs=dirs[sel]))
        self.grid.integrate_scan(pose, beam_origin, beam_dirs, length, valid, mark)
        self.last_processed_time = stamp
        self.linear_distance = self.angular_distance = 0.0
        self.processed += 1
        dt = time.process_time() - t0
        self.cpu_time += dt
        return ScanUpdate(True, pose, odom_pose, result, entropy, dt)
