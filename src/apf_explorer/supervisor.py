"""The mission supervisor (node `mission_supervisor`, required in launch/mission.launch).

It owns the run folder of a mission and what happens around the navigation node:

- creates the run folder (``~run_dir``; empty: ``runs/<date-time>/`` in the package,
  or ``~/.ros/apf_explorer/runs/<date-time>/`` where the package is not writable);
- records a bag there with Debian's ``rosbag record`` when ``~record`` is true, the
  topics from config/record.yaml (plus its ``images`` with ``~record_images`` and its
  ``tf`` with ``~record_tf``);
- shows one progress line while the mission runs (state, room, simulated time,
  real-time factor, distance driven by odometry), refreshed in place on a terminal;
- when the navigation node publishes its result (``mission/result``, latched JSON, the
  record of :mod:`apf_explorer.navigation.result`, checked against its schema; the
  ``mission/status`` line is only shown, never parsed) or disappears without one (then
  its result file, else the outcome is ``aborted``), saves the map with
  map_saver, stops the recorder, writes ``result.json``, runs the bag analysis
  (``report.md`` and figures) and prints a summary table and the paths it wrote;
- exits 0 when the mission ended ``found`` or ``not_found``, 1 otherwise, which ends
  the launch (roslaunch itself exits 0 either way: wrappers read ``result.json``).

Every node of the mission is watched (issue 15): once the mission has started, the nodes
of ``~watch_nodes`` that are running then (a node not started, e.g. the mapping with
mapping:=false, is not watched) are checked every ``~node_check_period`` wall seconds
(registered with the master and their process answering, :class:`NodeWatch`); when one
has died the mission ends ``aborted``, the reason and ``failed_node`` naming it.

Bad input (a marker id, a world file or a parameter a node refuses): the node prints
one line and exits 2, leaving the line on the parameter server
(:func:`apf_explorer.errors.report_node_error`); the supervisor picks it up within a
second (also after roslaunch shut everything down because the simulator, a required
node, died) and ends the mission ``aborted`` with that line as the reason. A mission
that never started (no status from the navigation node yet, or simulated time still 0:
the simulator did not get going) leaves only ``result.json``
in the run folder (``outcome: aborted``, ``reason``, ``mission_started: false``): no
bag, map or report, and instead of the summary table one line. Every run folder the
supervisor creates therefore ends with a result.json saying what happened; a launch
that ends before the supervisor got going leaves no run folder at all.
"""
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time

from apf_explorer import terminal
from apf_explorer.interfaces import Interface, publishes, subscribes
from apf_explorer.jsonio import read_json, write_json
from apf_explorer.package import package_path
from apf_explorer.paramschema import Param, Schema

PKG_DIR = package_path()
NAV_NODE = "/mobile_navigation_node"
OK_OUTCOMES = ("found", "not_found")
NOT_STARTED = "starting"   # the status until the navigation node publishes its first one


def default_run_dir(now=None):
    """runs/<date-time> in the package if writable, else under ~/.ros/apf_explorer."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(now))
    base = os.path.join(PKG_DIR, "runs")
    try:
        os.makedirs(base, exist_ok=True)
        if os.access(base, os.W_OK):
            return os.path.join(base, stamp)
    except OSError:
        pass
    return os.path.join(os.path.expanduser("~/.ros/apf_explorer/runs"), stamp)


def checked_record_topics(path, images=False, tf=False):
    """config/record.yaml's topics (apf_explorer.analysis.bag.record_topics), checked."""
    from apf_explorer.analysis.bag import record_topics
    from apf_explorer.errors import UserError
    try:
        topics = record_topics(path, images, tf)
    except (OSError, ValueError) as err:
        raise UserError("%s: cannot read the topic list: %s" % (path, err))
    if not topics or not all(isinstance(t, str) and t.startswith("/") for t in topics):
        raise UserError("%s: expected a 'topics' list of absolute topic names" % path)
    return topics


RECORDER = "mission_recorder"   # node name of the rosbag record the supervisor starts


def checked_record_rates(path, topics):
    """config/record.yaml's ``rates`` for the recorded ``topics`` (the others' entries
    are dropped), checked."""
    from apf_explorer.analysis.bag import record_rates
    from apf_explorer.errors import UserError
    try:
        rates = record_rates(path)
    except (OSError, ValueError) as err:
        raise UserError("%s: %s" % (path, err))
    return {t: r for t, r in rates.items() if t in topics}


