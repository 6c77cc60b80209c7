"""`make demo`: the worst-case mission (marker 8, in room 3: base, room 1, room 2,
room 3, base) headless on a private master, recording a bag; at the end the run folder
holds result.json, the bag, the map and the analysis report, and the demo prints the
summary table and the paths. Exit status 0 when the marker was found.

`--sim-only` instead drives a scripted motion with wheel commands and prints what the
simulator measured (distance by ground truth, every sensor's rate, real-time factor).

Bad input ends the demo with one line ``demo: error: ...`` and exit status 2: its own
arguments at once (a marker id that is not an integer in 0..1023, an empty one: the
demo runs headless and cannot ask), everything else the way a user's roslaunch meets
it (a world file the simulator refuses, a parameter a node refuses), through the
mission's outcome: the supervisor's result.json, or when the launch ended before the
supervisor wrote one, the error the failing node left on the parameter server
(apf_explorer.errors.node_errors); the demo then writes the aborted result.json itself,
so the run folder always says what happened. Ctrl-C, SIGTERM or SIGHUP stop every
process the demo started (apf_explorer.testing.rosenv); a demo started with SIGINT
ignored (a background job) says so in one line on stderr, since Ctrl-C would not stop it.
"""
import math
import os
import signal
import sys
import time

from apf_explorer import terminal
from apf_explorer.errors import ArgumentParser, UserError, node_errors, run_main
from apf_explorer.geometry import quaternion_yaw
from apf_explorer.jsonio import write_json
from apf_explorer.testing.rosenv import RosEnv

# (label, left [rad/s], right [rad/s], duration [s simulated])
SCRIPT = [
    ("forward", 5.0, 5.0, 4.0),
    ("turn left", -2.0, 2.0, math.pi / 2),
    ("forward", 5.0, 5.0, 2.0),
    ("stop", 0.0, 0.0, 1.0),
]

TOPICS = [  # (topic, type name, nominal rate [Hz])
    ("/diff_wheels/vel", "std_msgs/Float32MultiArray", 200.0),
    ("/imu", "sensor_msgs/Imu", 150.0),
    ("/ground_truth/odom", "nav_msgs/Odometry", 100.0),
    ("/joint_states", "sensor_msgs/JointState", 50.0),
    ("/scan", "sensor_msgs/LaserScan", 40.0),
    ("/camera/rgb/image_raw", "sensor_msgs/Image", 10.0),
    ("/camera/rgb/camera_info", "sensor_msgs/CameraInfo", 10.0),
]


def _msg_class(type_name):
    import roslib.message
    return roslib.message.get_message_class(type_name)


def path_length(points):
    return sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(points, points[1:]))


