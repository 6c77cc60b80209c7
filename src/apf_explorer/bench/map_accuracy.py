"""Map accuracy of the slam_gmapping node against the world's true geometry (issue 6).

For each odometry mode (imu, passive) the simulator (worlds/rooms.world, as fast as the
machine can, in lockstep with /odom as in the mission), the odometry node and the
mapping node (launch/mapping.launch, the shipped config/mapping.yaml) run while the
robot drives a fixed route through the base area and the three rooms, steered on
ground truth so both modes drive the same path.
The benchmark records /scan, /odom and /ground_truth/odom meanwhile.

Figures, per mode:

- the live node's map (from its ``dynamic_map`` service; also saved with map_saver as
  results/map_<mode>.pgm/.yaml/.png);
- the same scans and odometry replayed offline through the node's core
  (apf_explorer.mapping.matcher.Mapper, same parameters) with scan matching on and
  off: identical input, so the gain of matching is visible; the replay also measures
  the mean CPU time per processed scan.

Each map is scored against the world's true surfaces (apf_explorer.analysis.map_scores,
as bench/mission and the bag report score maps): occupied-cell precision (within one
cell of a true surface), wall recall (the true surface the lidar saw from the recorded
ground-truth path, mapped within one cell), false-occupied rate in true free space, the
walls' displacement (95th percentile and maximum, m); plus the pose error of the mapper
against ground truth at processed scans. Goals (issue 15, imu odometry): precision >=
95 %, recall >= 90 %, and map_scores.GOALS' false-occupied and displacement limits; the
passive rows are reported. (Issue 6's "agreement" is gone: an all-free map scored 97 %.)

Prints a table and writes bench/results/map_accuracy.json (and .md). Exit status 1 if a
goal is missed by the live node with scan matching, 0 otherwise.
"""
import argparse
import json
import math
import os
import sys
import time

import numpy as np

from apf_explorer.bench import PKG_DIR, RESULTS_DIR
from apf_explorer.geometry import quaternion_yaw, wrap_angle
from apf_explorer.robotgeometry import NOMINAL


MODES = ("imu", "passive")
GOAL_MODES = ("imu",)                    # issue 15: the map goals hold with imu odometry

# The route [m] in the world frame (= map frame: the robot starts at the origin, yaw 0):
# base -> room 1 (door x = 5, y -4.0..-1.2) -> room 2 (door x = -5, y -2.6..0.5) ->
# room 3 (door x = 5, y 6.3..9.9) -> base, at least ~0.9 m from the cylinders' centres.
ROUTE_ROOMS = [
    (2.0, -1.5), (4.2, -2.6), (6.5, -2.6), (7.8, -2.5), (7.5, -6.0), (7.5, -8.5),
    (6.3, -7.0), (6.5, -2.6), (4.0, -2.6), (1.5, -1.6), (-2.0, -1.2), (-4.0, -1.0),
    (-6.5, -1.0), (-7.5, -1.5), (-7.5, -6.0), (-7.5, -8.5), (-6.2, -6.5), (-6.5, -1.0),
    (-3.5, -0.5), (-1.5, 1.5), (-1.0, 5.0), (3.5, 7.8), (6.5, 8.0), (7.5, 8.0),
    (7.5, 3.0), (6.3, 1.5), (6.5, 8.0), (3.5, 7.8), (2.5, 4.5), (1.5, 1.0), (0.0, 0.0)]
# A short loop around the base, between the three cylinders.
ROUTE_BASE = [(1.6, -1.3), (1.6, 1.4), (-1.6, 1.4), (-1.6, -1.3), (0.0, -1.3), (0.0, 0.0)]
ROUTES = {"rooms": ROUTE_ROOMS, "base": ROUTE_BASE}


