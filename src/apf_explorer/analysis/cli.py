"""``rosrun apf_explorer analyze_bag BAG [BAG2] [--out DIR]``: the mission analysis of
report chapter 8 from one bag (or two: e.g. imu versus passive odometry, Fig. 8).

Runs without ROS (rosbags + matplotlib): ``python3 -m apf_explorer.analysis.cli``.
Writes the figures (PNG), report.md and analysis.json into DIR (default: the first
bag's folder, i.e. the mission's run folder) and prints what it wrote. Bad input
(a file that is not a bag, a bad world or map file) is one line on stderr, exit 2.
"""
import argparse
import os
import sys
import time

from apf_explorer.errors import UserError, run_main
from apf_explorer.package import PackageNotFound, package_path

PROG = "analyze_bag"


def default_world():
    """worlds/rooms.world of the package (:func:`package_path`), else ''."""
    try:
        path = os.path.join(package_path(), "worlds", "rooms.world")
    except PackageNotFound:
        return ""
    return path if os.path.exists(path) else ""


def parse_args(argv):
    p = argparse.ArgumentParser(prog=PROG, description=(
        "Analyse mission bags as the technical report's chapter 8: paths, odometry "
        "error, yaw, wheel speeds, tracking error, map, topic rates -> PNGs + report.md."))
    p.add_argument("bags", nargs="+", metavar="BAG",
                   help="ROS 1 bag(s); with two, their odometry errors share Fig. 8")
    p.add_argument("--out", metavar="DIR",
                   help="output folder (default: the first bag's folder)")
    p.add_argument("--world", metavar="SDF", default=None,
                   help="world drawn under the path (default worlds/rooms.world; "
                        "'none' for no world)")
    p.add_argument("--map", metavar="YAML", default=None,
                   help="map_server map YAML for Fig. 16 (default: a NAME.yaml in the "
                        "bag's folder, else the last /map in the bag)")
    p.add_argument("--labels", nargs="+", metavar="LABEL",
                   help="one label per bag (default: the bag's file name)")
    p.add_argument("--align", choices=("none", "start"), default="none",
                   help="none: odom frame = world frame (robot spawned at the origin); "
                        "start: move the odometry onto the ground truth at its first sample")
    p.add_argument("--left-joint", default="left_wheel_hinge",
                   help="left wheel joint name in /joint_states (default %(default)s)")
    p.add_argument("--right-joint", default="right_wheel_hinge",
                   help="right wheel joint name in /joint_states (default %(default)s)")
    args = p.parse_args(argv)
    if len(args.bags) > 2:
        p.error("at most two bags (got %d)" % len(args.bags))
    if args.labels is not None and len(args.labels) != len(args.bags):
        p.error("--labels needs one label per bag (%d bags, %d labels)"
                % (len(args.bags), len(args.labels)))
    return args


def labels_for(paths, given=None):
    """``given``, or the bags' file names; equal names get their folder's name prepended."""
    if given:
        return list(given)
    names = [os.path.splitext(os.path.basename(p))[0] for p in paths]
    if len(set(names)) < len(names):
        names = ["%s/%s" % (os.path.basename(os.path.dirname(os.path.abspath(p))), n)
                 for p, n in zip(paths, names)]
    return names


def load_world_shapes(world):
    """(footprints, markers, note, map_scores.TrueWorld or None) of an SDF world; '' /
    'none' gives no world."""
    if not world or world.lower() == "none":
        return (), (), "no world drawn under the path", None
    from apf_explorer.analysis.map_scores import TrueWorld
    from apf_explorer.worlds.derived import aruco_markers, footprints_2d
    from apf_explorer.worlds.sdf_reader import load_world
    loaded = load_world(world)           # WorldError is a one-line UserError
    return (footprints_2d(loaded), aruco_markers(loaded), "world: %s" % world,
            TrueWorld(loaded))


def analyse(bags, out=None, world=None, map_yaml=None, labels=None, align="none",
            left_joint="left_wheel_hinge", right_joint="right_wheel_hinge"):
    """The whole analysis; returns (report path, figure paths, [RunAnalysis])."""
    from apf_explorer.analysis.report import analyse_run, write_report
    if map_yaml is not None and not os.path.isfile(map_yaml):
        raise UserError("--map %s: no such file (expected a map_server NAME.yaml)" % map_yaml)
    footprints, markers, world_note, truth = load_world_shapes(default_world() if world is None
                                                        else world)
    names = labels_for(bags, labels)
    runs = [analyse_run(path, label, align, left_joint, right_joint)
            for path, label in zip(bags, names)]
    out_dir = out or os.path.dirname(os.path.abspath(bags[0]))
    try:
        report, figures = write_report(runs, out_dir, footprints, markers, map_yaml, world_note,
                                       truth)
    except OSError as err:
        raise UserError("--out %s: cannot write there (%s)" % (out_dir, err.strerror or err)) \
            from None
    return report, figures, runs


def strip_ros_args(argv):
    """argv without the ``__name:=...``-style arguments roslaunch appends."""
    return [a for a in argv if not (a.startswith("__") and ":=" in a)]


def run(argv):
    """Parse ``argv``, analyse, print what was written; returns the exit status."""
    args = parse_args(strip_ros_args(argv))
    started = time.monotonic()
    report, figures, runs = analyse(args.bags, args.out, args.world, args.map, args.labels,
                                    args.align, args.left_joint, args.right_joint)
    for r in runs:
        err = r.odom_error.stats if r.odom_error is not None else None
        print("%s: %.1f s simulated, path %s m, odometry error mean %s / max %s m%s"
              % (r.label, r.bag.duration,
                 "-" if r.path_length_truth is None else "%.2f" % r.path_length_truth,
                 "-" if err is None else "%.3f" % err.mean,
                 "-" if err is None else "%.3f" % err.max,
                 "" if not r.missing else "; missing: " + ", ".join(r.missing)))
    for path in figures:
        print("wrote %s" % path)
    print("wrote %s" % os.path.join(os.path.dirname(report), "analysis.json"))
    print("wrote %s (%.1f s)" % (report, time.monotonic() - started))
    return 0


def main(argv=None):
    """Entry point of nodes/analyze_bag: one-line errors, exit status 2."""
    run_main(lambda: run(sys.argv[1:] if argv is None else argv), PROG)


if __name__ == "__main__":
    main()
