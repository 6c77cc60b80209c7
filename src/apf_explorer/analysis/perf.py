"""CPU cost of the running stack per simulated second, from /proc (issue 8, bench/rtf).

The real-time factor of the whole stack on a shared 2-core machine depends on what the
other users do; the CPU each node spends per simulated second does not (much), so it
is the figure to compare before and after a change. This module

- parses ``/proc/<pid>/stat`` (:func:`parse_stat`: utime, stime, cutime, cstime in
  clock ticks; the command name may hold spaces and parentheses) and ``cmdline``;
- finds the node processes below some root processes (the roslaunch of the stack, the
  roscore): a process whose command line carries ``__name:=NAME`` is the node NAME
  (rosmaster, started without one, by its executable), and processes below a node
  without their own name are that node's children (the simulator's render process),
  listed as their own rows (:func:`discover`);
- turns two snapshots into a table of CPU seconds per simulated second, costliest
  first, with the total and each row's share (:func:`cost_table`, :func:`format_table`);
- names the machine (:func:`machine_info`: ``lscpu``'s model name, cores, load).

A process's own time is utime + stime; the time of its children that ended and were
waited for (cutime + cstime) is added to it, so a short-lived helper still counts.

:class:`StackRun` (needs ROS) starts launch/mission.launch on a private master and
follows simulated time from ``/clock`` (read raw: 8 bytes, nothing deserialised), so
the benchmarks can take snapshots at given simulated times.
"""
import os
import re
import subprocess
import time
from dataclasses import dataclass, field
from typing import List

CLK_TCK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100

# names for roscore's processes, which carry no __name:= (rosout does)
EXECUTABLE_NAMES = {"rosmaster": "rosmaster"}


@dataclass
class ProcStat:
    """The fields of /proc/<pid>/stat used here; times in seconds."""
    pid: int
    comm: str
    state: str
    ppid: int
    utime: float
    stime: float
    cutime: float
    cstime: float
    starttime: int          # [clock ticks after boot]: tells a reused pid apart

    @property
    def cpu(self):
        """Own CPU time plus that of ended, waited-for children [s]."""
        return self.utime + self.stime + self.cutime + self.cstime


def parse_stat(text, clk_tck=CLK_TCK):
    """A :class:`ProcStat` from the text of /proc/<pid>/stat (see proc(5))."""
    open_, close = text.index("("), text.rindex(")")
    pid = int(text[:open_].strip())
    comm = text[open_ + 1:close]
    rest = text[close + 2:].split()
    # rest[0] is field 3 (state); utime is field 14, starttime field 22
    state, ppid = rest[0], int(rest[1])
    utime, stime, cutime, cstime = (int(v) / clk_tck for v in rest[11:15])
    return ProcStat(pid, comm, state, ppid, utime, stime, cutime, cstime, int(rest[19]))


@dataclass
class Proc:
    stat: ProcStat
    cmdline: List[str]

    @property
    def pid(self):
        return self.stat.pid


def read_proc(pid, root="/proc"):
    """:class:`Proc` of ``pid``, or None if it is gone (or is a zombie without cmdline)."""
    try:
        with open(os.path.join(root, str(pid), "stat")) as fh:
            stat = parse_stat(fh.read())
        with open(os.path.join(root, str(pid), "cmdline"), "rb") as fh:
            raw = fh.read()
    except (OSError, ValueError, IndexError):
        return None
    return Proc(stat, [a.decode("utf-8", "replace") for a in raw.split(b"\0") if a])


def read_all(root="/proc"):
    """{pid: Proc} of every process visible in ``root``."""
    out = {}
    try:
        names = os.listdir(root)
    except OSError:
        return out
    for name in names:
        if name.isdigit():
            p = read_proc(int(name), root)
            if p is not None:
                out[p.pid] = p
    return out


def children_map(procs):
    """{ppid: [pid, ...]} of ``procs``."""
    kids = {}
    for p in procs.values():
        kids.setdefault(p.stat.ppid, []).append(p.pid)
    for v in kids.values():
        v.sort()
    return kids


def node_name(cmdline):
    """The ROS node name of a command line (``__name:=NAME``), rosmaster by its
    executable, else None."""
    for arg in cmdline:
        if arg.startswith("__name:="):
            return arg[len("__name:="):]
    for arg in cmdline[:2]:
        base = os.path.basename(arg)
        if base in EXECUTABLE_NAMES:
            return EXECUTABLE_NAMES[base]
    return None


def _child_label(proc):
    line = " ".join(proc.cmdline)
    if "multiprocessing" in line and "resource_tracker" in line:
        return "resource tracker"
    if "spawn_main" in line or "--multiprocessing-fork" in line:
        return "render child"
    return proc.stat.comm


@dataclass
class NodeProc:
    """A row of the cost table: a node's main process or one of its children."""
    label: str              # 'sim', 'sim: render child', 'rosmaster'
    node: str               # the node it belongs to
    pid: int
    starttime: int
    child: bool = False