def run_demo(real_time_factor, world):
    import rospy
    from std_msgs.msg import Float64, UInt32
    from apf_explorer.testing.probe import (PausedSpan, TopicLog, WheelCommander, rate_of,
                                                wait_until)

    with RosEnv() as env:
        launch_args = {"real_time_factor": real_time_factor}
        if world:
            launch_args["world"] = world
        launch = env.launch("sim.launch", **launch_args)
        from apf_explorer import rosguard
        rosguard.install()      # before init_node: see apf_explorer.rosguard
        rospy.init_node("apf_demo", anonymous=True, disable_signals=True)
        logs = {topic: TopicLog(topic, _msg_class(kind),
                                queue_size=None if topic == "/diff_wheels/vel" else 200)
                for topic, kind, _ in TOPICS}
        rtf = TopicLog("/sim/real_time_factor", Float64)
        contacts = TopicLog("/sim/contacts", UInt32)
        wheels = WheelCommander()
        print("demo: starting the simulator (log in %s)" % env.home)
        try:
            wait_until(lambda: launch.poll() is not None or
                       (rospy.get_time() > 0.5 and wheels.connected()), 120.0,
                       "the simulator to start")
        except TimeoutError as err:
            raise UserError(str(err))
        if launch.poll() is not None:
            errors = node_errors(launch.pid, master_uri=env.uri)
            raise UserError(errors[0]["message"] if errors else
                            "the simulator exited with status %s; see %s"
                            % (launch.returncode, launch.log_path))
        # the encoders have no header: counted between two pauses (PausedSpan)
        with PausedSpan(logs.values()) as span:
            wall0, sim0 = time.monotonic(), rospy.get_time()
            for label, left, right, duration in SCRIPT:
                print("demo: %-10s wheels %+.1f %+.1f rad/s for %.2f s"
                      % (label, left, right, duration))
                wheels.hold(left, right, duration)
            wall, sim = time.monotonic() - wall0, rospy.get_time() - sim0
        gt = [(m.pose.pose.position.x, m.pose.pose.position.y)
              for m in logs["/ground_truth/odom"].messages()]
        last = logs["/ground_truth/odom"].last
        q = last.pose.pose.orientation
        yaw = quaternion_yaw((q.x, q.y, q.z, q.w))
        print()
        print("Measured over %.2f s of simulated time (%.2f s wall, real-time factor %.2f):"
              % (sim, wall, sim / wall))
        print("  distance driven (ground truth)  %.3f m" % path_length(gt))
        print("  final pose (ground truth)       x %.3f m  y %.3f m  yaw %.3f rad"
              % (gt[-1][0], gt[-1][1], yaw))
        print("  contacts with obstacles         %d" % (contacts.last.data if contacts.last else 0))
        print("  sim's own real-time factor      %.2f (last simulated second)"
              % (rtf.last.data if rtf.last else float("nan")))
        print("  %-28s %10s %10s" % ("topic", "rate [Hz]", "nominal"))
        for topic, _, nominal in TOPICS:
            rate = (rate_of(logs[topic].stamps()) if topic != "/diff_wheels/vel"
                    else span.rate(logs[topic]))
            print("  %-28s %10s %10.0f" % (topic, "%.1f" % rate if rate else "none", nominal))
        rospy.signal_shutdown("demo done")
    return 0


def run_mission(marker_id, real_time_factor, world, run_dir, wall_timeout):
    """mission.launch with recording; progress from /mission/status; the summary."""
    import json
    from apf_explorer.supervisor import default_run_dir, summary_table

    run_dir = os.path.abspath(run_dir or default_run_dir())
    try:
        os.makedirs(run_dir, exist_ok=True)
    except OSError as err:
        raise UserError("--run-dir %r: cannot create the run folder: %s"
                        % (run_dir, err.strerror or err))
    path = os.path.join(run_dir, "result.json")
    launch, errors = None, []
    try:
        launch, errors = _mission_launch(marker_id, real_time_factor, world, run_dir,
                                         wall_timeout)
    except BaseException as exc:        # interrupted or timed out: still say so
        if not os.path.exists(path):
            _write_aborted(path, run_dir, "interrupted before the supervisor wrote a result"
                           if isinstance(exc, (KeyboardInterrupt, SystemExit)) else str(exc))
        raise
    if not os.path.exists(path):
        reason = (errors[0]["message"] if errors else
                  "the mission ended without a result (roslaunch status %s); see %s"
                  % (launch.returncode, launch.log_path))
        _write_aborted(path, run_dir, reason, errors[0].get("node") if errors else None)
        raise UserError(reason)
    with open(path) as fh:
        result = json.load(fh)
    if result.get("outcome") == "aborted" and result.get("mission_started") is False:
        raise UserError(result.get("reason") or "the mission was aborted before it started")
    print("\n".join(summary_table(result)))
    for name in sorted(os.listdir(run_dir)):
        if name != "ros":
            print("  %s" % os.path.join(run_dir, name))
    return 0 if result.get("outcome") == "found" else 1


def _write_aborted(path, run_dir, reason, node=None):
    """The aborted result.json of a launch that ended before its supervisor wrote one."""
    result = {"outcome": "aborted", "reason": reason, "run_dir": run_dir,
              "written_by": "demo"}
    if node:
        result["failed_node"] = node
    write_json(path, result)


