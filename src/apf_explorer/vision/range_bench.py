"""Range and false-detection benchmark of the ArUco detector on the simulator's camera.

The logic of ``bench/aruco_range``. Drives :class:`apf_explorer.sim.engine.Simulation`
directly (no ROS): the robot is placed with ``sim.robot.reset`` so that its camera looks
straight at a marker's centre from ``distance`` metres (horizontally, camera to marker
centre) along a line ``angle`` away from the marker's normal (positive: towards the
marker's right as seen from the front), the simulation is stepped a few times so the
robot rests on its wheels, and a frame is rendered and given to
:class:`apf_explorer.vision.detector.MarkerDetector` exactly as the node does
(``decode_image`` of the rgb8 bytes, then ``detect`` with the camera's intrinsics).

The renderer is deterministic, so every one of the ``frames`` frames at a distance is
taken from a slightly different pose (the robot moved by up to ``jitter_xy`` in x and y
and turned by up to ``jitter_yaw``, seeded), which changes how the marker's cells fall on
the pixel grid, as a real approach would.

A distance is *read* if the marker's id is found in at least ``min_hits`` of the frames
(the issue's 9 of 10). The *reliable range* is the largest distance up to which every
distance from the first one is read; *farthest read* the largest read distance. A sweep
ends at ``max_distance``, where the robot would touch an obstacle or the line of sight is
blocked (``stop`` says which), or after ``give_up`` unread distances in a row.

False detections: the robot turns a full circle in ``rotation_step`` steps at a few
points of each room; a detection is false if its id is not in the world or its marker is
not in line of sight from the camera.
"""
import math
import time
from dataclasses import dataclass, field
from typing import Dict, List

import numpy as np
import pybullet as pb

from apf_explorer.vision.detector import Intrinsics, MarkerDetector, decode_image

CAMERA_AHEAD = 0.2       # [m] camera link ahead of robot_footprint (URDF)
CLEARANCE = 0.02         # [m] the robot body must stay this far from every obstacle
SETTLE_STEPS = 5         # physics steps after a pose reset before rendering

# Rotation points: the planner's room arrival points (original-world.md), the points the
# room exploration manoeuvre goes to next (1 m and 2 m further in -y, report section
# 6.1.5), a point about 2 m in front of the room's marker (where it is within range and
# must be read as itself), and the base.
ROTATION_POINTS = (
    ("room 1", (7.80, -2.50)), ("room 1", (7.80, -3.50)), ("room 1", (7.80, -4.50)),
    ("room 1", (7.50, -7.50)),
    ("room 2", (-7.50, -1.50)), ("room 2", (-7.50, -2.50)), ("room 2", (-7.50, -3.50)),
    ("room 2", (-7.50, -7.50)),
    ("room 3", (7.50, 8.00)), ("room 3", (7.50, 7.00)), ("room 3", (7.50, 6.00)),
    ("room 3", (7.00, 3.00)),
    ("base", (0.0, 0.0)),
)


@dataclass
class DistanceResult:
    distance: float          # [m]
    hits: int                # frames in which the marker's id was found
    frames: int
    others: Dict[int, int] = field(default_factory=dict)  # other ids found: id -> frames
    range_errors: List[float] = field(default_factory=list)  # |tvec| / true range - 1

    @property
    def range_error(self):
        """Mean absolute relative error of the estimated camera-to-marker range."""
        return float(np.mean(np.abs(self.range_errors))) if self.range_errors else None


@dataclass
class Sweep:
    marker_id: int
    angle_deg: float
    results: List[DistanceResult]
    stop: str                # why the sweep ended

    def reliable_range(self, min_hits):
        best = None
        for r in self.results:
            if r.hits < min_hits:
                break
            best = r.distance
        return best

    def farthest_read(self, min_hits):
        read = [r.distance for r in self.results if r.hits >= min_hits]
        return max(read) if read else None