def discover(procs, roots):
    """The node processes below the ``roots`` pids (and the roots themselves), as a list
    of :class:`NodeProc`: named processes are nodes; unnamed processes below a node are
    its children (labelled '<node>: <what>'); unnamed processes elsewhere (roslaunch,
    the roscore wrapper) are left out."""
    kids = children_map(procs)
    found = []

    def walk(pid, owner):
        proc = procs.get(pid)
        if proc is None:
            return
        name = node_name(proc.cmdline)
        if name is not None and (owner is None or name != owner):
            found.append(NodeProc(name, name, pid, proc.stat.starttime))
            owner = name
        elif owner is not None:
            found.append(NodeProc("%s: %s" % (owner, _child_label(proc)), owner, pid,
                                  proc.stat.starttime, child=True))
        for k in kids.get(pid, ()):
            walk(k, owner)

    for root in roots:
        walk(root, None)
    # a label used twice (two helpers of one node) gets the pid appended
    seen = {}
    for n in found:
        seen[n.label] = seen.get(n.label, 0) + 1
    for n in found:
        if seen[n.label] > 1:
            n.label = "%s (%d)" % (n.label, n.pid)
    return found


def snapshot(nodes, root="/proc"):
    """{label: cpu seconds} of the ``nodes`` now; a process that is gone or whose pid
    was reused reads None."""
    out = {}
    for n in nodes:
        p = read_proc(n.pid, root)
        out[n.label] = (p.stat.cpu if p is not None and p.stat.starttime == n.starttime
                        else None)
    return out


@dataclass
class CostRow:
    label: str
    node: str
    cpu: float              # [s CPU] in the window
    per_sim_s: float        # [s CPU / s sim]
    share: float            # of the total
    child: bool = False


@dataclass
class CostTable:
    rows: List[CostRow]
    total: float            # [s CPU / s sim], all rows
    sim_seconds: float
    wall_seconds: float
    missing: List[str] = field(default_factory=list)   # rows whose process ended

    @property
    def real_time_factor(self):
        return self.sim_seconds / self.wall_seconds if self.wall_seconds > 0 else None

    @property
    def costliest(self):
        return self.rows[0] if self.rows else None


def cost_table(nodes, before, after, sim_seconds, wall_seconds):
    """CPU per simulated second of each node row between two :func:`snapshot` s,
    costliest first."""
    if not sim_seconds > 0:
        raise ValueError("sim_seconds must be > 0")
    rows, missing = [], []
    for n in nodes:
        a, b = before.get(n.label), after.get(n.label)
        if a is None or b is None:
            missing.append(n.label)
            continue
        rows.append(CostRow(n.label, n.node, b - a, (b - a) / sim_seconds, 0.0, n.child))
    total = sum(r.per_sim_s for r in rows)
    for r in rows:
        r.share = r.per_sim_s / total if total > 0 else 0.0
    rows.sort(key=lambda r: (-r.per_sim_s, r.label))
    return CostTable(rows, total, sim_seconds, wall_seconds, missing)


def format_table(table, machine=None):
    """Lines of text: the cost table (costliest first, marked) and its totals."""
    lines = []
    if machine:
        lines.append("machine: %s, %d cores, load average %s" % (
            machine.get("model", "?"), machine.get("cores", 0),
            " ".join("%.2f" % v for v in machine.get("loadavg", ()))))
    rtf = table.real_time_factor
    lines.append("window: %.1f s simulated in %.1f s wall: real-time factor %s"
                 % (table.sim_seconds, table.wall_seconds,
                    "%.2f" % rtf if rtf is not None else "-"))
    width = max([len(r.label) for r in table.rows] + [len("node")])
    lines.append("%-*s  %14s  %7s" % (width + 2, "node", "CPU s / sim s", "share"))
    for i, r in enumerate(table.rows):
        mark = "* " if i == 0 else "  "
        lines.append("%s%-*s  %14.3f  %6.1f%%" % (mark, width, r.label, r.per_sim_s,
                                                  100.0 * r.share))
    lines.append("  %-*s  %14.3f  %6.1f%%" % (width, "total", table.total, 100.0))
    if table.rows:
        lines.append("(* costliest: %s; a total above %.0f cores' worth caps the real-time "
                     "factor at %.2f)" % (table.rows[0].label, os.cpu_count() or 1,
                                          (os.cpu_count() or 1) / table.total
                                          if table.total > 0 else float("inf")))
    for label in table.missing:
        lines.append("  %s: the process ended during the window (not counted)" % label)
    return lines


def table_json(table, machine=None, extra=None):
    out = {
        "sim_seconds": table.sim_seconds,
        "wall_seconds": table.wall_seconds,
        "real_time_factor": table.real_time_factor,
        "total_cpu_per_sim_s": table.total,
        "costliest": table.costliest.label if table.costliest else None,
        "nodes": [{"node": r.label, "cpu_s": r.cpu, "cpu_per_sim_s": r.per_sim_s,
                   "share": r.share, "child_process": r.child} for r in table.rows],
        "ended_during_window": table.missing,
    }
    if machine:
        out["machine"] = machine
    if extra:
        out.update(extra)
    return out


