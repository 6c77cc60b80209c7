"""A ROS-free stand-in for the simulator, for testing the navigation cores together.

A unicycle with first-order wheel dynamics, a planar lidar cast against the 2D
footprints of an SDF world (walls, cylinders), and a marker-visibility model: a marker
is "read" when it is within ``read_range`` of the camera, inside the camera's
horizontal field of view, facing the camera within ``facing_limit``, and not hidden by
an obstacle. Test double only: the simulator (PyBullet) and the ArUco node are the
real thing; this is what lets the mission logic be checked in seconds.
"""
import math

import numpy as np

from apf_explorer.kinematics import wheels_to_unicycle
from apf_explorer.worlds.derived import aruco_markers, footprints_2d
from apf_explorer.worlds.sdf_reader import load_world

WHEEL_RADIUS, WHEEL_SEPARATION = 0.1, 0.4
# Robot outline in its own frame: chassis 0.4 long, wheels' outer faces at +-0.225.
HALF_LENGTH, HALF_WIDTH = 0.2, 0.225
LASER_POSE = (0.15, 0.0, 0.0)
CAMERA_X = 0.2
HFOV = 1.047


class Geometry:
    """Segments and circles of a world's footprints (or given directly)."""

    def __init__(self, segments=(), circles=()):
        segs = np.asarray(segments, dtype=float).reshape(-1, 4)
        self.p = segs[:, :2]
        self.e = segs[:, 2:] - segs[:, :2]
        circ = np.asarray(circles, dtype=float).reshape(-1, 3)
        self.c = circ[:, :2]
        self.r = circ[:, 2]
        self.polygons = []

    @classmethod
    def from_world(cls, path):
        world = load_world(path)
        segs, circles, polys = [], [], []
        for fp in footprints_2d(world):
            if fp.kind == 'circle':
                circles.append((fp.centre[0], fp.centre[1], fp.radius))
            else:
                pts = np.asarray(fp.points, dtype=float)
                polys.append(pts)
                for a, b in zip(pts, np.roll(pts, -1, axis=0)):
                    segs.append((a[0], a[1], b[0], b[1]))
        g = cls(segs, circles)
        g.polygons = polys
        g.markers = aruco_markers(world)
        return g

    def cast(self, origin, angles, max_range):
        """Ranges [m] of rays from ``origin`` at world ``angles``; inf = no hit."""
        d = np.column_stack((np.cos(angles), np.sin(angles)))       # (R, 2)
        best = np.full(len(angles), np.inf)
        if len(self.p):
            # origin + t d = p + s e  ->  solve for t, s
            w = self.p - origin                                       # (S, 2)
            den = d[:, None, 0] * self.e[None, :, 1] - d[:, None, 1] * self.e[None, :, 0]
            with np.errstate(divide='ignore', invalid='ignore'):
                t = (w[None, :, 0] * self.e[None, :, 1] - w[None, :, 1] * self.e[None, :, 0]) / den
                s = (w[None, :, 0] * d[:, None, 1] - w[None, :, 1] * d[:, None, 0]) / den
            ok = (np.abs(den) > 1e-12) & (t > 0) & (s >= 0) & (s <= 1)
            t = np.where(ok, t, np.inf)
            best = np.minimum(best, t.min(axis=1))
        if len(self.c):
            oc = origin - self.c                                       # (C, 2)
            b = d @ oc.T                                               # (R, C)
            cc = np.sum(oc * oc, axis=1) - self.r ** 2
            disc = b * b - cc[None, :]
            with np.errstate(invalid='ignore'):
                t = -b - np.sqrt(disc)
            t = np.where((disc >= 0) & (t > 0), t, np.inf)
            best = np.minimum(best, t.min(axis=1))
        best[best > max_range] = np.inf
        return best

    def blocked(self, a, b, margin=0.02):
        """True if the segment a-b (shortened by ``margin`` at b) crosses an obstacle."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        length = math.hypot(*(b - a))
        if length <= margin:
            return False
        ang = math.atan2(b[1] - a[1], b[0] - a[0])
        r = self.cast(a, np.array([ang]), length - margin)[0]
        return bool(np.isfinite(r))

    def clearance(self, pose):
        """Smallest distance [m] from the robot's outline to an obstacle (< 0: overlap)."""
        x, y, yaw = pose
        c, s = math.cos(yaw), math.sin(yaw)
        u = np.linspace(-1, 1, 9)
        local = np.concatenate([
            np.column_stack((HALF_LENGTH * np.ones(9), HALF_WIDTH * u)),
            np.column_stack((-HALF_LENGTH * np.ones(9), HALF_WIDTH * u)),
            np.column_stack((HALF_LENGTH * u, HALF_WIDTH * np.ones(9))),
            np.column_stack((HALF_LENGTH * u, -HALF_WIDTH * np.ones(9)))])
        pts = np.column_stack((x + c * local[:, 0] - s * local[:, 1],
                               y + s * local[:, 0] + c * local[:, 1]))
        best = np.inf
        if len(self.p):
            w = pts[:, None, :] - self.p[None, :, :]
            ee = np.sum(self.e * self.e, axis=1)
            t = np.clip(np.sum(w * self.e[None], axis=2) / ee[None], 0, 1)
            proj = self.p[None] + t[..., None] * self.e[None]
            best = min(best, float(np.min(np.hypot(*(pts[:, None, :] - proj).transpose(2, 0, 1)))))
        if len(self.c):
            dc = np.hypot(*(pts[:, None, :] - self.c[None]).transpose(2, 0, 1)) - self.r[None]
            best = min(best, float(dc.min()))
        for poly in self.polygons:   # a point inside a polygon is an overlap
            if _inside_any(pts, poly):
                return -1.0
        if len(self.c) and np.any(np.hypot(x - self.c[:, 0], y - self.c[:, 1]) < self.r):
            return -1.0
        return best


