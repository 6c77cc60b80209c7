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
from typing import List, Optional

from apf_explorer.bench import RESULTS_DIR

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


def reference_speed(cpu_seconds=0.2):
    """Millions of iterations of a fixed pure-Python loop per CPU second of this process.

    The CPU a process needs for the same work is not a constant of a virtual machine: on
    this project's 2-core VM the same loop's rate varied about twofold within an hour
    (the host's other guests; the README's performance section). bench/rtf measures
    this before and after its window, so CPU figures of two runs can be compared: at
    half the speed the same stack costs about twice the CPU seconds."""
    n, start = 0, time.process_time()
    while True:
        for i in range(20000):
            n += i & 7
        used = time.process_time() - start
        if used >= cpu_seconds:
            break
    return (n / 3.5) / used / 1e6         # the loop adds 3.5 per iteration on average


def machine_busy(path="/proc/stat", clk_tck=CLK_TCK):
    """Busy CPU seconds of the whole machine since boot, all cores: user + nice + system +
    irq + softirq of /proc/stat's first line (idle, iowait and steal left out)."""
    with open(path) as fh:
        fields = fh.readline().split()
    if not fields or fields[0] != "cpu":
        raise ValueError("%s: no cpu line" % path)
    user, nice, system, _idle, _iowait, irq, softirq = (int(v) for v in fields[1:8])
    return (user + nice + system + irq + softirq) / clk_tck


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


def outside(procs, roots, exclude=()):
    """{pid: (starttime, cpu s)} of the user processes in ``procs`` that are neither
    below the ``roots`` nor in ``exclude`` (the benchmark itself): the rest of the
    machine's load. Kernel threads (no command line) are left out: part of their work is
    the stack's (its sockets), so they stay in the machine's figure."""
    kids = children_map(procs)
    inside, todo = set(exclude), list(roots)
    while todo:
        pid = todo.pop()
        if pid not in inside:
            inside.add(pid)
            todo.extend(kids.get(pid, ()))
    return {pid: (p.stat.starttime, p.stat.cpu) for pid, p in procs.items()
            if pid not in inside and p.cmdline}


def others_cpu(before, after):
    """CPU seconds the processes outside the stack used between two :func:`outside`
    readings: the growth of each one seen twice (children that ended and were waited for
    included), and all of one that started in between. A process that both started
    and ended in between is not seen (its parent's waited-for time is, if it waits)."""
    total = 0.0
    for pid, (start, cpu) in after.items():
        old = before.get(pid)
        if old is not None and old[0] == start:
            total += max(0.0, cpu - old[1])
        else:                        # new, or a reused pid
            total += cpu
    return total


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
    machine_cpu: Optional[float] = None   # [s CPU] the whole machine's busy time (/proc/stat)
    speed: Optional[tuple] = None         # reference_speed() before and after the window
    speed_during: Optional[float] = None  # its mean in the window (SpeedSampler)
    bench_cpu: Optional[float] = None     # [s CPU] the benchmark process's own
    others_cpu: float = 0.0               # [s CPU] processes outside the stack (others_cpu)
    profiles: dict = field(default_factory=dict)   # {label: py-spy raw file} (--profile)

    @property
    def accounting(self):
        """(rows + the benchmark's own CPU) / the machine's busy time in the window less
        what the other processes on the machine were seen to use (:func:`others_cpu`):
        1.0 when the table accounts for all the stack's work; None without the
        machine's figure."""
        if not self.machine_cpu:
            return None
        own = sum(r.cpu for r in self.rows) + (self.bench_cpu or 0.0)
        rest = self.machine_cpu - (self.others_cpu or 0.0)
        return own / rest if rest > 0 else None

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


# Issue 13's budgets [CPU s per simulated s] for the full stack (mission.launch, marker 8,
# mapping and recording on) on a 2-core machine, and its goals for the whole.
# (group, how its rows are recognised, budget): a row belongs to the first group that
# claims it; "everything else" takes the rest (paths, robot_state_publisher, supervisor,
# master, rosout).
BUDGETS = (
    ("sim", lambda label: label == "sim" or label.startswith("sim: "), 0.20),
    ("slam_gmapping", lambda label: label == "slam_gmapping", 0.05),
    ("navigation", lambda label: label in ("navigation", "mobile_navigation_node"), 0.08),
    ("aruco_marker_publisher", lambda label: label == "aruco_marker_publisher", 0.08),
    ("odometry", lambda label: label == "odometry", 0.04),
    ("rosbag record", lambda label: label.endswith((": record", ": rosbag")), 0.05),
    ("everything else", lambda label: True, 0.10),
)
TOTAL_BUDGET = 0.6      # [CPU s / sim s]
RTF_GOAL = 3.0          # [-] real-time factor of the window
ACCOUNTING_TOLERANCE = 0.10   # the table within 10 % of the machine's own accounting