def cpu_model(lscpu_text=None, cpuinfo_path="/proc/cpuinfo"):
    """The processor's model name: ``lscpu``'s 'Model name', else /proc/cpuinfo's."""
    if lscpu_text is None:
        try:
            lscpu_text = subprocess.run(["lscpu"], capture_output=True, text=True,
                                        timeout=10).stdout
        except (OSError, subprocess.SubprocessError):
            lscpu_text = ""
    m = re.search(r"^\s*Model name:\s*(.+?)\s*$", lscpu_text, re.M)
    if m:
        return m.group(1)
    try:
        with open(cpuinfo_path) as fh:
            m = re.search(r"^model name\s*:\s*(.+?)\s*$", fh.read(), re.M)
            if m:
                return m.group(1)
    except OSError:
        pass
    return "unknown"


def machine_info():
    return {"model": cpu_model(), "cores": os.cpu_count() or 0,
            "loadavg": list(os.getloadavg())}


# ----------------------------------------------------------------------- running the stack


class StackRun:
    """launch/mission.launch on a private master (RosEnv), simulated time from /clock.

    ``launch_args``: mission.launch arguments (strings). The process itself becomes a
    rospy node (``perf_bench``) with its own time disabled: it reads /clock raw.
    Use as a context manager; everything started is stopped at the end.
    """

    def __init__(self, launch_file="mission.launch", log_dir=None, **launch_args):
        self.launch_file = launch_file
        self.launch_args = launch_args
        self.log_dir = log_dir
        self.env = None
        self.launch = None
        self.sim_time = None      # [s] latest /clock
        self._clock_sub = None

    def __enter__(self):
        import rospy
        from apf_explorer.testing.rosenv import RosEnv
        self.env = RosEnv(log_dir=self.log_dir)
        self.env.start()
        rospy.init_node("perf_bench", anonymous=True, disable_signals=True,
                        disable_rostime=True)
        self._clock_sub = rospy.Subscriber("/clock", rospy.AnyMsg, self._on_clock,
                                           queue_size=1, tcp_nodelay=True)
        self.launch = self.env.launch(self.launch_file, **self.launch_args)
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def close(self):
        if self._clock_sub is not None:
            self._clock_sub.unregister()
            self._clock_sub = None
        if self.env is not None:
            if self.launch is not None:
                self.env.terminate(self.launch)
            self.env.stop()
            self.env = None

    def _on_clock(self, msg):
        self.sim_time = clock_seconds(msg._buff)

    def roots(self):
        """Pids whose descendants are the stack's processes: the launch, the roscore."""
        return [p.pid for p in self.env.procs]

    def ended(self):
        return self.launch is not None and self.launch.poll() is not None

    def wait_sim(self, t, wall_timeout, what="simulated time"):
        """Block until /clock reaches ``t`` [s]; False if the launch ended first.
        Raises TimeoutError after ``wall_timeout`` seconds of wall time."""
        deadline = time.monotonic() + wall_timeout
        while self.sim_time is None or self.sim_time < t:
            if self.ended():
                return False
            if time.monotonic() > deadline:
                raise TimeoutError("%s: /clock at %s s after %.0f s (wall), waiting for %.1f s"
                                   % (what, "none" if self.sim_time is None
                                      else "%.2f" % self.sim_time, wall_timeout, t))
            time.sleep(0.005)
        return True

    def nodes(self):
        return discover(read_all(), self.roots())


def clock_seconds(buff):
    """Seconds of a serialised rosgraph_msgs/Clock (uint32 secs, uint32 nsecs)."""
    import struct
    secs, nsecs = struct.unpack_from("<II", buff, 0)
    return secs + nsecs * 1e-9


def measure(run, start, duration, wall_timeout, expected=()):
    """Snapshots of ``run``'s nodes at simulated ``start`` and ``start + duration``;
    returns (CostTable, nodes, notes). The node list is taken at ``start`` (every node
    is up by then; ``expected`` names are checked and missing ones noted)."""
    notes = []
    if not run.wait_sim(start, wall_timeout, "start of the window"):
        raise RuntimeError("the launch ended before simulated time %.1f s" % start)
    nodes = run.nodes()
    t0, w0 = run.sim_time, time.monotonic()
    before = snapshot(nodes)
    reached = run.wait_sim(start + duration, wall_timeout, "end of the window")
    after = snapshot(nodes)
    t1, w1 = run.sim_time, time.monotonic()
    if not reached:
        notes.append("the launch ended at %.1f s simulated, before the window's end" % t1)
    names = {n.node for n in nodes}
    for e in expected:
        alternatives = e.split("|")
        if not any(a in names for a in alternatives):
            notes.append("node %s was not found among the stack's processes"
                         % " or ".join(alternatives))
    return cost_table(nodes, before, after, t1 - t0, w1 - w0), nodes, notes


# the stack's nodes (mission.launch with mapping), for the missing-node check
# ("a|b": either name; the navigation node is being renamed to navigation)
EXPECTED_NODES = ("sim", "odometry", "aruco_marker_publisher",
                  "navigation|mobile_navigation_node",
                  "slam_gmapping", "mission_supervisor", "path_publisher",
                  "robot_state_publisher", "rosmaster", "rosout")