def summary_table(result, width=None):
    """Lines of the end-of-mission summary, at most ``width`` columns (the terminal's
    when None): long values wrap inside their cell, none is cut (apf_explorer.terminal)."""
    rows = [("outcome", result.get("outcome")), ("reason", result.get("reason")),
            ("target id", result.get("target_id")),
            ("found in room", result.get("found_in_room")),
            ("rooms visited", ", ".join(map(str, result.get("rooms_visited") or [])) or "-"),
            ("simulated time [s]", result.get("sim_time_s")),
            ("wall time [s]", result.get("wall_time_s")),
            ("path length (odometry) [m]", result.get("path_length_m")),
            ("local minima", result.get("local_minima")),
            ("contacts", result.get("contacts"))]
    return terminal.table(rows, width)


#: the nodes of launch/mission.launch besides the navigation (watched on its own) and
#: this one; config/supervisor.yaml's watch_nodes
DEFAULT_WATCH_NODES = ("/sim", "/odometry", "/aruco_marker_publisher", "/slam_gmapping",
                       "/robot_state_publisher", "/path_publisher")


class NodeWatch:
    """Which node of the mission died, without ROS: ``alive(name)`` says whether a node
    is registered and its process answers (apf_explorer.faults.graph.node_alive)."""

    def __init__(self, names, alive):
        self.names = tuple(names)
        self._alive = alive
        self.watched = None           # the names running at start(), None before it
        self.not_running = ()

    def start(self):
        """Take the nodes running now as the mission's; returns (watched, not running)."""
        up = [n for n in self.names if self._alive(n)]
        self.watched = tuple(up)
        self.not_running = tuple(n for n in self.names if n not in up)
        return self.watched, self.not_running

    def dead(self):
        """The first watched node that is no longer alive, or None."""
        for name in self.watched or ():
            if not self._alive(name):
                return name
        return None


SCHEMA = Schema('mission_supervisor', 'config/supervisor.yaml', [
    Param('run_dir', '', str, '', "the run folder; \"\" = runs/<date-time>/ in the package "
          "(or ~/.ros/apf_explorer/runs/ where it is not writable) (launch arg)",
          in_yaml=False),
    Param('record', False, bool, '', "record a bag with rosbag record (launch arg)",
          in_yaml=False),
    Param('record_images', False, bool, '', "also record config/record.yaml's images "
          "(launch arg)", in_yaml=False),
    Param('record_tf', False, bool, '', "also record config/record.yaml's tf (launch arg)",
          in_yaml=False),
    Param('record_clock_topic', '', str, '', "the recorder's receive times at this clock's "
          "resolution; \"\" = /clock"),
    Param('record_full_rate', False, bool, '', "record every message of the high-rate "
          "topics, not at record.yaml's rates (launch arg)", in_yaml=False),
    Param('odom_rate', 10.0, float, 'Hz sim', "/odom as asked of the odometry for the "
          "distance driven", minimum=0.0),
    Param('record_config', '', str, '', "the topics to record; \"\" = the package's "
          "config/record.yaml (set by the launch file)", in_yaml=False),
    Param('analyze', True, bool, '', "analyse the recorded bag at the end (report.md and "
          "figures)"),
    Param('bag', '', str, '', "the bag's path; \"\" = mission.bag in the run folder (launch "
          "arg)", in_yaml=False),
    Param('save_map', True, bool, '', "save the map with map_saver at the end (launch arg "
          "mapping)", in_yaml=False),
    Param('progress_period', 0.5, float, 's wall', "the terminal's progress line is "
          "refreshed this often", above=0),
    Param('startup_timeout', 120.0, float, 's wall', "the mission must have started "
          "(simulated time running, a navigation status) within this long, else it ends "
          "aborted", above=0),
    Param('watch_nodes', list(DEFAULT_WATCH_NODES), list, '', "the nodes watched once the "
          "mission has started (global names); one that dies ends the mission aborted"),
    Param('node_check_period', 1.0, float, 's wall', "how often the watched nodes are "
          "checked", above=0),
], doc="The mission's run folder, recorder, progress line, node watch and result "
       "(`apf_explorer.supervisor`).")


