"""Real-time factor and CPU per simulated second of every node of the full stack (issue 8).

Runs launch/mission.launch (marker 8, headless, as fast as possible: real_time_factor 0,
lockstep as the launch's default, mapping on, recording off unless --record) on a private
master, and between the simulated times --warmup and --warmup + --duration reads each
node process's CPU time (utime + stime from /proc/<pid>/stat, the simulator's render
child as its own row) -- apf_explorer.bench.perf. Prints the table, costliest node
first, the real-time factor of the window (simulated / wall seconds), the machine
(lscpu model name, cores, load average); then the rows summed into issue 13's budget
groups beside their budgets (apf_explorer.bench.perf.BUDGETS: sim 0.20, slam_gmapping
0.05, navigation 0.08, aruco 0.08, odometry 0.04, recording 0.05, everything else 0.10;
total 0.6 and a real-time factor of 3 or more), and the machine's own accounting of the
window (/proc/stat's busy time against the rows plus this benchmark's own CPU: they agree
within 10 % when nothing else runs). Writes bench/results/rtf.json; exit status 1 when a
budget or the real-time factor is missed, 0 when every goal is met.

With --profile, py-spy samples every Python node through the window
(apf_explorer.bench.profile): each node's collapsed stacks and flame graph (SVG) go to
<logs>/profile/, and its costliest functions are printed under the table. py-spy's own
CPU counts as other processes; the profiled nodes pay a little for the sampling, so
compare the costs of unprofiled runs.

On a machine shared with other work the real-time factor varies with their load; the
CPU seconds per simulated second of each node is the figure to compare.
"""
import os
import sys
import tempfile


def parse_args(argv):
    from apf_explorer.errors import ArgumentParser
    from apf_explorer.bench import perf
    ap = ArgumentParser(prog="bench/rtf", description=__doc__.split("\n\n")[0])
    perf.add_window_args(ap, 2.0, " (start-up costs are not per simulated second; default 2)")
    ap.add_argument("--record", action="store_true",
                    help="record the mission bag as mission.launch record:=true does")
    ap.add_argument("--profile", action="store_true",
                    help="profile every Python node with py-spy through the window "
                         "(flame graphs in <logs>/profile/)")
    ap.add_argument("--profile-rate", type=int, default=100, metavar="HZ",
                    help="py-spy's samples per second with --profile (default 100)")
    perf.add_output_args(ap, "rtf.json")
    ap.add_argument("--launch-arg", action="append", default=[], metavar="NAME:=VALUE",
                    help="extra mission.launch argument (repeatable)")
    args = perf.parse_window_args(ap, argv)
    if not 1 <= args.profile_rate <= 1000:
        ap.error("--profile-rate must be 1 to 1000 samples per second, got %d"
                 % args.profile_rate)
    return args


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from apf_explorer.bench import perf, profile
    from apf_explorer.errors import UserError
    from apf_explorer.jsonio import write_json
    extra = {}
    for item in args.launch_arg:
        if ":=" not in item:
            raise UserError("--launch-arg %r: expected NAME:=VALUE" % item)
        k, v = item.split(":=", 1)
        extra[k] = v
    run_dir = tempfile.mkdtemp(prefix="apf_rtf_")
    launch_args = dict(marker_id=args.marker, real_time_factor="0", gui="false",
                       rviz="false", mapping="true",
                       record="true" if args.record else "false", run_dir=run_dir)
    launch_args.update(extra)
    profiler = None
    if args.profile:
        py_spy = profile.py_spy_path()          # missing: one line before anything starts
        profile_dir = os.path.join(run_dir, "profile")

        def profiler(nodes):
            return profile.Profiler(nodes, profile_dir, args.profile_rate, py_spy).start()
    machine_start = perf.machine_info()
    with perf.StackRun("mission.launch", log_dir=os.path.join(run_dir, "ros"),
                       **launch_args) as run:
        table, nodes, notes = perf.measure(run, args.warmup, args.duration,
                                           args.wall_timeout, perf.EXPECTED_NODES,
                                           profiler)
    machine = perf.machine_info()
    machine["loadavg_start"] = machine_start["loadavg"]
    for line in perf.format_table(table, machine):
        print(line)
    print()
    for line in perf.format_budgets(table):
        print(line)
    if table.profiles:
        print()
        print("profiles (py-spy, %d Hz; own: samples with the function running, incl: "
              "with it on the stack):" % args.profile_rate)
        for line in profile.write_reports(table.profiles):
            print(line)
        print("flame graphs: %s/*.svg" % profile_dir)
        notes.append("profiled run: py-spy's CPU counts as other processes and the nodes "
                     "pay for the sampling; compare unprofiled runs")
    for n in notes:
        print("note: " + n)
    missed = perf.verdicts(table)
    out = perf.table_json(table, machine, {
        "launch": "mission.launch", "launch_args": launch_args, "warmup_s": args.warmup,
        "notes": notes, "logs": run_dir, "profiles": table.profiles})
    write_json(args.out, out)
    print("wrote %s (logs in %s)" % (args.out, run_dir))
    if missed:
        print("bench/rtf: goals missed: " + "; ".join(missed))
        return 1
    return 0