def _mission_launch(marker_id, real_time_factor, world, run_dir, wall_timeout):
    """Run mission.launch until it ends; returns (launch, errors its nodes left)."""
    import rospy
    from std_msgs.msg import String
    from apf_explorer.testing.probe import TopicLog
    with RosEnv(log_dir=os.path.join(run_dir, "ros")) as env:
        args = dict(marker_id=marker_id, real_time_factor=real_time_factor, record="true",
                    run_dir=run_dir)
        if world:
            args["world"] = world
        launch = env.launch("mission.launch", log_name="mission.log", **args)
        print("demo: mission for marker %s, run folder %s" % (marker_id, run_dir))
        print("demo: log %s" % launch.log_path)
        from apf_explorer import rosguard
        rosguard.install()      # before init_node: see apf_explorer.rosguard
        rospy.init_node("apf_demo", anonymous=True, disable_signals=True)
        status = TopicLog("/mission/status", String, keep=False)
        deadline = time.monotonic() + wall_timeout
        last = None
        tty = sys.stdout.isatty()
        while launch.poll() is None:
            if time.monotonic() > deadline:
                env.terminate(launch)
                raise UserError("the mission did not end within %.0f s of wall time; see %s"
                                % (wall_timeout, launch.log_path))
            line = "[%7.1f s sim] %s" % (rospy.get_time(), status.last.data if status.last else "starting")
            if tty:     # in place: never wider than the terminal (a wrapped line scrolls)
                sys.stdout.write("\r\033[K" + terminal.progress_line(
                    line, "", terminal.terminal_width()))
                sys.stdout.flush()
            elif status.last is not None and status.last.data != last:
                print(line)
                last = status.last.data
            time.sleep(0.5)
        if tty:
            print()
        errors = node_errors(launch.pid, master_uri=env.uri)
        rospy.signal_shutdown("demo done")
    return launch, errors


def warn_if_sigint_ignored(prog):
    """One line on stderr when this process started with SIGINT ignored (a background job
    of a shell, nohup, some CI runners): the ignore is kept, as the starter asked, but
    Ctrl-C will not stop the run; SIGTERM and SIGHUP still do."""
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        sys.stderr.write("%s: warning: started with SIGINT ignored (a background job?): Ctrl-C "
                         "will not stop it; kill -TERM %d will\n" % (prog, os.getpid()))
        sys.stderr.flush()


def checked_marker_id(text):
    """--marker-id: an integer id in 0..1023 (the navigation node's own check)."""
    from apf_explorer.navigation.mission import ARUCO_ORIGINAL_MAX_ID, parse_marker_id
    if text.strip().lower() in ("", "ask"):
        raise UserError("--marker-id=%r: the demo runs headless and cannot ask; expected an "
                        "integer id in 0..%d (DICT_ARUCO_ORIGINAL), e.g. 8, 26 or 582"
                        % (text, ARUCO_ORIGINAL_MAX_ID))
    return parse_marker_id(text, "--marker-id")


def main(argv=None):
    parser = ArgumentParser(prog="demo", description=__doc__.splitlines()[0])
    parser.add_argument("--marker-id", default="8", help="marker to search (default 8, the worst case)")
    parser.add_argument("--real-time-factor", type=float, default=0.0,
                        help="sim pacing: 0 as fast as possible (default), 1 real time")
    parser.add_argument("--world", default="", help="SDF world file (default: the rooms)")
    parser.add_argument("--run-dir", default="", help="run folder (default runs/<date-time>)")
    parser.add_argument("--wall-timeout", type=float, default=1800.0,
                        help="give up after this many seconds of wall time")
    parser.add_argument("--sim-only", action="store_true",
                        help="only the simulator and a scripted motion (no mission)")
    args = parser.parse_args(argv)
    if not (math.isfinite(args.real_time_factor) and args.real_time_factor >= 0):
        parser.error("--real-time-factor=%r: expected a number >= 0" % args.real_time_factor)
    if not args.wall_timeout > 0:
        parser.error("--wall-timeout=%r: expected seconds > 0" % args.wall_timeout)
    # roslaunch runs the nodes in ROS_HOME: a relative path would be looked up there
    args.world = os.path.abspath(args.world) if args.world else ""
    warn_if_sigint_ignored("demo")
    if args.sim_only:
        run_main(lambda: run_demo(args.real_time_factor, args.world), "demo")
    run_main(lambda: run_mission(checked_marker_id(args.marker_id), args.real_time_factor,
                                 args.world, args.run_dir, args.wall_timeout), "demo")


if __name__ == "__main__":
    main(sys.argv[1:])