class Bench:
    """One Simulation of ``world`` plus a detector, and the measurements on them."""

    def __init__(self, sim, markers, detector, seed=0, jitter_xy=0.005,
                 jitter_yaw=math.radians(0.3)):
        self.sim = sim
        self.markers = {m.id: m for m in markers}
        self.detector = detector
        cam = sim.camera
        self.intrinsics = Intrinsics.from_camera_info(cam.K, [0.0] * 5, cam.P, cam.width,
                                                      cam.height)
        self.rng = np.random.default_rng(seed)
        self.jitter_xy = jitter_xy
        self.jitter_yaw = jitter_yaw
        self.cpu = []            # [s] thread CPU of decode + detect + pose, per frame
        self.obstacles = [b for b in sim.built.body_ids if b != sim.built.ground_id]

    # -- placing the robot ----------------------------------------------------------------
    def place(self, x, y, yaw):
        """Robot footprint at (x, y) with heading yaw, at rest; False if it touches anything."""
        self.sim.robot.reset((x, y, 0.001), yaw)
        for _ in range(SETTLE_STEPS):
            self.sim.step()
        for body in self.obstacles:
            if pb.getClosestPoints(self.sim.robot.body, body, CLEARANCE,
                                   physicsClientId=self.sim.client):
                return False
        return True

    def camera_position(self):
        return np.asarray(self.sim.robot.link_state("camera")[0], dtype=float)

    def in_sight(self, marker, eye=None):
        """Whether the segment camera -> marker centre reaches the marker's plate."""
        eye = self.camera_position() if eye is None else eye
        target = np.asarray(marker.position) + 0.003 * np.asarray(marker.normal)
        facing = float(np.dot(np.asarray(marker.normal), eye - target)) > 0
        start = eye + 0.01 * (target - eye) / np.linalg.norm(target - eye)  # off the lens
        hit = pb.rayTest(start.tolist(), target.tolist(), physicsClientId=self.sim.client)[0]
        plate = self.sim.built.marker_bodies.get(marker.id)
        return facing and (hit[0] == -1 or hit[0] == plate)

    def view_pose(self, marker, distance, angle):
        """(x, y, yaw) of robot_footprint for the camera to face ``marker`` from
        ``distance`` [m] at ``angle`` [rad] off its normal."""
        return view_pose(marker.position, marker.normal, distance, angle)

    # -- frames ---------------------------------------------------------------------------
    def frame(self):
        """Render the current view and detect; returns the detections (sorted by id)."""
        rgb, _ = self.sim.render()
        data = rgb.tobytes()
        start = time.thread_time()
        gray, _ = decode_image("rgb8", rgb.shape[1], rgb.shape[0], 3 * rgb.shape[1], data)
        found = self.detector.detect(gray, self.intrinsics)
        self.cpu.append(time.thread_time() - start)
        return found

    # -- range ----------------------------------------------------------------------------
    def sweep(self, marker_id, angle_deg, start=0.5, step=0.25, max_distance=6.0, frames=10,
              min_hits=9, give_up=2):
        marker = self.markers[marker_id]
        angle = math.radians(angle_deg)
        results, misses, stop = [], 0, "max distance %.2f m" % max_distance
        n_steps = int(round((max_distance - start) / step))
        for k in range(n_steps + 1):
            distance = round(start + k * step, 6)
            x, y, yaw = self.view_pose(marker, distance, angle)
            if not self.place(x, y, yaw):
                stop = "robot would touch an obstacle beyond %.2f m" % (distance - step)
                break
            if not self.in_sight(marker):
                stop = "line of sight blocked beyond %.2f m" % (distance - step)
                break
            result = DistanceResult(distance, 0, frames)
            for _ in range(frames):
                jx, jy = self.rng.uniform(-self.jitter_xy, self.jitter_xy, 2)
                jyaw = self.rng.uniform(-self.jitter_yaw, self.jitter_yaw)
                self.place(x + jx, y + jy, yaw + jyaw)
                true_range = float(np.linalg.norm(np.asarray(marker.position)
                                                  - self.camera_position()))
                found = self.frame()
                for det in found:
                    if det.id == marker_id:
                        if det.tvec is not None:
                            result.range_errors.append(
                                float(np.linalg.norm(det.tvec)) / true_range - 1.0)
                    else:
                        result.others[det.id] = result.others.get(det.id, 0) + 1
                if any(det.id == marker_id for det in found):
                    result.hits += 1
            results.append(result)
            misses = 0 if result.hits >= min_hits else misses + 1
            if give_up and misses >= give_up:
                stop = "%d unread distances in a row" % give_up
                break
        return Sweep(marker_id, angle_deg, results, stop)

    # -- false detections -----------------------------------------------------------------
    def rotation(self, x, y, step_deg=5.0):
        """Full turn on the spot at (x, y): (frames, ids seen with counts, false detections
        as a list of (yaw_deg, id, why))."""
        seen, false = {}, []
        n = int(round(360.0 / step_deg))
        for k in range(n):
            yaw_deg = k * step_deg
            yaw = math.radians(yaw_deg)
            if not self.place(x, y, yaw):
                raise ValueError("rotation point (%.2f, %.2f) is too close to an obstacle"
                                 % (x, y))
            ids = [det.id for det in self.frame()]
            eye = self.camera_position()
            for i in ids:
                seen[i] = seen.get(i, 0) + 1
                if i not in self.markers:
                    false.append((yaw_deg, i, "id not in the world"))
                elif not self.in_sight(self.markers[i], eye):
                    false.append((yaw_deg, i, "marker not in line of sight"))
        return n, seen, false


def view_pose(position, normal, distance, angle, camera_ahead=CAMERA_AHEAD):
    """(x, y, yaw) of robot_footprint such that the camera, ``camera_ahead`` [m] in front
    of it, is ``distance`` [m] from the marker centre ``position`` horizontally, on the
    line ``angle`` [rad] off the marker's ``normal`` (positive: towards the marker's
    right seen from the front), and looks at the centre."""
    n = np.asarray(normal[:2], dtype=float)
    n /= np.linalg.norm(n)
    right = np.array([-n[1], n[0]])          # up x normal, in the ground plane
    centre = np.asarray(position[:2], dtype=float)
    cam = centre + distance * (math.cos(angle) * n + math.sin(angle) * right)
    heading = centre - cam
    yaw = math.atan2(heading[1], heading[0])
    base = cam - camera_ahead * np.array([math.cos(yaw), math.sin(yaw)])
    return float(base[0]), float(base[1]), yaw


def summary_ms(values):
    """mean, median, 95th percentile and max of ``values`` [s], in ms."""
    if not values:
        return None
    v = np.asarray(values) * 1e3
    return {"mean": float(v.mean()), "median": float(np.median(v)),
            "p95": float(np.percentile(v, 95)), "max": float(v.max()), "n": int(v.size)}
