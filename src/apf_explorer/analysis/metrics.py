"""Figures of merit of a recorded mission (report chapter 8), rospy-free, numpy only.

- :func:`path_length`: the length of a sampled path, sum of the chords [m] (Fig. 17);
- :func:`odometry_error`: odometry minus ground truth in x, y and its norm, the ground
  truth linearly interpolated between its two samples nearest in time to each odometry
  sample (no extrapolation) (Figs. 8 and 18, the position given by eqs. 8-9 against the
  simulator's);
- :func:`yaw_comparison`: the IMU yaw (the odometry's yaw source, chapter 4.2) against
  ground truth, both unwrapped, the difference wrapped to [-pi, pi) (Fig. 19);
- :func:`tracking_error`: the controller's B-point tracking error e = q_local_goal -
  q_robot, eq. (46), its norm (Fig. 20);
- :func:`topic_rate`: a topic's mean rate in simulated time, (n - 1) / time span;
- :func:`mission_time`: from the first to the last non-zero wheel command.

Times are in simulated seconds throughout; nothing here looks at the wall clock.
"""
import math
from dataclasses import dataclass

import numpy as np

from apf_explorer.geometry import wrap_angle

MOVING_COMMAND = 1e-6    # [rad/s] a wheel command above this counts as moving


def path_length(x, y):
    """Sum of the distances between consecutive (x, y) samples [m]; NaNs are skipped."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if len(x) < 2:
        return 0.0
    return float(np.sum(np.hypot(np.diff(x), np.diff(y))))


def interpolate(t_src, v_src, t_query):
    """``v_src`` at ``t_query``, linear between the nearest samples; NaN outside the
    sampled time range. ``t_src`` must be non-decreasing."""
    t_src, v_src = np.asarray(t_src, dtype=float), np.asarray(v_src, dtype=float)
    t_query = np.asarray(t_query, dtype=float)
    out = np.full(t_query.shape, np.nan)
    if len(t_src) == 0:
        return out
    inside = (t_query >= t_src[0]) & (t_query <= t_src[-1])
    out[inside] = np.interp(t_query[inside], t_src, v_src)
    return out


def held(t_src, v_src, t_query):
    """``v_src`` at ``t_query`` as a command is applied: the last sample at or before each
    query time (zero-order hold); NaN before the first sample. ``t_src`` non-decreasing."""
    t_src, v_src = np.asarray(t_src, dtype=float), np.asarray(v_src, dtype=float)
    t_query = np.asarray(t_query, dtype=float)
    idx = np.searchsorted(t_src, t_query, side="right") - 1
    out = np.full(t_query.shape, np.nan)
    ok = idx >= 0
    out[ok] = v_src[idx[ok]]
    return out


def interpolate_angle(t_src, angle_src, t_query):
    """An angle at ``t_query`` (unwrapped, interpolated, wrapped to [-pi, pi))."""
    return wrap_angle(interpolate(t_src, np.unwrap(np.asarray(angle_src, dtype=float)),
                                  t_query))


@dataclass
class Stats:
    """Summary of a non-negative error signal: mean, max, rms, last value, samples."""
    mean: float
    max: float
    rms: float
    final: float
    n: int

    @staticmethod
    def of(values):
        v = np.asarray(values, dtype=float)
        v = v[np.isfinite(v)]
        if len(v) == 0:
            return Stats(math.nan, math.nan, math.nan, math.nan, 0)
        return Stats(float(np.mean(v)), float(np.max(v)), float(np.sqrt(np.mean(v * v))),
                     float(v[-1]), int(len(v)))


@dataclass
class PoseError:
    """Odometry minus ground truth at the odometry's times ``t`` [s]: ex, ey, norm [m]."""
    t: np.ndarray
    ex: np.ndarray
    ey: np.ndarray
    norm: np.ndarray

    @property
    def stats(self):
        return Stats.of(self.norm)

    @property
    def stats_x(self):
        return Stats.of(np.abs(self.ex))

    @property
    def stats_y(self):
        return Stats.of(np.abs(self.ey))


