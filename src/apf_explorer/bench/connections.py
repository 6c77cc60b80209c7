"""Stress of the connections a test process makes (issue 15 item 7).

About one integration test in a hundred once saw a subscriber that never received a
message. This benchmark repeats what such a test does, many times and bounded in count
and time: on one private master, with one long-lived rospy process (this one, on
simulated time, as pytest's), --launches times: start sim.launch (free running, the
empty world), subscribe to its high-rate topics (/clock, /scan, /imu, /joint_states,
/diff_wheels/vel, /ground_truth/odom), wait until simulated time has run --sim-seconds
by this process's own clock (as the tests wait), and count per subscriber the messages
it received; then unsubscribe and stop the launch. A subscriber with no message is a
failure, as is a wait that ended before this launch's simulator published anything (the
process's time still on the previous simulator's time line: before the fix in
apf_explorer.testing.rosenv.RosEnv.launch, a wait for "time >= t" right after a new
launch could be over at once, and every subscriber of that test then looked like one
that never connected). ``--keep-time`` leaves the previous time line in place, to show
that case.

Prints one line per launch and the totals; writes bench/results/connections.json; exit
status 1 when any subscriber failed.
"""
import os
import sys
import time

from apf_explorer.package import package_path

TOPICS = (("/clock", "rosgraph_msgs/Clock"), ("/scan", "sensor_msgs/LaserScan"),
          ("/imu", "sensor_msgs/Imu"), ("/joint_states", "sensor_msgs/JointState"),
          ("/diff_wheels/vel", "std_msgs/Float32MultiArray"),
          ("/ground_truth/odom", "nav_msgs/Odometry"))


def parse_args(argv):
    from apf_explorer.errors import ArgumentParser
    from apf_explorer.bench import RESULTS_DIR
    ap = ArgumentParser(prog="bench/connections", description=__doc__.split("\n\n")[0])
    ap.add_argument("--launches", type=int, default=20,
                    help="simulator launches, one after another (default 20)")
    ap.add_argument("--sim-seconds", type=float, default=2.0,
                    help="simulated seconds observed per launch (default 2)")
    ap.add_argument("--subscribers", type=int, default=2,
                    help="subscribers per topic (default 2)")
    ap.add_argument("--wall-timeout", type=float, default=60.0,
                    help="give up on one launch after this many wall seconds (default 60)")
    ap.add_argument("--keep-time", action="store_true",
                    help="do not set this process's time back to 0 before each launch")
    ap.add_argument("--out", default=os.path.join(RESULTS_DIR, "connections.json"),
                    help="JSON output (default bench/results/connections.json)")
    args = ap.parse_args(argv)
    if args.launches < 1 or args.subscribers < 1 or not args.sim_seconds > 0:
        ap.error("--launches and --subscribers must be >= 1, --sim-seconds > 0")
    return args


def judge(counts, first_stamp, start_time):
    """Failures of one launch: the topics whose subscribers got nothing, and whether the
    wait ended before this launch's simulator had published (``first_stamp``: the first
    /clock of this launch [s], None if none came; ``start_time``: this process's
    simulated time when the launch was started)."""
    failures = ["%s (subscriber %d): no message" % (topic, i)
                for topic, per_sub in sorted(counts.items())
                for i, n in enumerate(per_sub) if n == 0]
    if first_stamp is None:
        failures.append("no /clock of this launch before the wait ended (this process's "
                        "time was %.2f s when it started)" % start_time)
    return failures


class _Counter:
    def __init__(self):
        self.n = 0

    def __call__(self, _msg):
        self.n += 1


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    import rospy
    import roslib.message
    from apf_explorer.jsonio import write_json
    from apf_explorer.testing.rosenv import RosEnv
    rows, failed = [], 0
    env = RosEnv()
    env.start()
    try:
        from apf_explorer import rosguard
        rosguard.install()      # before init_node: see apf_explorer.rosguard
        rospy.init_node("apf_connections", anonymous=True, disable_signals=True)
        for k in range(args.launches):
            launch = env.launch("sim.launch", log_name="sim_%d.log" % k,
                                forget_time=not args.keep_time, real_time_factor="0",
                                world=os.path.join(package_path(), "worlds",
                                                   "empty.world"))
            start_time, w0 = rospy.get_time(), time.monotonic()
            first = {}
            counters = {t: [_Counter() for _ in range(args.subscribers)] for t, _ in TOPICS}

            def on_clock(msg, first=first):
                first.setdefault("clock", msg.clock.to_sec())
            subs = [rospy.Subscriber("/clock", roslib.message.get_message_class(
                "rosgraph_msgs/Clock"), on_clock)]
            for topic, kind in TOPICS:
                cls = roslib.message.get_message_class(kind)
                subs += [rospy.Subscriber(topic, cls, c) for c in counters[topic]]
            timed_out = False
            while rospy.get_time() < args.sim_seconds and launch.poll() is None:
                if time.monotonic() - w0 > args.wall_timeout:
                    timed_out = True
                    break
                time.sleep(0.01)
            counts = {t: [c.n for c in cs] for t, cs in counters.items()}
            for sub in subs:
                sub.unregister()
            ended = launch.poll()
            env.terminate(launch)
            problems = judge(counts, first.get("clock"), start_time)
            if ended is not None and rospy.get_time() < args.sim_seconds:
                problems.insert(0, "the launch ended (exit code %s) before simulated time "
                                "%.1f s: see its log sim_%d.log" % (ended, args.sim_seconds, k))
            if timed_out:
                problems.append("simulated time did not reach %.1f s in %.0f s wall"
                                % (args.sim_seconds, args.wall_timeout))
            failed += bool(problems)
            rows.append({"launch": k, "wall_s": round(time.monotonic() - w0, 2),
                         "start_time": start_time, "counts": counts, "problems": problems})
            print("launch %2d: %5.1f s wall, %s" % (
                k, rows[-1]["wall_s"], "; ".join(problems) if problems else "every "
                "subscriber received (min %d messages)" % min(min(v) for v in counts.values())))
    finally:
        rospy.signal_shutdown("connections bench done")
        env.stop()
    print("%d of %d launches with a failed subscriber (%d subscribers each)"
          % (failed, args.launches, args.subscribers * len(TOPICS)))
    write_json(args.out, {"launches": args.launches, "failed": failed,
                          "keep_time": args.keep_time, "rows": rows})
    return 1 if failed else 0