class Recorder:
    """Keeps /scan ranges and stamps, /odom and /ground_truth/odom poses (numpy-ready)."""

    def __init__(self):
        import threading
        import rospy
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import LaserScan
        self._lock = threading.Lock()
        self.clear()
        self.subs = [rospy.Subscriber("/scan", LaserScan, self._scan, queue_size=100),
                     rospy.Subscriber("/odom", Odometry, self._odom, "odom", queue_size=500),
                     rospy.Subscriber("/ground_truth/odom", Odometry, self._odom, "truth",
                                      queue_size=500)]

    def clear(self):
        with self._lock:
            self.scans, self.scan_t, self.meta = [], [], None
            self.poses = {"odom": [], "truth": []}

    def _scan(self, msg):
        with self._lock:
            self.scans.append(np.asarray(msg.ranges, np.float32))
            self.scan_t.append(msg.header.stamp.to_sec())
            if self.meta is None:
                self.meta = dict(frame=msg.header.frame_id, angle_min=msg.angle_min,
                                 angle_increment=msg.angle_increment, range_min=msg.range_min,
                                 range_max=msg.range_max, count=len(msg.ranges))

    def _odom(self, msg, which):
        p = msg.pose.pose
        with self._lock:
            self.poses[which].append((msg.header.stamp.to_sec(), p.position.x, p.position.y,
                                      quaternion_yaw((p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w))))

    def latest(self, which):
        with self._lock:
            return self.poses[which][-1] if self.poses[which] else None

    def arrays(self):
        with self._lock:
            out = {"scan_t": np.array(self.scan_t), "scans": np.array(self.scans),
                   "meta": dict(self.meta or {})}
            for k, v in self.poses.items():
                out[k] = np.array(v).reshape(-1, 4)
        return out

    def unregister(self):
        for s in self.subs:
            s.unregister()


def interpolate_poses(table, times):
    """Poses (N x 3) at ``times`` from rows (t, x, y, yaw), yaw unwrapped for the blend."""
    t = table[:, 0]
    order = np.argsort(t)
    t, xy, yaw = t[order], table[order, 1:3], np.unwrap(table[order, 3])
    return np.column_stack((np.interp(times, t, xy[:, 0]), np.interp(times, t, xy[:, 1]),
                            np.interp(times, t, yaw)))


def drive(route, recorder, speed=0.5, wall_timeout=1200.0):
    """Follow ``route`` waypoints steering on ground truth at 100 Hz (simulated time)."""
    import rospy
    from apf_explorer.kinematics import unicycle_to_wheels
    from apf_explorer.testing.probe import WheelCommander, wait_until
    wheels = WheelCommander()
    wait_until(wheels.connected, 30, "the wheel command topics")
    wait_until(lambda: recorder.latest("truth") is not None, 30, "/ground_truth/odom")
    deadline = time.monotonic() + wall_timeout
    next_t = rospy.get_time()
    k = 0
    while k < len(route):
        now = rospy.get_time()
        if time.monotonic() > deadline:
            raise RuntimeError("the route took longer than %.0f s wall" % wall_timeout)
        if now < next_t:
            time.sleep(0.0005)
            continue
        next_t = now + 0.01
        _, x, y, yaw = recorder.latest("truth")
        gx, gy = route[k]
        dist = math.hypot(gx - x, gy - y)
        if dist < 0.12:
            k += 1
            continue
        err = wrap_angle(math.atan2(gy - y, gx - x) - yaw)
        if abs(err) > 0.35:                          # turn on the spot, as the mission does
            v, w = 0.0, math.copysign(min(0.5, max(0.15, 1.5 * abs(err))), err)
        else:
            v, w = min(speed, 0.3 + dist), max(-1.0, min(1.0, 2.0 * err))
        wheels.send(*unicycle_to_wheels(v, w, NOMINAL.radius, NOMINAL.separation))
    wheels.hold(0.0, 0.0, 1.0)


def pose_errors(poses, truth):
    """Mean/max position error [m] and mean/max |yaw error| [rad] (N x 3 each)."""
    if not len(poses):
        return {}
    dp = np.hypot(poses[:, 0] - truth[:, 0], poses[:, 1] - truth[:, 1])
    dth = np.abs(wrap_angle(poses[:, 2] - truth[:, 2]))
    return {"position_error_mean_m": float(dp.mean()), "position_error_max_m": float(dp.max()),
            "yaw_error_mean_rad": float(dth.mean()), "yaw_error_max_rad": float(dth.max())}


