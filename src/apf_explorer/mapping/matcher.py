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
  field keeps ``sigma`` a length in metres and needs no kernel);
- :meth:`ScanMatcher.match`: gmapping's ``optimize`` - from the odometry prediction
  try +-lstep in x and y and +-astep in theta, take the best improving move, halve the
  steps when none improves, stop after ``iterations`` halvings - run first on
  ``coarse_levels`` coarser copies of the score (sigma and steps doubled per level)
  so that an offset of a few decimetres and degrees is still captured;
- :meth:`ScanMatcher.covariance`: the Gauss-Newton (Laplace) covariance of the matched
  pose, sigma^2 (sum_i J_i^T J_i)^-1 over the end points within 3 sigma of the map,
  J_i = d d_i / d x; its Gaussian entropy is what the node publishes on ``~entropy``.

A match is accepted when its score reaches ``minimum_score`` and it stays within
``max_correction`` of the prediction; otherwise the caller keeps the odometry pose
(gmapping's "Scan Matching Failed, using odometry").

Poses are (x [m], y [m], theta [rad]) in the map frame; :func:`compose`,
:func:`inverse` are SE(2) helpers.
"""
import math
import time

import numpy as np

from apf_explorer.mapping.grid import classify_beams

try:                                     # distance transform with labels (fast)
    import cv2
except ImportError:                      # pragma: no cover - the venv has opencv
    cv2 = None


def wrap(angle):
    """Angle wrapped to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def compose(a, b):
    """SE(2) product a * b of poses (x, y, theta)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], wrap(a[2] + b[2]))


def inverse(a):
    """SE(2) inverse of the pose a."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], wrap(-a[2]))


def _nearest_labels(occupied):
    """Index (into np.flatnonzero(occupied)) of the occupied cell nearest to every cell."""
    if cv2 is not None:
        _, labels = cv2.distanceTransformWithLabels(
            (~occupied).astype(np.uint8), cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)
        return labels.astype(np.intp) - 1     # cv2 numbers the zero pixels 1.. row-major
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
                 max_dist=1.0):
        occupied = np.asarray(occupied, bool)
        self.resolution = float(resolution)
        self.origin_x, self.origin_y = float(origin_x), float(origin_y)
        self.max_dist = float(max_dist)
        self.height, self.width = occupied.shape
        flat = np.flatnonzero(occupied)
        self.occupied_cells = len(flat)
        if not len(flat):
            return
        if mean_x is None or mean_y is None:
            i, j = np.divmod(flat, self.width)
            px = self.origin_x + (j + 0.5) * self.resolution
            py = self.origin_y + (i + 0.5) * self.resolution
        else:
            px, py = np.asarray(mean_x).ravel()[flat], np.asarray(mean_y).ravel()[flat]
        labels = _nearest_labels(occupied)
        # the nearest point's coordinates for every cell; a border of "far" cells around
        self.near_x = np.pad(px[labels], 1, constant_values=np.inf)
        self.near_y = np.pad(py[labels], 1, constant_values=np.inf)

    @property
    def empty(self):
        return self.occupied_cells == 0

    def nearest(self, x, y):
        """(nx, ny): the mean point of the occupied cell nearest to each point (inf off map)."""
        j = np.floor((np.asarray(x, dtype=np.float64) - self.origin_x) / self.resolution) + 1
        i = np.floor((np.asarray(y, dtype=np.float64) - self.origin_y) / self.resolution) + 1
        j = np.clip(j, 0, self.width + 1).astype(np.intp)
        i = np.clip(i, 0, self.height + 1).astype(np.intp)
        return self.near_x[i, j], self.near_y[i, j]

    def distance(self, x, y):
        """Distance [m] (capped at max_dist) to the nearest occupied cell's mean point."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        if self.empty:
            return np.full(np.broadcast(x, y).shape, self.max_dist)
        nx, ny = self.nearest(x, y)
        with np.errstate(invalid="ignore"):
            d = np.hypot(x - nx, y - ny)
        return np.where(np.isfinite(d), np.minimum(d, self.max_dist), self.max_dist)

    def gradient(self, x, y):
        """Gradient (dd/dx, dd/dy) of :meth:`distance`: unit vectors away from the
        nearest point (0 where the distance is capped or zero)."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        nx, ny = self.nearest(x, y)
        with np.errstate(invalid="ignore", divide="ignore"):
            dx, dy = x - nx, y - ny
            d = np.hypot(dx, dy)
            ok = np.isfinite(d) & (d > 1e-9) & (d < self.max_dist)
            return np.where(ok, dx / d, 0.0), np.where(ok, dy / d, 0.0)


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
    lskip: use every (lskip + 1)-th beam only (gmapping's ``lskip``).
    """

    def __init__(self, sigma=0.05, lstep=0.05, astep=0.05, iterations=5, coarse_levels=2,
                 minimum_score=0.3, max_correction_linear=0.5, max_correction_angular=0.35,
                 min_points=20, max_iterations=200, lskip=0):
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

    # -- scoring -----------------------------------------------------------------------
    @staticmethod
    def transform(poses, points):
        """End points (N x 2, base frame) seen from each pose (P x 3) -> (P x N) x, y."""
        poses = np.atleast_2d(np.asarray(poses, dtype=np.float64))
        c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
        px, py = points[:, 0][None, :], points[:, 1][None, :]
        return poses[:, 0:1] + c * px - s * py, poses[:, 1:2] + s * px + c * py

    def scores(self, field, poses, points, sigma=None):
        """s(x) for each pose (P x 3) -> (P,) array, see the module docstring."""
        sigma = sigma or self.sigma
        wx, wy = self.transform(poses, points)
        d = field.distance(wx, wy)
        return np.exp(-(d * d) / (2.0 * sigma * sigma)).mean(axis=1)

    def _climb(self, field, pose, points, sigma, lstep, astep, budget):
        """gmapping's optimize at one sigma: returns (pose, score, evaluations)."""
        pose = np.asarray(pose, dtype=np.float64)
        best = float(self.scores(field, pose, points, sigma)[0])
        evaluations = 1
        halvings = 0
        moves = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
                         dtype=np.float64)
        while halvings <= self.iterations and evaluations < budget:
            steps = np.array([lstep, lstep, astep])
            candidates = pose + moves * steps
            s = self.scores(field, candidates, points, sigma)
            evaluations += len(candidates)
            k = int(np.argmax(s))
            if s[k] > best:
                best, pose = float(s[k]), candidates[k]
            else:
                halvings += 1
                lstep *= 0.5
                astep *= 0.5
        return pose, best, evaluations

    def match(self, field, predicted, points):
        """Refine the ``predicted`` base pose so that ``points`` (N x 2, base frame end
        points of the scan's marked beams) fit ``field``. Returns a :class:`MatchResult`.
        """
        predicted = tuple(float(v) for v in predicted)
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if field.empty:
            return MatchResult(predicted, 0.0, 0.0, False, "the map has no occupied cell", 0)
        if len(points) < self.min_points:
            return MatchResult(predicted, 0.0, 0.0, False,
                               "only %d end points (need %d)" % (len(points), self.min_points), 0)
        initial = float(self.scores(field, predicted, points)[0])
        pose = np.array(predicted)
        evaluations = 1
        for level in range(self.coarse_levels, -1, -1):
            f = 2.0 ** level
            pose, score, n = self._climb(field, pose, points, self.sigma * f, self.lstep * f,
                                         self.astep * f, self.max_iterations * 6)
            evaluations += n
        pose = (float(pose[0]), float(pose[1]), wrap(float(pose[2])))
        dx, dy = pose[0] - predicted[0], pose[1] - predicted[1]
        dth = wrap(pose[2] - predicted[2])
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
    def covariance(self, field, pose, points, prior_var=(1.0, 1.0, 1.0)):
        """Gauss-Newton covariance (3 x 3) of ``pose`` from the end points near the map.

        Directions the scan does not constrain (a corridor's length) keep the variance
        of the weak prior ``prior_var`` ([m^2, m^2, rad^2]).
        """
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        wx, wy = self.transform(pose, points)
        wx, wy = wx[0], wy[0]
        d = field.distance(wx, wy)
        near = d < 3.0 * self.sigma
        info = np.diag(1.0 / np.asarray(prior_var, dtype=np.float64))
        if near.any():
            gx, gy = field.gradient(wx[near], wy[near])
            rx, ry = wx[near] - pose[0], wy[near] - pose[1]
            jac = np.column_stack((gx, gy, -gx * ry + gy * rx))
            info = info + jac.T @ jac / (self.sigma * self.sigma)
        return np.linalg.inv(info)