INTERFACE = Interface('mission_supervisor', [
    subscribes('mission/status', 'std_msgs/String', "shown on the progress line"),
    subscribes('mission/result', 'std_msgs/String', "the outcome, checked against its "
               "schema"),
    subscribes('odom', 'nav_msgs/Odometry', "the distance driven (position read from the "
               "bytes; asks for {odom_rate})"),
    subscribes('sim/real_time_factor', 'std_msgs/Float64', "for the progress line"),
    subscribes('sim/contacts', 'std_msgs/UInt32', "for the result"),
    publishes('/mission/record_rates', 'std_msgs/String', "latched JSON {topic: Hz}: the "
              "rates the recorder took its thinned topics at (in the bag; the report "
              "compares with them)", rate='once', when='`record:=true`'),
])


@SCHEMA.document
class Supervisor:
    """See the module docstring."""

    def __init__(self):
        import rospy
        from std_msgs.msg import Float64, String, UInt32
        from apf_explorer import params as P
        self.rospy = rospy
        cfg = SCHEMA.read(rospy.get_param)
        self.run_dir = os.path.abspath(os.path.expanduser(
            cfg.run_dir.strip() or default_run_dir()))
        self.record = cfg.record
        self.record_images = cfg.record_images
        self.record_tf = cfg.record_tf
        # the recorder's receive times are simulated time at its clock's resolution:
        # /clock (100 Hz) unless this names another clock topic
        self.record_clock = cfg.record_clock_topic.strip()
        # the recorder takes the high-rate topics at record.yaml's ``rates`` (their
        # publishers thin its connections, apf_explorer.simrate); true: every message
        self.record_full_rate = cfg.record_full_rate
        # /odom for the distance driven, asked of the odometry at this rate (0: all)
        self.odom_rate = cfg.odom_rate
        self.record_config = (cfg.record_config.strip()
                              or os.path.join(PKG_DIR, "config", "record.yaml"))
        self.analyze = cfg.analyze
        self.bag_path = cfg.bag.strip()
        self.save_map = cfg.save_map
        self.progress_period = cfg.progress_period
        self.startup_timeout = cfg.startup_timeout
        watch = cfg.watch_nodes
        if not all(isinstance(n, str) and n.startswith("/") for n in watch):
            raise P.ParamError("parameter ~watch_nodes=%r: expected a list of global node "
                               "names (e.g. /odometry)" % (watch,))
        self.node_check_period = cfg.node_check_period
        self.nodes = NodeWatch([n for n in watch if n != NAV_NODE], self._node_alive)
        topics = (checked_record_topics(self.record_config, self.record_images, self.record_tf)
                  if self.record else [])
        rates = ({} if self.record_full_rate or not topics
                 else checked_record_rates(self.record_config, topics))
        from apf_explorer.errors import UserError, launched_node_name
        try:
            os.makedirs(self.run_dir, exist_ok=True)
        except OSError as err:
            raise UserError("parameter ~run_dir=%r: cannot create the run folder: %s"
                            % (self.run_dir, err.strerror or err))
        # errors of the nodes of this launch (roslaunch is the parent), else since now
        self._launch_pid = os.getppid() if launched_node_name() else None
        self._start_wall = time.time()
        self.node_error = None        # the first error a node of this launch left
        rospy.set_param("/mission/run_dir", self.run_dir)
        self.tty = sys.stdout.isatty()
        self._lock = threading.Lock()
        self.status = NOT_STARTED
        self.result = None
        self.rtf = float("nan")
        self.contacts = 0
        self.distance = 0.0
        self._last_xy = None
        self.bag = None
        self._recorder = None
        if topics:
            self.bag = os.path.abspath(os.path.expanduser(self.bag_path)) if self.bag_path \
                else os.path.join(self.run_dir, "mission.bag")
            os.makedirs(os.path.dirname(self.bag), exist_ok=True)
            from apf_explorer.analysis.bag import RECORD_RATES_TOPIC
            from apf_explorer.simrate import request_rates
            # set before the recorder connects: its publishers read it then
            request_rates(rates, node="/" + RECORDER, replace=True)
            # what the bag holds, in the bag (the analysis compares with these rates)
            self._p_rates = rospy.Publisher(RECORD_RATES_TOPIC, String, queue_size=1,
                                            latch=True)
            self._p_rates.publish(String(json.dumps(rates, sort_keys=True)))
            if RECORD_RATES_TOPIC not in topics:
                topics = topics + [RECORD_RATES_TOPIC]
            self._recorder = subprocess.Popen(
                ["rosbag", "record", "--quiet", "-O", self.bag, "__name:=" + RECORDER] + topics
                + (["/clock:=" + self.record_clock] if self.record_clock else []),
                stdout=subprocess.DEVNULL, stderr=open(os.path.join(self.run_dir, "rosbag.log"), "wb"),
                stdin=subprocess.DEVNULL, start_new_session=True)
        rospy.Subscriber("mission/status", String, self._on_status, queue_size=10)
        rospy.Subscriber("mission/result", String, self._on_result, queue_size=1)
        # /odom at 200 Hz for the distance driven: only its position is read, from the
        # bytes (apf_explorer.rawmsg), the message is not deserialised whole
        if self.odom_rate > 0:
            from apf_explorer.simrate import request_rates
            request_rates({rospy.resolve_name("odom"): self.odom_rate})
        rospy.Subscriber("odom", rospy.AnyMsg, self._on_odom, queue_size=50)
        rospy.Subscriber("sim/real_time_factor", Float64, self._on_rtf, queue_size=2)
        rospy.Subscriber("sim/contacts", UInt32, self._on_contacts, queue_size=2)
        self._line("run folder %s%s" % (self.run_dir, ", recording %d topics" % len(topics)
                                         if topics else ""), final=True)

    @property
    def started(self):
        """Whether the navigation node has published a status (it does once it has its
        parameters and the target id)."""
        return self.status != NOT_STARTED

    def mission_started(self):
        """The navigation node is up and simulated time runs (the simulator loaded its
        world): what happens from here on is a mission, with a map, bag and report."""
        return self.started and self.rospy.get_time() > 0.0

    # -- callbacks ------------------------------------------------------------------------
    def _on_status(self, msg):
        with self._lock:
            self.status = msg.data

    def _on_result(self, msg):
        from apf_explorer.navigation import result as mission_result
        try:
            result = mission_result.parse(msg.data)
        except mission_result.ResultError as err:
            self.rospy.logwarn("mission_supervisor: %s: %r" % (err, msg.data[:80]))
            return
        with self._lock:
            self.result = result

    def _on_odom(self, raw):
        from apf_explorer import rawmsg
        try:
            x, y, _ = rawmsg.read_odometry(raw._buff, twist=False).position
        except rawmsg.RawMessageError:
            return                    # the navigation node reports bad odometry
        with self._lock:
            if self._last_xy is not None:
                step = math.hypot(x - self._last_xy[0], y - self._last_xy[1])
                if step < 1.0:        # a reset jumps back to the start: not driving
                    self.distance += step
            self._last_xy = (x, y)

    def _on_rtf(self, msg):
        self.rtf = msg.data

    def _on_contacts(self, msg):
        self.contacts = msg.data

    # -- progress -------------------------------------------------------------------------
    def _line(self, text, final=False):
        # a line in place only replaces the previous one in place: not another node's
        # line or prompt (the navigation node may be asking for the marker id)
        if self.tty and not final:
            sys.stdout.write("\r\033[K" + text)
            self._in_place = True
        elif self.tty and getattr(self, "_in_place", False):
            sys.stdout.write("\r\033[K" + text + "\n")
            self._in_place = False
        else:
            sys.stdout.write(text + "\n")
        sys.stdout.flush()

    def _progress(self):
        """The progress line: on a terminal fitted to its width (the status shortened,
        the figures kept), else whole (a plain line in a log)."""
        with self._lock:
            status, dist = self.status, self.distance
        figures = "t=%7.1f s  RTF %4.2f  driven %6.1f m  contacts %d" % (
            self.rospy.get_time(), self.rtf, dist, self.contacts)
        if self.tty:
            return terminal.progress_line("[mission] " + status, figures,
                                          terminal.terminal_width())
        return "[mission] %s  %s" % (status, figures)

    def _check_node_errors(self):
        """The first error a node of this launch left on the parameter server, or None."""
        from apf_explorer.errors import node_errors
        if self.node_error is None:
            errors = [e for e in node_errors(self._launch_pid, caller_id=self.rospy.get_name())
                      if e.get("node") != self.rospy.get_name() and
                      (self._launch_pid is not None or e.get("time", 0) >= self._start_wall)]
            if errors:
                self.node_error = errors[0]
        return self.node_error

    def _navigation_alive(self):
        """Registered with the master (lookupNode) and its process answering (a killed
        process stays registered): two small calls a second, not the master's whole
        system state."""
        return self._node_alive(NAV_NODE)

    def _node_alive(self, name):
        from apf_explorer.faults.graph import node_alive
        try:
            return node_alive(name, "/mission_supervisor")
        except Exception:  # noqa: BLE001 - master gone: the launch is ending
            return False

    def _check_nodes(self):
        """The name of a watched node that died, or None; starts watching once the
        mission has started."""
        if self.nodes.watched is None:
            if not self.mission_started():
                return None
            watched, missing = self.nodes.start()
            self._line("watching nodes %s%s" % (", ".join(watched) or "-",
                                                "; not running: %s" % ", ".join(missing)
                                                if missing else ""), final=True)
            return None
        return self.nodes.dead()

    # -- main ---------------------------------------------------------------------------------
    def run(self):
        rospy = self.rospy
        start = time.monotonic()
        seen_nav = False
        last_print = 0.0
        last_plain = 0.0
        reason = None
        died = None
        last_nodes = 0.0
        while not rospy.is_shutdown():
            time.sleep(0.1)
            with self._lock:
                result = self.result
            if result is not None:
                break
            now = time.monotonic()
            if now - last_print >= 1.0:
                if self._check_node_errors() is not None:
                    break
                alive = self._navigation_alive()
                seen_nav = seen_nav or alive
                if seen_nav and not alive:
                    time.sleep(1.0)            # a result published just before exiting
                    with self._lock:
                        result = self.result
                    if result is None:
                        reason = "the navigation node ended without a result"
                    break
                if not seen_nav and now - start > self.startup_timeout:
                    reason = "the navigation node did not start within %.0f s" % self.startup_timeout
                    break
                last_print = now
            if now - last_nodes >= self.node_check_period:
                last_nodes = now
                died = self._check_nodes()
                if died is not None:
                    time.sleep(1.0)            # a node error or result on its way
                    with self._lock:
                        result = self.result
                    break
            if self.tty:    # in place, once the navigation node is past its prompt
                if self.started and now - last_plain >= self.progress_period:
                    self._line(self._progress())
                    last_plain = now
            elif now - last_plain >= 10.0:
                self._line(self._progress())
                last_plain = now
        if result is None:
            # after a shutdown too: roslaunch ends everything when the simulator dies
            error = self._check_node_errors()
            if error is not None:
                result = self._result_from_error(error)
            elif died is not None:
                result = {"outcome": "aborted",
                          "reason": "node %s died (its process is gone): mission aborted "
                                    "by the supervisor" % died,
                          "failed_node": died, "sim_time_s": round(rospy.get_time(), 3)}
            else:
                result = self._result_from_navigation(reason)
        return self.finish(result)

    def _result_from_error(self, error):
        """``aborted`` with a node's one-line error as the reason."""
        return {"outcome": "aborted", "reason": error["message"],
                "failed_node": error.get("node"),
                "sim_time_s": round(self.rospy.get_time(), 3)}

    def _result_from_navigation(self, reason):
        """No result on mission/result: the navigation node's result file in the run
        folder (the same record), else ``aborted``. The status line is for people: its
        text is quoted in the reason, never read for the outcome."""
        if not self.mission_started():
            return {"outcome": "aborted",
                    "reason": reason or "shut down before the mission started",
                    "sim_time_s": round(self.rospy.get_time(), 3)}
        from apf_explorer.navigation import result as mission_result
        path = os.path.join(self.run_dir, "navigation_result.json")
        result = read_json(path)
        if result is not None:
            try:
                return mission_result.check(result)
            except mission_result.ResultError as err:
                reason = "%s: %s" % (path, err)
        with self._lock:
            status = self.status
        return {"outcome": "aborted",
                "reason": "%s (no result record; last status: %s)"
                          % (reason or "shut down before the mission ended", status),
                "sim_time_s": round(self.rospy.get_time(), 3)}

    def finish(self, result):
        result = dict(result)
        result["contacts"] = self.contacts
        result["run_dir"] = self.run_dir
        if not self.mission_started():
            return self._finish_unstarted(result)
        self._line(self._progress(), final=True)
        written = []
        # roslaunch is ending everything (Ctrl-C, a required node died): the mapping node
        # goes at the same time and this node gets SIGTERM 15 s after SIGINT, so only
        # what the result needs: the bag closed, result.json
        interrupted = self.rospy.is_shutdown()
        if self.save_map and interrupted:
            self._line("map not saved: the launch is shutting down", final=True)
        elif self.save_map:
            map_base = os.path.join(self.run_dir, "map")
            saver = subprocess.run(["rosrun", "apf_explorer", "map_saver", "-f", map_base,
                                    "--timeout", "10"], capture_output=True, text=True)
            if saver.returncode == 0:
                written += [map_base + ext for ext in (".pgm", ".yaml", ".png")]
            else:
                self._line("map not saved: %s" % (saver.stderr.strip().splitlines() or ["?"])[-1],
                           final=True)
        if self._recorder is not None:
            self._stop_recorder(close_timeout=8.0 if interrupted else 60.0)
            if os.path.exists(self.bag):
                written.append(self.bag)
                result["bag"] = self.bag
        path = self._write_result(result)
        written.insert(0, path)
        if self.analyze and result.get("bag") and interrupted:
            self._line("not analysed (shutting down); later: rosrun apf_explorer analyze_bag "
                       "%s --out %s" % (result["bag"], self.run_dir), final=True)
        elif self.analyze and result.get("bag"):
            report = subprocess.run(["rosrun", "apf_explorer", "analyze_bag", result["bag"],
                                     "--out", self.run_dir], capture_output=True, text=True)
            if report.returncode == 0:
                written.append(os.path.join(self.run_dir, "report.md"))
            else:
                self._line("analysis failed: %s" % (report.stderr.strip().splitlines() or ["?"])[-1],
                           final=True)
        for line in summary_table(result):
            self._line(line, final=True)
        for item in written:
            self._line("wrote %s" % item, final=True)
        return 0 if result.get("outcome") in OK_OUTCOMES else 1

    def _finish_unstarted(self, result):
        """A mission that never started: result.json only (no bag, map or report), one line."""
        result["mission_started"] = False
        if self._recorder is not None:
            self._stop_recorder(close_timeout=5.0)   # it may not have opened the bag yet
            for path in (self.bag, self.bag + ".active"):
                if os.path.exists(path):
                    os.remove(path)
            log = os.path.join(self.run_dir, "rosbag.log")
            if os.path.exists(log) and os.path.getsize(log) == 0:
                os.remove(log)
        path = self._write_result(result)
        self._line("mission aborted before it started: %s (wrote %s)"
                   % (result.get("reason"), path), final=True)
        return 1

    def _write_result(self, result):
        return write_json(os.path.join(self.run_dir, "result.json"), result)

    def _stop_recorder(self, close_timeout=60.0):
        """SIGINT so rosbag closes the bag (renames .bag.active), then wait."""
        proc = self._recorder
        self._recorder = None
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(5)
        # `rosbag record` is a wrapper: its C++ recorder may still be closing the bag
        # (renaming mission.bag.active) after the wrapper has exited
        deadline = time.monotonic() + close_timeout
        while time.monotonic() < deadline and (
                os.path.exists(self.bag + ".active") or not os.path.exists(self.bag)):
            time.sleep(0.2)

    def close(self):
        if self._recorder is not None:
            self._stop_recorder()


def main():
    from apf_explorer.errors import run_main

    def _main():
        import rospy
        from apf_explorer import rosguard
        rosguard.install()      # before init_node: see apf_explorer.rosguard
        rospy.init_node("mission_supervisor")
        sup = Supervisor()
        try:
            return sup.run()
        finally:
            sup.close()
    run_main(_main, "mission_supervisor")