def odometry_error(odom_t, odom_x, odom_y, gt_t, gt_x, gt_y):
    """:class:`PoseError` over the odometry samples that fall within the ground truth's
    time range (others are dropped)."""
    gx = interpolate(gt_t, gt_x, odom_t)
    gy = interpolate(gt_t, gt_y, odom_t)
    ok = np.isfinite(gx) & np.isfinite(gy)
    ex = np.asarray(odom_x, dtype=float)[ok] - gx[ok]
    ey = np.asarray(odom_y, dtype=float)[ok] - gy[ok]
    return PoseError(np.asarray(odom_t, dtype=float)[ok], ex, ey, np.hypot(ex, ey))


@dataclass
class YawComparison:
    """At the IMU's times ``t``: both yaws unwrapped on the same branch, and the error."""
    t: np.ndarray
    yaw: np.ndarray          # [rad] the measured yaw (IMU), unwrapped
    truth: np.ndarray        # [rad] ground truth at t, unwrapped
    error: np.ndarray        # [rad] yaw - truth wrapped to [-pi, pi)

    @property
    def stats(self):
        return Stats.of(np.abs(self.error))


def yaw_comparison(t, yaw, gt_t, gt_yaw):
    """:class:`YawComparison` of ``yaw`` (e.g. /imu) with ground truth."""
    t = np.asarray(t, dtype=float)
    truth = interpolate(gt_t, np.unwrap(np.asarray(gt_yaw, dtype=float)), t)
    ok = np.isfinite(truth)
    t, truth = t[ok], truth[ok]
    measured = np.unwrap(np.asarray(yaw, dtype=float)[ok])
    if len(t):
        # the same branch as the truth at the first sample: shift by a multiple of 2 pi
        measured = measured + 2.0 * np.pi * np.round((truth[0] - measured[0]) / (2.0 * np.pi))
    return YawComparison(t, measured, truth, wrap_angle(measured - truth))


def align_to_start(odom_t, x, y, yaw, gt_t, gt_x, gt_y, gt_yaw):
    """Odometry (x, y, yaw) moved into the ground truth's frame so that both agree at
    the first odometry sample inside the ground truth's time range (for a robot that did
    not start at the world origin with an odometry that starts at zero)."""
    odom_t = np.asarray(odom_t, dtype=float)
    x, y, yaw = (np.asarray(v, dtype=float) for v in (x, y, yaw))
    gx, gy = interpolate(gt_t, gt_x, odom_t), interpolate(gt_t, gt_y, odom_t)
    inside = np.nonzero(np.isfinite(gx))[0]
    if len(inside) == 0:
        return x, y, yaw
    i = inside[0]
    g_yaw = interpolate_angle(gt_t, gt_yaw, odom_t[i:i + 1])[0]
    rot = g_yaw - yaw[i]
    c, s = math.cos(rot), math.sin(rot)
    dx, dy = x - x[i], y - y[i]
    return (gx[i] + c * dx - s * dy, gy[i] + s * dx + c * dy, wrap_angle(yaw + rot))


class TrackingError(PoseError):
    """eq. (46) on the point B: components ex, ey [m] and norm, at times t [s]."""


def tracking_error(t, ex, ey):
    ex, ey = np.asarray(ex, dtype=float), np.asarray(ey, dtype=float)
    return TrackingError(np.asarray(t, dtype=float), ex, ey, np.hypot(ex, ey))


def topic_rate(times):
    """Mean rate [Hz] of a time series [s]: (n - 1) / (last - first); None if undefined."""
    times = np.asarray(times, dtype=float)
    if len(times) < 2:
        return None
    span = float(np.max(times) - np.min(times))
    return (len(times) - 1) / span if span > 0 else None


def mission_time(t_left, left, t_right, right):
    """(start, end) [s] of the commanded motion: the first and last instant either wheel
    command is non-zero; None when the wheels were never commanded to move."""
    moving = []
    for t, v in ((t_left, left), (t_right, right)):
        t, v = np.asarray(t, dtype=float), np.asarray(v, dtype=float)
        if len(t):
            moving.append(t[np.abs(v) > MOVING_COMMAND])
    moving = np.concatenate(moving) if moving else np.array([])
    if len(moving) == 0:
        return None
    return float(np.min(moving)), float(np.max(moving))


def wheel_speed_difference(t_enc, enc, t_js, js):
    """|encoder - joint_states| for one wheel at the joint_states times [rad/s] (Fig. 15's
    overlap check), encoder speeds interpolated; a :class:`Stats`."""
    at = interpolate(t_enc, enc, t_js)
    return Stats.of(np.abs(at - np.asarray(js, dtype=float)))
