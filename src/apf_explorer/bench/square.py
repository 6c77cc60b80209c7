"""`bench/square`: UMBmark on the simulated robot (report Fig. 7, 8).

Starts its own ROS master, the simulator (empty world, optionally with systematic wheel
errors switched on: a parameter overlay in the output folder, loaded over
config/sim.yaml by sim.launch's ``sim_overlay``) and the odometry node, drives the bidirectional square (n runs
clockwise, n counter-clockwise) steering on odometry, compares each run's return
position with ground truth and prints the UMBmark figures for `imu` and `passive` yaw.
From the passive runs it estimates the correction factors (Borenstein & Feng), writes
them to a calibration YAML for the odometry node, and measures passive odometry again
with it.
"""
import json
import math
import os
import time

import yaml

from apf_explorer.bench import PKG_DIR
from apf_explorer.errors import ArgumentParser, UserError
from apf_explorer.geometry import quaternion_yaw
from apf_explorer.odometry import umbmark
from apf_explorer.odometry.square import CCW, CW, SquarePath
from apf_explorer.robotgeometry import NOMINAL
from apf_explorer.testing.rosenv import RosEnv


def pose2d(msg):
    """(x, y, yaw) of a nav_msgs/Odometry."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    return p.x, p.y, quaternion_yaw((q.x, q.y, q.z, q.w))


def relative(start, end):
    """End position in the frame of the start pose."""
    dx, dy = end[0] - start[0], end[1] - start[1]
    c, s = math.cos(start[2]), math.sin(start[2])
    return c * dx + s * dy, -s * dx + c * dy


def write_wheel_overlay(path, separation, left_radius, right_radius):
    """The simulator's true wheel geometry [m] (0 = nominal) as a parameter overlay that
    sim.launch loads over config/sim.yaml (``sim_overlay``)."""
    with open(path, "w") as fh:
        yaml.safe_dump(dict(true_wheel_separation=separation,
                            true_left_wheel_radius=left_radius,
                            true_right_wheel_radius=right_radius), fh)


class SquareDriver:
    """Drives squares through the running sim + odometry (rospy node of this process)."""

    def __init__(self):
        import rospy
        from nav_msgs.msg import Odometry
        from apf_explorer.testing.probe import TopicLog, WheelCommander
        self.rospy = rospy
        self.odom = TopicLog("/odom", Odometry, keep=False)
        self.truth = TopicLog("/ground_truth/odom", Odometry, keep=False)
        self.wheels = WheelCommander()

    def reset(self):
        from std_srvs.srv import Empty
        from apf_explorer.testing.probe import wait_until
        rospy = self.rospy
        rospy.wait_for_service("/gazebo/reset_simulation", timeout=30)
        rospy.ServiceProxy("/gazebo/reset_simulation", Empty)()
        wait_until(lambda: rospy.get_time() < 0.5, 30, "simulated time to go back")
        self.odom.clear()
        self.truth.clear()
        wait_until(lambda: self.odom.last is not None and self.truth.last is not None
                   and self.odom.last.header.stamp.to_sec() < 1.0
                   and math.hypot(*pose2d(self.odom.last)[:2]) < 1e-3, 60,
                   "/odom to restart at the initial pose after the reset")

    def run(self, side, direction, settle=1.0, wall_timeout=600.0, speed=0.5):
        """One square; returns (eps_x, eps_y) = actual - computed, in the start frame."""
        from apf_explorer.kinematics import unicycle_to_wheels
        rospy = self.rospy
        odom0, truth0 = pose2d(self.odom.last), pose2d(self.truth.last)
        path = SquarePath(side=side, direction=direction, speed=speed)
        deadline = time.monotonic() + wall_timeout
        next_t = rospy.get_time()
        while not path.done:
            now = rospy.get_time()
            if now >= next_t:                  # 100 Hz in simulated time, like the controller
                v, w = path.command(*pose2d(self.odom.last))
                self.wheels.send(*unicycle_to_wheels(v, w, NOMINAL.radius, NOMINAL.separation))
                next_t = now + 0.01
            if time.monotonic() > deadline:
                raise UserError("square run did not finish within %.0f s wall" % wall_timeout)
            time.sleep(0.0005)
        self.wheels.hold(0.0, 0.0, settle)
        computed = relative(odom0, pose2d(self.odom.last))
        actual = relative(truth0, pose2d(self.truth.last))
        return actual[0] - computed[0], actual[1] - computed[1]


def run_mode(env, label, odometry, calibration_file, runs, side, log):
    from apf_explorer.testing.probe import wait_until
    launch = env.launch("odometry.launch", log_name="odometry_%s.log" % label,
                        odometry=odometry, calibration_file=calibration_file or "")
    driver = SquareDriver()
    try:
        wait_until(lambda: driver.odom.count > 0 or launch.poll() is not None, 60,
                   "/odom from the odometry node")
        if launch.poll() is not None:
            raise UserError("the odometry node exited; see %s" % launch.log_path)
        errors = {"cw": [], "ccw": []}
        for name, direction in (("cw", CW), ("ccw", CCW)):
            for i in range(runs):
                driver.reset()
                eps = driver.run(side, direction)
                errors[name].append(eps)
                log("  %-11s %-3s run %d: eps = (%+.4f, %+.4f) m" % (label, name, i + 1, *eps))
        return errors
    finally:
        for topic_log in (driver.odom, driver.truth):
            topic_log.unregister()
        env.terminate(launch)


def table(rows):
    lines = ["| odometry | x_cg,cw [m] | y_cg,cw [m] | x_cg,ccw [m] | y_cg,ccw [m] | E_max,syst [m] |",
             "|---|---|---|---|---|---|"]
    for label, r in rows:
        lines.append("| %s | %+.4f | %+.4f | %+.4f | %+.4f | %.4f |"
                     % (label, r.x_cg_cw, r.y_cg_cw, r.x_cg_ccw, r.y_cg_ccw, r.e_max_syst))
    return "\n".join(lines)


def benchmark(args):
    import rospy
    out = os.path.abspath(args.out or os.path.join(
        PKG_DIR, "runs", time.strftime("square-%Y%m%d-%H%M%S")))
    os.makedirs(out, exist_ok=True)
    log = print
    with RosEnv(log_dir=os.path.join(out, "ros")) as env:
        overlay = os.path.join(out, "sim_wheels.yaml")
        write_wheel_overlay(overlay, args.true_separation, args.true_left_radius,
                            args.true_right_radius)
        sim = env.launch("sim.launch", world=os.path.join(PKG_DIR, "worlds", "empty.world"),
                         real_time_factor=str(args.real_time_factor), sim_overlay=overlay,
                         lockstep_topics="[/odom]")
        from apf_explorer import rosguard
        rosguard.install()      # before init_node: see apf_explorer.rosguard
        rospy.init_node("square_benchmark", anonymous=True, disable_signals=True)
        log("square benchmark: %d x %.1f m squares per direction; sim wheels: separation "
            "%.4f m, radii L %.4f R %.4f m (nominal %g, %g); output in %s"
            % (args.runs, args.side, args.true_separation or NOMINAL.separation,
               args.true_left_radius or NOMINAL.radius,
               args.true_right_radius or NOMINAL.radius, NOMINAL.separation,
               NOMINAL.radius, out))
        wall0 = time.monotonic()
        results, raw = [], {}
        for label, odometry in (("imu", "imu"), ("passive", "encoders")):
            if label not in args.modes:
                continue
            raw[label] = run_mode(env, label, "passive" if odometry == "encoders" else "imu",
                                  "", args.runs, args.side, log)
            results.append((label, umbmark.evaluate(raw[label]["cw"], raw[label]["ccw"])))
        calibration = None
        if "passive" in raw:
            passive = dict(results)["passive"]
            corr = umbmark.correction(passive, args.side, NOMINAL.separation, exact=True)
            calibration = os.path.join(out, "calibration.yaml")
            umbmark.write_calibration_yaml(
                calibration, corr.wheelbase_factor, corr.left_radius_factor,
                corr.right_radius_factor, side_length=args.side, alpha=corr.alpha,
                beta=corr.beta, diameter_ratio=corr.diameter_ratio, method=corr.method)
            log("calibration: E_b %.4f, E_d %.4f (c_L %.4f, c_R %.4f) -> %s"
                % (corr.wheelbase_factor, corr.diameter_ratio, corr.left_radius_factor,
                   corr.right_radius_factor, calibration))
            label = "passive, calibrated"
            raw[label] = run_mode(env, "calibrated", "passive", calibration, args.runs,
                                  args.side, log)
            results.append((label, umbmark.evaluate(raw[label]["cw"], raw[label]["ccw"])))
        env.terminate(sim)
        rospy.signal_shutdown("done")
    text = table(results)
    print()
    print(text)
    summary = {"runs_per_direction": args.runs, "side_m": args.side,
               "true_wheel_separation": args.true_separation or NOMINAL.separation,
               "true_left_wheel_radius": args.true_left_radius or NOMINAL.radius,
               "true_right_wheel_radius": args.true_right_radius or NOMINAL.radius,
               "wall_time_s": time.monotonic() - wall0,
               "results": {label: r._asdict() for label, r in results},
               "return_errors": raw, "calibration_file": calibration}
    if len(results) == 3:
        factor = results[1][1].e_max_syst / max(results[2][1].e_max_syst, 1e-9)
        summary["passive_improvement"] = factor
        print("\npassive E_max,syst reduced %.1f x by the calibration" % factor)
    with open(os.path.join(out, "square_benchmark.json"), "w") as fh:
        json.dump(summary, fh, indent=2)
    with open(os.path.join(out, "square_benchmark.md"), "w") as fh:
        fh.write(text + "\n")
    return 0


def main(argv=None):
    parser = ArgumentParser(prog="bench/square", description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="runs per direction (UMBmark: 5)")
    parser.add_argument("--side", type=float, default=4.0, help="side of the square [m]")
    parser.add_argument("--true-separation", type=float, default=0.42,
                        help="the sim robot's true wheel separation [m] (0 = nominal %g)"
                        % NOMINAL.separation)
    parser.add_argument("--true-left-radius", type=float, default=0.0995,
                        help="true left wheel radius [m] (0 = nominal %g)" % NOMINAL.radius)
    parser.add_argument("--true-right-radius", type=float, default=0.1005,
                        help="true right wheel radius [m] (0 = nominal %g)" % NOMINAL.radius)
    parser.add_argument("--modes", default="imu,passive",
                        help="comma-separated: imu, passive (passive adds the calibrated run)")
    parser.add_argument("--real-time-factor", type=float, default=2.0,
                        help="sim pacing (0 = as fast as possible; the default 2 leaves the "
                             "odometry and the driver slack on a loaded machine)")
    parser.add_argument("--out", default="", help="output folder (default runs/square-<time>)")
    args = parser.parse_args(argv)
    args.modes = [m.strip() for m in args.modes.split(",")]
    bad = [m for m in args.modes if m not in ("imu", "passive")]
    if bad:
        parser.error("--modes=%r: expected a comma-separated list of imu, passive"
                     % ",".join(bad))
    if args.runs < 1:
        parser.error("--runs=%d: expected an integer >= 1" % args.runs)
    if not (math.isfinite(args.side) and args.side > 0):
        parser.error("--side=%r: expected a length in metres > 0" % args.side)
    for name in ("true_separation", "true_left_radius", "true_right_radius"):
        if not 0.0 <= getattr(args, name) <= 1.0:
            parser.error("--%s: expected 0 (nominal) or a length in metres up to 1"
                         % name.replace("_", "-"))
    if not (math.isfinite(args.real_time_factor) and args.real_time_factor >= 0):
        parser.error("--real-time-factor=%r: expected a number >= 0 (0 = as fast as possible)"
                     % args.real_time_factor)
    return benchmark(args)