@dataclass
class BudgetRow:
    group: str
    cost: float             # [CPU s / sim s]
    budget: float
    labels: List[str]

    @property
    def ok(self):
        return self.cost <= self.budget


def budget_rows(table, budgets=BUDGETS):
    """The table's rows summed into the budget groups, in the budgets' order."""
    out = [BudgetRow(name, 0.0, budget, []) for name, _, budget in budgets]
    for r in table.rows:
        for row, (_, claims, _) in zip(out, budgets):
            if claims(r.label):
                row.cost += r.per_sim_s
                row.labels.append(r.label)
                break
    return out


def verdicts(table, budgets=BUDGETS):
    """The goals the window missed, as lines (empty: every goal met)."""
    missed = ["%s: %.3f CPU s per simulated s, budget %.2f" % (b.group, b.cost, b.budget)
              for b in budget_rows(table, budgets) if not b.ok]
    if table.total > TOTAL_BUDGET:
        missed.append("total: %.3f CPU s per simulated s, budget %.2f"
                      % (table.total, TOTAL_BUDGET))
    rtf = table.real_time_factor
    if rtf is None or rtf < RTF_GOAL:
        missed.append("real-time factor %s, goal %.1f or more"
                      % ("-" if rtf is None else "%.2f" % rtf, RTF_GOAL))
    return missed


def format_budgets(table, budgets=BUDGETS):
    """Lines of text: the budget table (group, cost, budget, met), the total and the
    real-time factor against their goals, and the machine's accounting."""
    rows = budget_rows(table, budgets)
    width = max(len(r.group) for r in rows + [BudgetRow("total", 0, 0, [])])
    lines = ["%-*s  %14s  %7s  %s" % (width, "budget group", "CPU s / sim s", "budget",
                                      "met")]
    for r in rows:
        lines.append("%-*s  %14.3f  %7.2f  %s" % (width, r.group, r.cost, r.budget,
                                                   "yes" if r.ok else "NO"))
    lines.append("%-*s  %14.3f  %7.2f  %s" % (width, "total", table.total, TOTAL_BUDGET,
                                               "yes" if table.total <= TOTAL_BUDGET else "NO"))
    rtf = table.real_time_factor
    lines.append("%-*s  %14s  %7s  %s" % (
        width, "real-time factor", "-" if rtf is None else "%.2f" % rtf,
        ">= %.0f" % RTF_GOAL, "yes" if rtf is not None and rtf >= RTF_GOAL else "NO"))
    if table.speed:
        during = ("" if table.speed_during is None
                  else ", %.1f in it (mean of samples)" % table.speed_during)
        lines.append("machine speed (reference loop, apf_explorer.bench.perf."
                     "reference_speed): %.1f before, %.1f after the window%s [million "
                     "iterations per CPU s]; CPU figures scale with its inverse"
                     % (table.speed + (during,)))
    acc = table.accounting
    if acc is not None:
        lines.append("machine accounting (/proc/stat): %.1f CPU s busy in the window, %.1f "
                     "of it other processes'; the rows and this benchmark's own %.1f s "
                     "account for %.1f %% of the rest%s"
                     % (table.machine_cpu, table.others_cpu or 0.0, table.bench_cpu or 0.0,
                        100.0 * acc,
                        "" if abs(acc - 1.0) <= ACCOUNTING_TOLERANCE else
                        " (more than %.0f %% off: another load on the machine?)"
                        % (100 * ACCOUNTING_TOLERANCE)))
    return lines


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
        "machine_busy_cpu_s": table.machine_cpu,
        "bench_cpu_s": table.bench_cpu,
        "others_cpu_s": table.others_cpu,
        "accounting": table.accounting,
        "reference_speed_before_after": list(table.speed) if table.speed else None,
        "reference_speed_during": table.speed_during,
        "budgets": [{"group": b.group, "cpu_per_sim_s": b.cost, "budget": b.budget,
                     "met": b.ok, "rows": b.labels} for b in budget_rows(table)],
        "total_budget": TOTAL_BUDGET,
        "rtf_goal": RTF_GOAL,
        "missed": verdicts(table),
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
    rospy node (``perf_bench``) with its own time disabled: it reads ``clock_topic`` raw
    (/clock by default).
    Use as a context manager; everything started is stopped at the end.
    """

    def __init__(self, launch_file="mission.launch", log_dir=None, clock_topic="/clock",
                 **launch_args):
        self.launch_file = launch_file
        self.clock_topic = clock_topic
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
        from apf_explorer import rosguard
        rosguard.install()      # before init_node: see apf_explorer.rosguard
        rospy.init_node("perf_bench", anonymous=True, disable_signals=True,
                        disable_rostime=True)
        self._clock_sub = rospy.Subscriber(self.clock_topic, rospy.AnyMsg, self._on_clock,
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
            time.sleep(0.02)
        return True

    def nodes(self):
        return discover(read_all(), self.roots())


def clock_seconds(buff):
    """Seconds of a serialised rosgraph_msgs/Clock (uint32 secs, uint32 nsecs)."""
    import struct
    secs, nsecs = struct.unpack_from("<II", buff, 0)
    return secs + nsecs * 1e-9


def measure(run, start, duration, wall_timeout, expected=(), profiler=None):
    """Snapshots of ``run``'s nodes at simulated ``start`` and ``start + duration``;
    returns (CostTable, nodes, notes). The node list is taken at ``start`` (every node
    is up by then; ``expected`` names are checked and missing ones noted).
    ``profiler(nodes)``, if given, makes a started
    :class:`apf_explorer.bench.profile.Profiler` at the window's start, stopped at its
    end; its profiles are then in ``table.profiles`` ({label: path})."""
    notes = []
    speed0 = reference_speed()          # before the window: it takes a moment of CPU
    if not run.wait_sim(start, wall_timeout, "start of the window"):
        raise RuntimeError("the launch ended before simulated time %.1f s" % start)
    nodes = run.nodes()
    recorder = profiler(nodes) if profiler is not None else None
    t0, w0 = run.sim_time, time.monotonic()
    m0, own0 = machine_busy(), time.process_time()
    before = snapshot(nodes)
    me = (os.getpid(),)
    rest0 = outside(read_all(), run.roots(), me)
    sampler = SpeedSampler()
    sampler.start()
    try:
        reached = run.wait_sim(t0 + duration, wall_timeout, "end of the window")
    except BaseException:
        if recorder is not None:        # no py-spy left sampling behind an error
            recorder.stop()
        raise
    finally:
        sampler.stop()
    after = snapshot(nodes)
    t1, w1 = run.sim_time, time.monotonic()
    m1, own1 = machine_busy(), time.process_time()
    rest1 = outside(read_all(), run.roots(), me)
    profiles = recorder.stop() if recorder is not None else {}
    if recorder is not None:
        notes.extend(recorder.notes)
    if not reached:
        notes.append("the launch ended at %.1f s simulated, before the window's end" % t1)
    names = {n.node for n in nodes}
    for e in expected:
        alternatives = e.split("|")
        if not any(a in names for a in alternatives):
            notes.append("node %s was not found among the stack's processes"
                         % " or ".join(alternatives))
    table = cost_table(nodes, before, after, t1 - t0, w1 - w0)
    table.machine_cpu, table.bench_cpu = m1 - m0, own1 - own0
    table.others_cpu = others_cpu(rest0, rest1)
    table.speed = (speed0, reference_speed())
    table.speed_during = sampler.mean()
    table.profiles = profiles
    return table, nodes, notes


class SpeedSampler:
    """:func:`reference_speed` for 10 ms of CPU every ``period`` wall seconds in a thread
    of this process, while a window runs: the machine's speed in the window, not only
    at its ends (about 1 % of a core; counted in the benchmark's own CPU)."""

    def __init__(self, period=1.0, cpu_seconds=0.01):
        import threading
        self.period, self.cpu_seconds = period, cpu_seconds
        self.samples = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="speed", daemon=True)

    def _run(self):
        while not self._stop.wait(self.period):
            self.samples.append(reference_speed(self.cpu_seconds))

    def start(self):
        self._thread.start()

    def stop(self):
        self._stop.set()
        self._thread.join(5.0)

    def mean(self):
        return sum(self.samples) / len(self.samples) if self.samples else None


