"""``rosrun apf_explorer map_saver [-f NAME] [--occ 65] [--free 25] [--timeout 30]``.

map_server's ``map_saver`` (report chapter 7: "When the navigation is completed the grid
map could be saved through the map_server package"): subscribes ``map``, takes the first
nav_msgs/OccupancyGrid it receives (the latched one, if any), writes NAME.pgm and
NAME.yaml byte for byte as map_saver does, plus NAME.png, and exits 0. The file
formats are in :mod:`apf_explorer.mapping.mapfile`.

Arguments as map_saver's: ``-h`` prints the usage (exit 0); ``-f NAME`` (default
``map``; the YAML's ``image:`` is ``NAME.pgm`` as given, so give an absolute NAME or
run in the target folder if the YAML must load from elsewhere - map_saver's own rule);
``--occ N`` (1..100) and ``--free N`` (0..100) with occ > free; ROS remapping arguments
(``map:=/other_map``). Unknown or malformed arguments print the usage and exit 1.
Added here: ``--timeout SECONDS`` (wall clock, default 30; map_saver waits forever):
if no map arrives in time, one line naming the resolved topic and exit 2.
"""
import os
import sys
import time

from apf_explorer.errors import UserError, run_main
from apf_explorer.geometry import quaternion_yaw
from apf_explorer.interfaces import Interface, subscribes
from apf_explorer.mapping import mapfile

PROG = 'map_saver'
USAGE = ("Usage: \n"
         "  map_saver -h\n"
         "  map_saver [--occ <threshold_occupied>] [--free <threshold_free>] [-f <mapname>] "
         "[--timeout <seconds>] [ROS remapping args]")
DEFAULT_TIMEOUT = 30.0   # [s] wall clock
INTERFACE = Interface(PROG, [
    subscribes('map', 'nav_msgs/OccupancyGrid', "the first map received is saved (the "
               "latched one, if any)"),
], doc="Run by hand, or by the mission supervisor at the end of a mission (`save_map`).")


class UsageError(Exception):
    """Bad command line: print the usage, exit 1 (map_saver's behaviour)."""


def _integer(text, name, low, high):
    try:
        value = int(text)
    except ValueError:
        raise UsageError("%s: expected an integer, got %r" % (name, text)) from None
    if not low <= value <= high:
        raise UsageError("%s must be between %d and %d, got %d" % (name, low, high, value))
    return value


def parse_args(argv):
    """argv without the program name and without ROS remappings -> dict, or None for -h.

    Raises UsageError for anything map_saver would refuse (and a bad --timeout).
    """
    opts = {'name': 'map', 'occ': mapfile.DEFAULT_OCC, 'free': mapfile.DEFAULT_FREE,
            'timeout': DEFAULT_TIMEOUT}
    i = 0
    while i < len(argv):
        arg = argv[i]
        if arg == '-h':
            return None
        if arg in ('-f', '--occ', '--free', '--timeout'):
            if i + 1 >= len(argv):
                raise UsageError("%s needs a value" % arg)
            value = argv[i + 1]
            i += 2
            if arg == '-f':
                if not value:
                    raise UsageError("-f needs a non-empty map name")
                opts['name'] = value
            elif arg == '--occ':
                opts['occ'] = _integer(value, 'threshold_occupied (--occ)', 1, 100)
            elif arg == '--free':
                opts['free'] = _integer(value, 'threshold_free (--free)', 0, 100)
            else:
                try:
                    opts['timeout'] = float(value)
                except ValueError:
                    raise UsageError("--timeout: expected seconds, got %r" % value) from None
                if not opts['timeout'] > 0:
                    raise UsageError("--timeout: expected a positive number of seconds")
            continue
        raise UsageError("unknown argument %r" % arg)
    if opts['occ'] <= opts['free']:
        raise UsageError("threshold_free (%d) must be smaller than threshold_occupied (%d)"
                         % (opts['free'], opts['occ']))
    return opts


def save_occupancy_grid(msg, name, occ, free):
    """Write the three files for a nav_msgs/OccupancyGrid; returns their paths."""
    info = msg.info
    q = info.origin.orientation
    yaw = quaternion_yaw((q.x, q.y, q.z, q.w))
    return mapfile.save_map(name, msg.data, info.width, info.height, info.resolution,
                            info.origin.position.x, info.origin.position.y, yaw, occ, free)


def wait_and_save(opts, log=print):
    """Subscribe ``map``, wait up to opts['timeout'] s (wall) for one map, save it."""
    import threading

    import rospy
    from nav_msgs.msg import OccupancyGrid

    got = []
    event = threading.Event()

    def callback(msg):
        if not got:
            got.append(msg)
            event.set()

    topic = rospy.resolve_name('map')
    sub = rospy.Subscriber('map', OccupancyGrid, callback, queue_size=1)
    log("map_saver: waiting for the map on %s" % topic)
    deadline = time.monotonic() + opts['timeout']
    while not event.is_set() and not rospy.is_shutdown():
        if time.monotonic() > deadline:
            sub.unregister()
            raise UserError("no map received on %s within %.0f s (is slam_gmapping running and "
                            "publishing it?)" % (topic, opts['timeout']))
        event.wait(0.05)
    sub.unregister()
    if not got:
        raise UserError("interrupted before a map arrived on %s" % topic)
    msg = got[0]
    log("map_saver: received a %d X %d map @ %.3f m/pix" % (msg.info.width, msg.info.height,
                                                            msg.info.resolution))
    try:
        paths = save_occupancy_grid(msg, opts['name'], opts['occ'], opts['free'])
    except OSError as err:
        raise UserError("cannot write the map files %s.*: %s"
                        % (opts['name'], err.strerror or err)) from None
    for path in paths:
        log("map_saver: wrote %s" % os.path.abspath(path))
    return 0


def main(argv=None):
    """Entry point of nodes/map_saver."""
    import rospy
    args = rospy.myargv(sys.argv if argv is None else argv)[1:]
    try:
        opts = parse_args(args)
    except UsageError as err:
        sys.stderr.write("map_saver: %s\n" % err)
        print(USAGE)
        sys.exit(1)
    if opts is None:
        print(USAGE)
        sys.exit(0)

    def run():
        from apf_explorer import rosguard
        rosguard.install()      # before init_node: see apf_explorer.rosguard
        rospy.init_node(PROG, anonymous=True, disable_signals=False)
        return wait_and_save(opts)

    run_main(run, PROG)