def _inside_any(pts, poly):
    inside = np.ones(len(pts), dtype=bool)
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        cross = (b[0] - a[0]) * (pts[:, 1] - a[1]) - (b[1] - a[1]) * (pts[:, 0] - a[0])
        inside &= cross >= 0
    return bool(inside.any())


def visible_markers(geometry, pose, read_range=2.5, hfov=HFOV, facing_limit=math.radians(60)):
    """Ids of the markers the camera at ``pose`` (robot x, y, yaw) can read."""
    x, y, yaw = pose
    cam = np.array([x + CAMERA_X * math.cos(yaw), y + CAMERA_X * math.sin(yaw)])
    out = []
    for m in geometry.markers:
        p = np.array(m.position[:2])
        v = p - cam
        dist = math.hypot(*v)
        if dist > read_range or dist < 1e-6:
            continue
        bearing = math.atan2(v[1], v[0]) - yaw
        if abs((bearing + math.pi) % (2 * math.pi) - math.pi) > hfov / 2.0:
            continue
        n = np.array(m.normal[:2])
        if np.dot(n, -v / dist) < math.cos(facing_limit):
            continue
        if geometry.blocked(cam, p + 0.01 * n):
            continue
        out.append(m.id)
    return out


class Robot:
    """Unicycle with first-order wheel-speed lag ``tau`` [s] and a wheel speed limit."""

    def __init__(self, pose=(0.0, 0.0, 0.0), tau=0.08, max_wheel=20.0):
        self.x, self.y, self.yaw = pose
        self.wl = self.wr = 0.0
        self.tau = tau
        self.max_wheel = max_wheel

    @property
    def pose(self):
        return (self.x, self.y, self.yaw)

    def velocity(self):
        v, w = wheels_to_unicycle(self.wl, self.wr, WHEEL_RADIUS, WHEEL_SEPARATION)
        return v, w

    def world_velocity(self):
        v, _ = self.velocity()
        return (v * math.cos(self.yaw), v * math.sin(self.yaw))

    def step(self, cmd_l, cmd_r, dt):
        cmd_l = max(-self.max_wheel, min(self.max_wheel, cmd_l))
        cmd_r = max(-self.max_wheel, min(self.max_wheel, cmd_r))
        a = 1.0 - math.exp(-dt / self.tau) if self.tau > 0 else 1.0
        self.wl += a * (cmd_l - self.wl)
        self.wr += a * (cmd_r - self.wr)
        v, w = self.velocity()
        mid = self.yaw + 0.5 * w * dt
        self.x += v * dt * math.cos(mid)
        self.y += v * dt * math.sin(mid)
        self.yaw = (self.yaw + w * dt + math.pi) % (2 * math.pi) - math.pi


def lidar_ranges(geometry, pose, samples=720, angle_min=-1.57, angle_max=1.57,
                 max_range=30.0):
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    origin = np.array([x + c * LASER_POSE[0], y + s * LASER_POSE[0]])
    inc = (angle_max - angle_min) / (samples - 1)
    angles = yaw + angle_min + np.arange(samples) * inc
    return geometry.cast(origin, angles, max_range), angle_min, inc


def run_mission(mission, controller, geometry, robot=None, t_max=600.0, dt=0.01,
                scan_period=0.025, camera_period=0.1, read_range=2.5, on_step=None):
    """Run ``mission`` with ``controller`` on the kinematic robot until done or t_max.

    Returns a dict: t, min_clearance, poses (every 0.1 s), done.
    """
    from apf_explorer.navigation.mission import Observation, Scan
    robot = robot or Robot()
    t, next_scan, next_cam = 0.0, 0.0, 0.0
    scan, seen = None, ()
    min_clear = float('inf')
    poses = []
    wl = wr = 0.0
    sub = 5                                      # physics substeps per control cycle
    while t < t_max and not mission.done:
        if t >= next_scan:
            ranges, amin, inc = lidar_ranges(geometry, robot.pose)
            scan = Scan(ranges, amin, inc, robot.pose, LASER_POSE, 0.1, 30.0, stamp=t)
            next_scan += scan_period
        if t >= next_cam:
            seen = tuple(visible_markers(geometry, robot.pose, read_range))
            next_cam += camera_period
        else:
            seen = ()
        obs = Observation(t, robot.pose, robot.world_velocity(), scan, seen, dt)
        cmd = mission.step(obs)
        if cmd.mode == 'track':
            out = controller.track(robot.x, robot.y, robot.yaw, cmd.sp_q, cmd.sp_v, dt)
        elif cmd.mode == 'rotate':
            out = controller.rotate(cmd.w, dt)
        else:
            out = controller.stop()
        wl, wr = out.w_left, out.w_right
        for _ in range(sub):
            robot.step(wl, wr, dt / sub)
        t += dt
        if int(round(t / dt)) % 10 == 0:
            poses.append(robot.pose)
            min_clear = min(min_clear, geometry.clearance(robot.pose))
        if on_step is not None:
            on_step(t, robot, mission, cmd)
    return {'t': t, 'min_clearance': min_clear, 'poses': poses, 'done': mission.done,
            'robot': robot}