# the stack's nodes (mission.launch with mapping), for the missing-node check
# ("a|b": either name; the navigation node is being renamed to navigation)
EXPECTED_NODES = ("sim", "odometry", "aruco_marker_publisher",
                  "navigation|mobile_navigation_node",
                  "slam_gmapping", "mission_supervisor", "path_publisher",
                  "robot_state_publisher", "rosmaster", "rosout")


# --------------------------------------------------- bench/rtf's and bench/rates' window
def add_window_args(ap, warmup, warmup_why):
    """The measured window of simulated time and the mission's marker (bench/rtf, rates)."""
    ap.add_argument("--duration", type=float, default=60.0,
                    help="simulated seconds measured (default 60)")
    ap.add_argument("--warmup", type=float, default=warmup,
                    help="simulated seconds before the window opens" + warmup_why)
    ap.add_argument("--marker", default="8", help="marker id of the mission (default 8)")


def add_output_args(ap, name):
    """The wall timeout and the JSON output bench/results/``name``."""
    ap.add_argument("--wall-timeout", type=float, default=900.0,
                    help="give up after this many wall seconds per phase (default 900)")
    ap.add_argument("--out", default=os.path.join(RESULTS_DIR, name),
                    help="JSON output (default bench/results/%s)" % name)


def parse_window_args(ap, argv):
    args = ap.parse_args(argv)
    if not args.duration > 0 or args.warmup < 0:
        ap.error("--duration must be > 0 and --warmup >= 0")
    return args