def config_getter(overrides=None):
    """get_param for apf_explorer.mapping.node.read_params from config/mapping.yaml."""
    import yaml
    with open(os.path.join(PKG_DIR, "config", "mapping.yaml")) as fh:
        cfg = yaml.safe_load(fh)
    cfg.update(overrides or {})
    return lambda name, default: cfg.get(name.lstrip("~"), default)


def replay(data, laser_tf, scan_matching, overrides=None):
    """Run the node's core offline over recorded data with config/mapping.yaml (plus
    ``overrides``); returns (grid, mapper, processed stamps, poses, CPU times)."""
    from apf_explorer.mapping.node import build_mapper, laser_geometry, read_params
    cfg = read_params(config_getter(dict(overrides or {}, scan_matching=scan_matching)))
    meta = data["meta"]
    mapper = build_mapper(cfg, meta["range_max"])
    grid = mapper.grid
    origin, dirs = laser_geometry(laser_tf, meta["angle_min"], meta["angle_increment"],
                                  meta["count"])
    t = data["scan_t"]
    ok = (t >= data["odom"][:, 0].min()) & (t <= data["odom"][:, 0].max())
    odom = interpolate_poses(data["odom"], t[ok])
    scans = data["scans"][ok]
    processed_t, poses, cpu = [], [], []
    for k in range(len(odom)):
        u = mapper.add_scan(float(t[ok][k]), odom[k], scans[k], meta["range_min"],
                            meta["range_max"], origin, dirs)
        if u.processed:
            processed_t.append(t[ok][k])
            poses.append(u.pose)
            cpu.append(u.cpu_time)
    return grid, mapper, np.array(processed_t), np.array(poses).reshape(-1, 3), np.array(cpu)


def evaluate_grid(occupancy, info, world_path, truth_poses):
    """map_scores' figures (dict) of a grid; ``truth_poses``: rows (t, x, y, yaw)."""
    from apf_explorer.analysis import map_scores
    truth = map_scores.TrueWorld.from_sdf(world_path)
    scores = map_scores.score_map(occupancy, info["resolution"],
                                  (info["origin_x"], info["origin_y"], 0.0), truth,
                                  path=np.asarray(truth_poses)[:, 1:4],
                                  view=map_scores.lidar_view_from_config())
    out = scores.as_dict()
    out["goals_missed"] = map_scores.failures(scores)
    return out