def gaussian_entropy(cov):
    """Differential entropy [nats] of a Gaussian with covariance ``cov`` (k x k)."""
    cov = np.asarray(cov, dtype=np.float64)
    k = cov.shape[0]
    sign, logdet = np.linalg.slogdet(cov)
    if sign <= 0:
        return float("nan")
    return 0.5 * (k * math.log(2.0 * math.pi * math.e) + logdet)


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
                 temporal_update=-1.0, max_range=29.99, max_urange=10.0, field_margin=1.0):
        self.grid = grid
        self.matcher = matcher
        self.linear_update = float(linear_update)
        self.angular_update = float(angular_update)
        self.temporal_update = float(temporal_update)
        self.max_range = float(max_range)
        self.max_urange = float(max_urange)
        self.field_margin = float(field_margin)
        if matcher is not None:
            self.field_max_dist = 4.0 * matcher.sigma * 2.0 ** matcher.coarse_levels
        else:
            self.field_max_dist = 1.0
        self.reset()

    def reset(self):
        """Back to the start: empty map, identity correction, nothing accumulated."""
        self.grid.reset()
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
        return compose(self.correction, odom_pose)

    def field_around(self, pose):
        """LikelihoodField of the grid's occupied cells within reach of ``pose``."""
        g = self.grid
        reach = self.max_urange + self.field_margin + self.field_max_dist
        j0, i0 = g.cell_of(pose[0] - reach, pose[1] - reach)
        j1, i1 = g.cell_of(pose[0] + reach, pose[1] + reach)
        j0, i0 = max(int(j0), 0), max(int(i0), 0)
        j1, i1 = min(int(j1) + 1, g.width), min(int(i1) + 1, g.height)
        if j1 <= j0 or i1 <= i0:
            return LikelihoodField(np.zeros((1, 1), bool), g.origin_x, g.origin_y, g.resolution,
                                   max_dist=self.field_max_dist)
        sl = (slice(i0, i1), slice(j0, j1))
        hits, visits = g.hits[sl], g.visits[sl]
        occupied = (visits > 0) & (hits > g.occ_thresh * visits)
        with np.errstate(invalid="ignore", divide="ignore"):
            mx = g.sum_x[sl] / hits
            my = g.sum_y[sl] / hits
        return LikelihoodField(occupied, g.origin_x + j0 * g.resolution,
                               g.origin_y + i0 * g.resolution, g.resolution, mx, my,
                               max_dist=self.field_max_dist)

    def add_scan(self, stamp, odom_pose, ranges, range_min, range_max, beam_origin, beam_dirs):
        """Feed one scan. stamp [s]; odom_pose (x, y, theta) of the base in the odom frame;
        ranges [m]; range_min/range_max [m] of the scan; beam_origin (2,) and beam_dirs
        (N x 2): the laser position and the unit beam directions in the base frame.
        Returns a :class:`ScanUpdate`.
        """
        t0 = time.process_time()
        odom_pose = tuple(float(v) for v in odom_pose)
        if self.last_odom is not None:
            inc = compose(inverse(self.last_odom), odom_pose)
            self.linear_distance += math.hypot(inc[0], inc[1])
            self.angular_distance += abs(inc[2])
        self.last_odom = odom_pose
        due = (self.last_processed_time is None
               or self.linear_distance >= self.linear_update
               or self.angular_distance >= self.angular_update
               or (self.temporal_update > 0
                   and stamp - self.last_processed_time >= self.temporal_update))
        if not due:
            return ScanUpdate(False, self.pose_of(odom_pose), odom_pose)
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
            field = self.field_around(pose)
            result = self.matcher.match(field, pose, points)
            if result.accepted:
                pose = result.pose
                self.correction = compose(pose, inverse(odom_pose))
                self.matched += 1
                entropy = gaussian_entropy(self.matcher.covariance(field, pose, points))
        self.grid.integrate_scan(pose, beam_origin, beam_dirs, length, valid, mark)
        self.last_processed_time = stamp
        self.linear_distance = self.angular_distance = 0.0
        self.processed += 1
        dt = time.process_time() - t0
        self.cpu_time += dt
        return ScanUpdate(True, pose, odom_pose, result, entropy, dt)
