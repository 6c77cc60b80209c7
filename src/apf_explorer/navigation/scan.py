"""Lidar scan geometry for the mission: a scan placed in the odometry frame, and the
free space around a point gathered over several scans (the exploration turns of the
technical report's section 6.1.5, the "[" / "]" escape's side choice of 6.1.6).

Rospy-free; :class:`Scan` is built by the navigation node from sensor_msgs/LaserScan
and by the test doubles from their own ray casts.
"""
import math

import numpy as np

from apf_explorer.geometry import TWO_PI, wrap_angle


def unit(v):
    """``v`` (2,) scaled to length 1; zeros for a zero vector."""
    v = np.asarray(v, dtype=float)
    n = math.hypot(v[0], v[1])
    return v / n if n > 1e-12 else np.zeros(2)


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
        sel = self.valid & (np.abs(wrap_angle(self.world_angles - angle)) <= half_width)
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
        sel = np.abs(wrap_angle(bearing - angle)) <= half_width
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
        sel = np.abs(wrap_angle(centres - angle)) <= half_width + math.pi / self.bins
        vals = self.dist[sel]
        vals = vals[~np.isnan(vals)]
        if vals.size == 0:
            return None
        return float(vals.min())

    def coverage(self):
        """Fraction of the bins that have been seen."""
        return float(np.mean(~np.isnan(self.dist)))