def run_mode(env, mode, route, out_dir, world_path, log, save_data=False):
    import rospy
    import tf2_ros
    from nav_msgs.srv import GetMap
    from std_srvs.srv import Empty
    from apf_explorer.testing.probe import WheelCommander, wait_until
    rospy.wait_for_service("/gazebo/reset_simulation", timeout=60)
    rospy.ServiceProxy("/gazebo/reset_simulation", Empty)()
    wait_until(lambda: rospy.get_time() < 0.5, 60, "simulated time to go back after the reset")
    recorder = Recorder()            # from the start: the first scans are taken at rest
    odo = env.launch("odometry.launch", log_name="odometry_%s.log" % mode, odometry=mode)
    mapping = env.launch("mapping.launch", log_name="mapping_%s.log" % mode)
    buf = tf2_ros.Buffer()
    tf2_ros.TransformListener(buf)
    try:
        wait_until(lambda: recorder.latest("odom") is not None, 60,
                   "/odom (log %s)" % odo.log_path)
        rospy.wait_for_service("/dynamic_map", timeout=60)
        laser_tf = buf.lookup_transform("robot_footprint", "hokuyo", rospy.Time(0),
                                        rospy.Duration(10.0)).transform

        def have_map():
            try:
                return rospy.ServiceProxy("/dynamic_map", GetMap)().map.info.width > 0
            except rospy.ServiceException:
                return False
        wait_until(have_map, 60, "the first map (log %s)" % mapping.log_path)
        WheelCommander().hold(0.0, 0.0, 2.0)     # let the odometry settle
        t0, w0 = rospy.get_time(), time.monotonic()
        drive(route, recorder)
        sim_s, wall_s = rospy.get_time() - t0, time.monotonic() - w0
        live = rospy.ServiceProxy("/dynamic_map", GetMap)().map
        name = os.path.join(out_dir, "map_%s" % mode)
        saver = env.run(["rosrun", "apf_explorer", "map_saver", "-f", name],
                        "map_saver_%s.log" % mode)
        saver.wait(120)
        if saver.returncode != 0:
            raise RuntimeError("map_saver failed: %s" % open(saver.log_path).read()[-2000:])
    finally:
        recorder.unregister()
        env.terminate(mapping)
        env.terminate(odo)
    data = recorder.arrays()
    if save_data:
        np.savez_compressed(os.path.join(out_dir, "map_accuracy_%s.npz" % mode),
                            scan_t=data["scan_t"], scans=data["scans"], odom=data["odom"],
                            truth=data["truth"], meta=json.dumps(data["meta"]),
                            laser=json.dumps([laser_tf.translation.x, laser_tf.translation.y,
                                              laser_tf.translation.z, laser_tf.rotation.x,
                                              laser_tf.rotation.y, laser_tf.rotation.z,
                                              laser_tf.rotation.w]))
    log("  %s: drove %.0f s simulated (%.0f s wall), %d scans recorded"
        % (mode, sim_s, wall_s, len(data["scan_t"])))
    info = {"origin_x": live.info.origin.position.x, "origin_y": live.info.origin.position.y,
            "resolution": live.info.resolution, "width": live.info.width,
            "height": live.info.height}
    live_occ = np.array(live.data, np.int8).reshape(live.info.height, live.info.width)
    results = {"live": evaluate_grid(live_occ, info, world_path, data["truth"])}
    results["live"]["map_files"] = [name + ext for ext in (".pgm", ".yaml", ".png")]
    for matching in (True, False):
        grid, mapper, pt, poses, cpu = replay(data, laser_tf, matching)
        ginfo = {"origin_x": grid.origin_x, "origin_y": grid.origin_y,
                 "resolution": grid.resolution, "width": grid.width, "height": grid.height}
        r = evaluate_grid(grid.occupancy(), ginfo, world_path, data["truth"])
        r.update(pose_errors(poses, interpolate_poses(data["truth"], pt)))
        r.update(processed_scans=int(mapper.processed), matched_scans=int(mapper.matched),
                 update_cpu_ms_mean=float(1000 * cpu.mean()) if len(cpu) else float("nan"),
                 update_cpu_ms_max=float(1000 * cpu.max()) if len(cpu) else float("nan"))
        results["replay_matching" if matching else "replay_odometry_only"] = r
    odom_err = pose_errors(interpolate_poses(data["odom"], data["scan_t"][10:]),
                           interpolate_poses(data["truth"], data["scan_t"][10:]))
    results["odometry"] = odom_err
    results["drive"] = {"sim_s": sim_s, "wall_s": wall_s, "scans": int(len(data["scan_t"]))}
    return results


