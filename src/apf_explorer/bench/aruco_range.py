"""Range, false detections, latency and CPU of the ArUco marker publisher (issue 4).

1. Range (no ROS, apf_explorer.vision.range_bench): the simulator (worlds/rooms.world,
   640 x 480 camera, hfov 1.047 rad) is driven directly; the robot faces each marker
   head-on and 30 and 60 degrees off axis on both sides, from 0.5 m upward in 0.25 m
   steps (camera to marker centre), 10 frames per distance from poses jittered by a few
   mm, and the detector with the shipped config/aruco.yaml reads them as the node does.
   A distance is read if the id is found in >= 9 of 10 frames. Printed per id and angle:
   the reliable range (every distance up to it read), the farthest read distance, and
   why the sweep stopped (the room's walls limit the off-axis sweeps). Goal: >= 2.5 m
   head-on for the 0.09 m markers.
2. False detections: full turns in 5 degree steps at the planner's arrival point of each
   room, 1 m and 2 m further in, about 2 m in front of the room's marker, and at the
   base; a detection is false if its id is not in the world or its marker is not in
   line of sight (misread ids in the range sweeps count too). Goal: zero.
3. Latency and CPU (ROS): sim.launch at real time with the robot 1.5 m in front of marker
   582, plus aruco.launch, for --ros-seconds of simulated time. Latency = image stamp to
   the arrival of ~markers_list / ~markers in simulated time; CPU per frame of the
   detector (decode + detect + pose, thread time, from part 1 and from the node's own
   log line) and of the whole node process (/proc, includes message transport and
   /clock).

Prints tables and writes bench/results/aruco_range.json. Exit status 1 if a goal is
missed.

    bench/aruco_range [--frames 10] [--max-distance 6] [--no-ros | --ros-only] [--quick]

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
import argparse
import json
import math
import os
import re
import sys
import time
from dataclasses import dataclass, field
from typing import Dict, List

import numpy as np
import pybullet as pb

from apf_explorer.bench import PKG_DIR, RESULTS_DIR
from apf_explorer.sim.raycam import TEXTURE_FILTERS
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


HEAD_ON_GOAL = 2.5       # [m] issue 4: read a 0.09 m marker from at least 2.5 m head-on
FALSE_GOAL = 0           # issue 4: no false detections over full turns
ANGLES = (0.0, 30.0, -30.0, 60.0, -60.0)   # [deg] off the marker normal
ROS_VIEW_DISTANCE = 1.5  # [m] camera to marker 582 in the ROS run


def load_settings():
    """Dictionary, marker size and detector settings of config/aruco.yaml."""
    import yaml
    from apf_explorer.vision.detector import DETECTOR_DEFAULTS
    with open(os.path.join(PKG_DIR, "config", "aruco.yaml")) as f:
        cfg = yaml.safe_load(f)
    return cfg["dictionary"], cfg["marker_size"], {k: cfg[k] for k in DETECTOR_DEFAULTS if k in cfg}


class _QuietFds:
    """Send the C-level stdout/stderr (PyBullet's banner and URDF warnings) to /dev/null."""

    def __enter__(self):
        sys.stdout.flush()
        sys.stderr.flush()
        self.saved = [os.dup(1), os.dup(2)]
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.dup2(null, 2)
        os.close(null)

    def __exit__(self, *exc):
        for fd, saved in zip((1, 2), self.saved):
            os.dup2(saved, fd)
            os.close(saved)
        return False


def part_range_and_false(args, settings):
    from apf_explorer.worlds.derived import aruco_markers
    from apf_explorer.worlds.sdf_reader import load_world
    from apf_explorer.sim.config import SimConfig
    from apf_explorer.sim.robot import render_xacro
    with _QuietFds():
        from apf_explorer.sim.engine import Simulation

    dictionary, marker_size, det_settings = settings
    world = load_world(os.path.join(PKG_DIR, "worlds", "rooms.world"))
    urdf = render_xacro(os.path.join(PKG_DIR, "urdf", "robot.urdf.xacro"))
    with _QuietFds():
        sim = Simulation(SimConfig(**({} if args.texture_filter is None else
                                      {"texture_filter": args.texture_filter})), world, urdf)
    markers = aruco_markers(world)
    bench = Bench(sim, markers, MarkerDetector(dictionary, marker_size, **det_settings),
                  seed=args.seed)
    out = {"sweeps": [], "rotations": []}
    try:
        angles = (0.0,) if args.quick else ANGLES
        for marker in markers:
            for angle in angles:
                t0 = time.monotonic()
                sweep = bench.sweep(marker.id, angle, start=0.5, step=0.25,
                                    max_distance=args.max_distance, frames=args.frames,
                                    min_hits=args.min_hits)
                reliable = sweep.reliable_range(args.min_hits)
                farthest = sweep.farthest_read(args.min_hits)
                errors = [r.range_error for r in sweep.results if reliable is not None
                          and r.distance <= reliable and r.range_error is not None]
                print("  id %4d %+4.0f deg: reliable %s, farthest %s (%s; %.0f s)" % (
                    marker.id, angle, _m(reliable), _m(farthest), sweep.stop,
                    time.monotonic() - t0), flush=True)
                out["sweeps"].append({
                    "id": marker.id, "angle_deg": angle, "reliable_m": reliable,
                    "farthest_m": farthest, "stop": sweep.stop,
                    "max_range_error": max(errors) if errors else None,
                    "distances": [{"distance_m": r.distance, "hits": r.hits,
                                   "frames": r.frames, "range_error": r.range_error,
                                   "other_ids": {str(k): v for k, v in r.others.items()}}
                                  for r in sweep.results]})
        cpu_range = summary_ms(bench.cpu)
        bench.cpu = []
        points = ROTATION_POINTS[3::4] if args.quick else ROTATION_POINTS
        for room, (x, y) in points:
            frames, seen, false = bench.rotation(x, y, args.rotation_step)
            print("  %-6s (%5.2f, %5.2f): %d frames, ids seen %s, false %d" % (
                room, x, y, frames, dict(sorted(seen.items())) or "none", len(false)),
                flush=True)
            out["rotations"].append({"room": room, "x": x, "y": y, "frames": frames,
                                     "seen": {str(k): v for k, v in seen.items()},
                                     "false": [{"yaw_deg": a, "id": i, "why": w}
                                               for a, i, w in false]})
        out["detector_cpu_ms"] = {"range_frames": cpu_range,
                                  "rotation_frames": summary_ms(bench.cpu)}
    finally:
        sim.close()
    return out


def _m(value):
    return "-" if value is None else "%.2f m" % value


def _proc_cpu(pid):
    """User + system CPU seconds of process ``pid`` so far."""
    with open("/proc/%d/stat" % pid) as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def part_ros(args):
    import xmlrpc.client

    import numpy as np
    import rosgraph
    import rospy
    from std_msgs.msg import UInt32MultiArray
    from visualization_msgs.msg import MarkerArray

    from apf_explorer.testing.probe import TopicLog, WheelCommander, wait_sim, wait_until
    from apf_explorer.testing.rosenv import RosEnv

    view = dict(x="7.5", y="%.3f" % (-9.9 + ROS_VIEW_DISTANCE + 0.2), yaw=str(-math.pi / 2))
    with RosEnv() as env:
        from apf_explorer import rosguard
        rosguard.install()      # before init_node: see apf_explorer.rosguard
        rospy.init_node("aruco_range_bench", anonymous=True, disable_signals=True)
        sim = env.launch("sim.launch", log_name="sim.log", real_time_factor="1", **view)
        wheels = WheelCommander()
        wait_until(lambda: sim.poll() is not None or (rospy.get_time() > 0.2
                                                       and wheels.connected()),
                   180, "sim.launch (log %s)" % sim.log_path)
        aruco = env.launch("aruco.launch", log_name="aruco.log")
        lists = TopicLog("/aruco_marker_publisher/markers_list", UInt32MultiArray)
        markers = TopicLog("/aruco_marker_publisher/markers", MarkerArray)
        wait_until(lambda: aruco.poll() is not None or lists.count > 5, 180,
                   "markers_list (log %s)" % aruco.log_path)
        api = rosgraph.Master("/aruco_range_bench").lookupNode("/aruco_marker_publisher")
        pid = xmlrpc.client.ServerProxy(api).getPid("/aruco_range_bench")[2]
        lists.clear()
        markers.clear()
        cpu0, t0 = _proc_cpu(pid), rospy.get_time()
        wait_sim(args.ros_seconds, wall_timeout=60 + 20 * args.ros_seconds)
        cpu1, t1 = _proc_cpu(pid), rospy.get_time()
        list_items = list(zip(lists.times(), lists.messages()))
        marker_items = list(zip(markers.times(), markers.messages()))
        lists.unregister()
        markers.unregister()
        env.terminate(aruco)
        env.terminate(sim)
        log = open(aruco.log_path).read()
    latency_markers = [t - m.markers[0].header.stamp.to_sec() for t, m in marker_items]
    # markers_list carries no stamp: pair it with the ~markers message of the same frame
    # (published right after it in the same callback)
    list_times = np.array([t for t, _ in list_items])
    latency_list = []
    for t, m in marker_items:
        if list_times.size:
            k = int(np.argmin(np.abs(list_times - t)))
            if abs(list_times[k] - t) < 0.005:
                latency_list.append(list_times[k] - m.markers[0].header.stamp.to_sec())
    frames = len(list_items)
    read = sum(582 in m.data for _, m in list_items)
    total = re.findall(r"total: (\d+) frames .*latency mean ([\d.]+) ms, max ([\d.]+) ms "
                       r"\(simulated; of which before the callback mean ([\d.]+) ms, max "
                       r"([\d.]+) ms\); cpu mean ([\d.]+) ms, max ([\d.]+) ms", log)
    node_line = None
    if total:
        n, lat_mean, lat_max, arr_mean, arr_max, cpu_mean, cpu_max = total[-1]
        node_line = {"frames": int(n), "latency_mean_ms": float(lat_mean),
                     "latency_max_ms": float(lat_max), "arrival_mean_ms": float(arr_mean),
                     "arrival_max_ms": float(arr_max), "callback_cpu_mean_ms": float(cpu_mean),
                     "callback_cpu_max_ms": float(cpu_max)}
    return {"simulated_s": t1 - t0, "frames": frames, "frames_reading_582": read,
            "frame_rate_hz": frames / (t1 - t0) if t1 > t0 else None,
            "latency_markers_list_ms": summary_ms(latency_list),
            "latency_markers_ms": summary_ms(latency_markers),
            "process_cpu_ms_per_frame": 1e3 * (cpu1 - cpu0) / frames if frames else None,
            "node_log": node_line}


def print_tables(res, args):
    print("\nRange of 0.09 m markers (640 x 480, hfov 1.047 rad; read = id in >= %d/%d "
          "frames; distance camera to marker centre)" % (args.min_hits, args.frames))
    print("| id | angle | reliable range | farthest read | range error (worst mean, up to "
          "reliable) | sweep ended |")
    print("|---|---|---|---|---|---|")
    for s in res["range"]["sweeps"]:
        err = s["max_range_error"]
        print("| %d | %+.0f deg | %s | %s | %s | %s |" % (
            s["id"], s["angle_deg"], _m(s["reliable_m"]), _m(s["farthest_m"]),
            "-" if err is None else "%.1f %%" % (100 * err), s["stop"]))
    rot = res["range"]["rotations"]
    print("\nFalse detections over full turns (%.0f deg steps)" % args.rotation_step)
    print("| room | point | frames | ids seen | false |")
    print("|---|---|---|---|---|")
    for r in rot:
        seen = ", ".join("%s x%d" % kv for kv in sorted(r["seen"].items())) or "none"
        print("| %s | (%.2f, %.2f) | %d | %s | %d |" % (r["room"], r["x"], r["y"], r["frames"],
                                                      seen, len(r["false"])))
    cpu = res["range"]["detector_cpu_ms"]
    print("\nDetector CPU per frame (decode + detect + pose, thread time):")
    for key, label in (("range_frames", "marker in view"), ("rotation_frames", "turning")):
        c = cpu[key]
        if c:
            print("  %-15s mean %.1f ms, median %.1f ms, p95 %.1f ms, max %.1f ms (%d frames)"
                  % (label, c["mean"], c["median"], c["p95"], c["max"], c["n"]))
    if res.get("ros"):
        print_ros(res["ros"])


def print_ros(ros):
    if ros:
        print("\nNode on the simulator (real time, marker 582 at %.1f m, %.1f s simulated, "
              "%d frames at %.1f Hz, 582 read in %d):" % (
                  ROS_VIEW_DISTANCE, ros["simulated_s"], ros["frames"],
                  ros["frame_rate_hz"] or 0, ros["frames_reading_582"]))
        for key, label in (("latency_markers_list_ms", "stamp -> markers_list"),
                           ("latency_markers_ms", "stamp -> markers")):
            c = ros[key]
            if c:
                print("  latency %-22s mean %.1f ms, median %.1f ms, p95 %.1f ms, max %.1f ms "
                      "(simulated)" % (label, c["mean"], c["median"], c["p95"], c["max"]))
        if ros["process_cpu_ms_per_frame"] is not None:
            print("  node process CPU %.1f ms per frame (all threads: transport, /clock, "
                  "detection)" % ros["process_cpu_ms_per_frame"])
        if ros["node_log"]:
            n = ros["node_log"]
            print("  node's own log: latency mean %.1f ms, max %.1f ms, of which before its "
                  "callback (camera -> node transport) mean %.1f ms, max %.1f ms; callback CPU "
                  "mean %.1f ms, max %.1f ms (%d frames)" % (
                      n["latency_mean_ms"], n["latency_max_ms"], n["arrival_mean_ms"],
                      n["arrival_max_ms"], n["callback_cpu_mean_ms"], n["callback_cpu_max_ms"],
                      n["frames"]))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frames", type=int, default=10, help="frames per distance")
    parser.add_argument("--min-hits", type=int, default=9, help="frames that must read the id")
    parser.add_argument("--max-distance", type=float, default=6.0, help="[m] sweep limit")
    parser.add_argument("--rotation-step", type=float, default=5.0, help="[deg] turn step")
    parser.add_argument("--ros-seconds", type=float, default=10.0,
                        help="[s] simulated time of the ROS latency run")
    parser.add_argument("--no-ros", action="store_true", help="skip the ROS latency run")
    parser.add_argument("--ros-only", action="store_true",
                        help="only the ROS latency run (no range, no goals; nothing written)")
    parser.add_argument("--quick", action="store_true",
                        help="head-on sweeps and one turning point per room only")
    parser.add_argument("--seed", type=int, default=0, help="pose jitter seed")
    parser.add_argument("--texture-filter", default=None, choices=TEXTURE_FILTERS,
                        help="the camera's texture sampling (default: the simulator's, "
                        "config/sim.yaml texture_filter)")
    parser.add_argument("--out", default=os.path.join(RESULTS_DIR, "aruco_range.json"))
    args = parser.parse_args()
    if not 1 <= args.min_hits <= args.frames:
        parser.error("--min-hits must be within 1..--frames")

    settings = load_settings()
    if args.ros_only:
        res = {"ros": part_ros(args)}
        print_ros(res["ros"])
        return 0
    started = time.monotonic()
    print("ArUco range benchmark: %s, marker %.3f m, detector %s" % (
        settings[0], settings[1], json.dumps(settings[2], sort_keys=True)), flush=True)
    res = {"dictionary": settings[0], "marker_size_m": settings[1],
           "detector": settings[2], "frames_per_distance": args.frames,
           "min_hits": args.min_hits, "jitter": "robot moved by up to 5 mm and 0.3 deg per frame",
           "range": part_range_and_false(args, settings)}
    if not args.no_ros:
        print("ROS run (sim.launch + aruco.launch, real time)...", flush=True)
        res["ros"] = part_ros(args)
    res["wall_s"] = time.monotonic() - started
    print_tables(res, args)

    head_on = [s for s in res["range"]["sweeps"] if s["angle_deg"] == 0.0]
    false = sum(len(r["false"]) for r in res["range"]["rotations"])
    false += sum(sum(d["other_ids"].values()) for s in res["range"]["sweeps"]
                 for d in s["distances"])
    res["goals"] = {
        "head_on_reliable_m": {str(s["id"]): s["reliable_m"] for s in head_on},
        "head_on_goal_m": HEAD_ON_GOAL, "false_detections": false,
        "met": all((s["reliable_m"] or 0) >= HEAD_ON_GOAL for s in head_on)
        and false <= FALSE_GOAL}
    print("\nGoals: head-on reliable range >= %.1f m for every id: %s; false detections %d "
          "(goal %d) -> %s" % (HEAD_ON_GOAL, ", ".join("%s %s" % (k, _m(v)) for k, v in
                                                       res["goals"]["head_on_reliable_m"].items()),
                               false, FALSE_GOAL, "met" if res["goals"]["met"] else "MISSED"))
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(res, f, indent=1)
    print("wrote %s (%.0f s)" % (args.out, res["wall_s"]))
    return 0 if res["goals"]["met"] else 1