def table(all_results):
    lines = ["| odometry | map | scan matching | occupied precision | wall recall "
             "| false occupied | wall displacement p95 / max [m] "
             "| pose error mean / max [m] | yaw error max [deg] | update [ms CPU] |",
             "|---|---|---|---|---|---|---|---|---|---|"]

    def pct(v, digits=1):
        return "-" if v is None else ("%." + str(digits) + "f %%") % (100 * v)
    for mode, res in all_results.items():
        for key, label, matching in (("live", "live node", "on"),
                                     ("replay_matching", "replay", "on"),
                                     ("replay_odometry_only", "replay", "off")):
            r = res[key]
            pe = ("%.3f / %.3f" % (r["position_error_mean_m"], r["position_error_max_m"])
                  if "position_error_mean_m" in r else "-")
            ye = "%.2f" % math.degrees(r["yaw_error_max_rad"]) if "yaw_error_max_rad" in r else "-"
            up = "%.1f" % r["update_cpu_ms_mean"] if "update_cpu_ms_mean" in r else "-"
            disp = ("-" if r.get("displacement_m") is None else
                    "%.3f / %.3f" % (r["displacement_m"], r["displacement_max_m"]))
            lines.append("| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |"
                         % (mode, label, matching, pct(r.get("precision")),
                            pct(r.get("recall")), pct(r.get("false_occupied"), 2), disp,
                            pe, ye, up))
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(prog="map_accuracy", description=__doc__.splitlines()[0])
    parser.add_argument("--modes", default="imu,passive", help="comma-separated: imu, passive")
    parser.add_argument("--route", default="rooms", choices=sorted(ROUTES),
                        help="rooms (base and all three rooms) or base (a short loop)")
    parser.add_argument("--out", default=RESULTS_DIR,
                        help="output folder (default bench/results)")
    parser.add_argument("--save-data", action="store_true",
                        help="also write the recorded scans/odometry as map_accuracy_<mode>.npz")
    args = parser.parse_args()
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    if not modes or any(m not in MODES for m in modes):
        parser.error("--modes: expected imu and/or passive, got %r" % args.modes)
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    world = os.path.join(PKG_DIR, "worlds", "rooms.world")

    from apf_explorer.testing.rosenv import RosEnv
    from apf_explorer.testing.probe import WheelCommander, wait_until
    all_results = {}
    wall0 = time.monotonic()
    import tempfile
    ros_logs = tempfile.mkdtemp(prefix="map_accuracy_ros_")
    with RosEnv(log_dir=ros_logs) as env:
        import rospy
        # as the mission runs it: simulated time waits for /odom (sim/lockstep.py), so a
        # starved odometry node does not stamp its poses late
        sim = env.launch("sim.launch", log_name="sim.log", world=world, real_time_factor="0",
                         lockstep_topics="[/odom]")
        from apf_explorer import rosguard
        rosguard.install()      # before init_node: see apf_explorer.rosguard
        rospy.init_node("map_accuracy", anonymous=True, disable_signals=True)
        wheels = WheelCommander()
        wait_until(lambda: sim.poll() is not None or (rospy.get_time() > 0.2 and wheels.connected()),
                   180, "sim.launch (log %s)" % sim.log_path)
        if sim.poll() is not None:
            print("map_accuracy: the simulator exited; see %s" % sim.log_path, file=sys.stderr)
            return 2
        print("map_accuracy: route %r (%d waypoints), modes %s, output %s (ROS logs %s)"
              % (args.route, len(ROUTES[args.route]), ",".join(modes), out, ros_logs))
        for mode in modes:
            all_results[mode] = run_mode(env, mode, ROUTES[args.route], out, world, print,
                                         args.save_data)
        env.terminate(sim)
        rospy.signal_shutdown("done")
    text = table(all_results)
    print()
    print(text)
    from dataclasses import asdict
    from apf_explorer.analysis import map_scores
    failed = ["%s live map: %s" % (mode, f) for mode, res in all_results.items()
              if mode in GOAL_MODES for f in res["live"]["goals_missed"]]
    summary = {"route": args.route, "waypoints": ROUTES[args.route],
               "goals": dict(asdict(map_scores.GOALS), modes=list(GOAL_MODES)),
               "wall_time_s": time.monotonic() - wall0, "results": all_results,
               "goals_missed": failed}
    with open(os.path.join(out, "map_accuracy.json"), "w") as fh:
        json.dump(summary, fh, indent=2)
    with open(os.path.join(out, "map_accuracy.md"), "w") as fh:
        fh.write(text + "\n")
    print("\n%s; results in %s" % ("goals met" if not failed else "GOALS MISSED: " + "; ".join(failed),
                                   os.path.join(out, "map_accuracy.json")))
    return 1 if failed else 0
