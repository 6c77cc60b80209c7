"""Every loop's achieved rate in simulated time, and the scan-to-command latency (issue 8).

Runs the full stack as bench/rtf does (launch/mission.launch, marker 8, headless, as fast
as possible, lockstep as the launch's default, mapping on) and records, with
`rosbag record`, the topics that show each loop's rate: /odom (odometry, 200 Hz),
/navigation/apf_force (the planner thread's own output, 100 Hz), /navigation/setpoint
and the two wheel commands (the controller thread, 100 Hz),
/scan (40 Hz), /imu (150 Hz), /joint_states (50 Hz) and the latency topic
/navigation/scan_to_command_latency; the camera's 10 Hz frames (0.9 MB each) are not
recorded: their header stamps are taken live from the raw messages, with the simulated
time of their arrival (the latest /clock) as receive time. Between the simulated times
--warmup and --warmup + --duration it computes each rate on header stamps and on
receive times, the lag between them, the missed ticks (apf_explorer.analysis.rates),
and the scan-to-command latency's mean, 95th percentile and maximum.

Prints the table, writes bench/results/rates.json; exit status 1 when a loop misses its
goal (within 2 % of nominal), 0 otherwise.

Every periodic loop of the stack is judged by the topic it publishes: the odometry by
/odom (200 Hz), the navigation's planner thread by /navigation/apf_force (100 Hz, stamped
with each planner step's time), its controller thread by /navigation/setpoint (stamped,
every controller cycle) and the wheel commands (100 Hz each), the simulator's sensors by /scan (40), /imu (150),
/joint_states (50) and the camera (10). A rate is (n - 1) / (last - first) over the
messages of a window of simulated time (:func:`apf_explorer.analysis.metrics.topic_rate`),
on the header stamps where the message has one, else on the recorder's receive times
(also simulated time under /use_sim_time). Beside the rate, the ticks a loop missed:
intervals between consecutive stamps longer than 1.5 periods (each counted as the
periods it skipped), and repeated stamps.

Header stamps say when a cycle was due, not when its message went out: a loop stamped
from a ticker (the simulator's SimTicker) shows a perfect stamp rate even when its
cycles run late or in bursts. So for a stamped topic the same messages are also
measured on their receive times (``Series.t_recv``: when ``rosbag record`` got them, in
simulated time): the rate on those, the lag (receive time - stamp: mean, 95th
percentile, max) and the longest interval between two receptions. Receive times are
quantised by /clock (the recorder's clock advances only when a /clock message comes;
a lag can even be slightly negative when a message reaches the recorder before the
/clock of its time), so missed ticks are counted on stamps only. The goal is both rates within
:data:`TOLERANCE` of the nominal one; the lag and the longest interval are reported.

The latency is the navigation node's own measure, published with every wheel
command on /navigation/scan_to_command_latency (std_msgs/Float64, seconds of simulated
time from the stamp of the scan a command was computed from to the command).

The bag is read with :mod:`apf_explorer.analysis.bag`.
"""
import os
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from typing import List, Optional

import numpy as np

from apf_explorer.analysis import metrics as M

TOLERANCE = 0.02        # [-] issue 8: every loop within 2 % of its nominal rate

CAMERA = "/camera/rgb/image_raw"
LATENCY = "/navigation/scan_to_command_latency"

# (topic, loop, nominal rate [Hz, simulated])
GOALS = (
    ("/odom", "odometry", 200.0),
    ("/navigation/apf_force", "planner", 100.0),
    ("/navigation/setpoint", "controller (setpoint)", 100.0),
    ("/left_wheel_velocity_controller/command", "controller (left wheel)", 100.0),
    ("/right_wheel_velocity_controller/command", "controller (right wheel)", 100.0),
    ("/scan", "lidar", 40.0),
    ("/imu", "imu", 150.0),
    ("/joint_states", "joint states", 50.0),
    (CAMERA, "camera", 10.0),
)


@dataclass
class Lag:
    """Receive time - header stamp [s simulated] of a topic's messages."""
    mean: float
    p95: float
    max: float


@dataclass
class RateRow:
    topic: str
    loop: str
    nominal: float
    messages: int
    rate: Optional[float]          # [Hz] None: fewer than 2 messages in the window
    missed_ticks: int              # periods skipped by intervals > 1.5 periods
    repeats: int                   # consecutive equal stamps
    time_base: str                 # 'header stamps' | 'receive times' | ''
    recv_rate: Optional[float] = None   # [Hz] of the same messages on their receive times
    lag: Optional[Lag] = None           # receive time - stamp (stamped topics)
    recv_max_gap: Optional[float] = None    # [s] longest interval between receptions

    @property
    def ratio(self):
        return self.rate / self.nominal if self.rate is not None else None

    @property
    def recv_ratio(self):
        return self.recv_rate / self.nominal if self.recv_rate is not None else None

    @property
    def ok(self):
        return (self.rate is not None and abs(self.rate / self.nominal - 1.0) <= TOLERANCE
                and (self.recv_rate is None
                     or abs(self.recv_rate / self.nominal - 1.0) <= TOLERANCE))


def tick_faults(times, nominal):
    """(missed ticks, repeated stamps) of a sorted time series at ``nominal`` Hz."""
    t = np.sort(np.asarray(times, dtype=float))
    if len(t) < 2:
        return 0, 0
    period = 1.0 / nominal
    gaps = np.diff(t)
    long = gaps[gaps > 1.5 * period]
    missed = int(np.sum(np.round(long / period) - 1.0)) if len(long) else 0
    return missed, int(np.sum(gaps <= 1e-9))


def rate_row(topic, loop, nominal, times, start, end, time_base, recv_times=None):
    """The row of one topic: ``times`` its stamps (or receive times), ``recv_times`` the
    receive times of the same messages (aligned with ``times``) when it is stamped."""
    t = np.asarray(times, dtype=float)
    keep = (t >= start) & (t <= end)
    t = t[keep]
    missed, repeats = tick_faults(t, nominal)
    row = RateRow(topic, loop, nominal, len(t), M.topic_rate(t), missed, repeats,
                  time_base if len(t) else "")
    if recv_times is not None and len(t):
        recv = np.asarray(recv_times, dtype=float)[keep]
        lag = recv - t
        row.lag = Lag(float(lag.mean()), float(np.percentile(lag, 95)), float(lag.max()))
        received = np.sort(recv)
        row.recv_rate = M.topic_rate(received)
        row.recv_max_gap = float(np.diff(received).max()) if len(received) > 1 else None
    return row


def rate_rows(bag, start, end, extra_times=None, goals=GOALS):
    """A :class:`RateRow` per goal from a :class:`apf_explorer.analysis.bag.Bag` (and
    ``extra_times``: {topic: (times, time_base[, receive times])} for topics not in the
    bag). A stamped topic of the bag is also measured on its receive times."""
    rows = []
    extra_times = extra_times or {}
    for topic, loop, nominal in goals:
        recv = None
        if topic in extra_times:
            times, base = extra_times[topic][:2]
            recv = extra_times[topic][2] if len(extra_times[topic]) > 2 else None
        else:
            s = bag.get(topic) if bag is not None else None
            if s is None:
                times, base = [], ""
            else:
                times, base = s.t, "header stamps" if s.stamped else "receive times"
                recv = s.t_recv if s.stamped else None
        rows.append(rate_row(topic, loop, nominal, times, start, end, base, recv))
    return rows


@dataclass
class Latency:
    count: int
    mean: Optional[float]          # [s]
    p95: Optional[float]
    max: Optional[float]
    min: Optional[float]


def latency_stats(values):
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not len(v):
        return Latency(0, None, None, None, None)
    return Latency(len(v), float(v.mean()), float(np.percentile(v, 95)), float(v.max()),
                   float(v.min()))


def latency_from_bag(bag, start, end, topic=LATENCY):
    s = bag.get(topic) if bag is not None else None
    if s is None or "data" not in s.fields:
        return latency_stats([])
    keep = (s.t >= start) & (s.t <= end)
    return latency_stats(s["data"][keep])


def _ms(v):
    return "-" if v is None else "%.1f" % (1e3 * v)


def _hz(v):
    return "-" if v is None else "%.2f" % v


def format_rows(rows, latency=None):
    lines = ["%-42s %-26s %8s %9s %8s %7s %7s %9s %16s %8s  %s" % (
        "topic", "loop", "nominal", "achieved", "ratio", "missed", "repeat", "received",
        "lag mean/max", "max gap", "goal (2 %)")]
    for r in rows:
        lines.append("%-42s %-26s %8.1f %9s %8s %7d %7d %9s %16s %8s  %s" % (
            r.topic, r.loop, r.nominal, _hz(r.rate),
            "-" if r.ratio is None else "%.4f" % r.ratio, r.missed_ticks, r.repeats,
            _hz(r.recv_rate),
            "-" if r.lag is None else "%s/%s ms" % (_ms(r.lag.mean), _ms(r.lag.max)),
            "-" if r.recv_max_gap is None else "%s ms" % _ms(r.recv_max_gap),
            "ok" if r.ok else ("MISSING" if r.messages == 0 else "MISSED")))
    lines.append("(achieved: on header stamps, or receive times for unstamped topics; "
                 "received: the same messages on their receive times; lag: receive time - "
                 "stamp; all simulated time)")
    if latency is not None:
        if latency.count:
            lines.append("scan-to-command latency (%s, %d commands): mean %s ms, p95 %s ms, "
                         "max %s ms, min %s ms (simulated)"
                         % (LATENCY, latency.count, _ms(latency.mean), _ms(latency.p95),
                            _ms(latency.max), _ms(latency.min)))
        else:
            lines.append("scan-to-command latency: %s not recorded" % LATENCY)
    return lines


def rows_json(rows, latency=None):
    out = {"tolerance": TOLERANCE,
           "loops": [{"topic": r.topic, "loop": r.loop, "nominal_hz": r.nominal,
                      "messages": r.messages, "rate_hz": r.rate, "ratio": r.ratio,
                      "missed_ticks": r.missed_ticks, "repeated_stamps": r.repeats,
                      "time_base": r.time_base, "receive_rate_hz": r.recv_rate,
                      "receive_ratio": r.recv_ratio,
                      "lag_s": None if r.lag is None else {
                          "mean": r.lag.mean, "p95": r.lag.p95, "max": r.lag.max},
                      "receive_max_gap_s": r.recv_max_gap, "ok": r.ok} for r in rows],
           "all_ok": all(r.ok for r in rows)}
    if latency is not None:
        out["scan_to_command_latency_s"] = {"topic": LATENCY, "count": latency.count,
                                            "mean": latency.mean, "p95": latency.p95,
                                            "max": latency.max, "min": latency.min}
    return out


def failures(rows: List[RateRow]):
    return [r for r in rows if not r.ok]


def parse_args(argv):
    from apf_explorer.errors import ArgumentParser
    from apf_explorer.bench import perf
    ap = ArgumentParser(prog="bench/rates", description=__doc__.split("\n\n")[0])
    perf.add_window_args(ap, 5.0, ", so every loop runs (default 5)")
    perf.add_output_args(ap, "rates.json")
    ap.add_argument("--keep-bag", action="store_true", help="keep the recorded bag")
    return perf.parse_window_args(ap, argv)


class StampLog:
    """Header stamps [s] of a topic, read from the raw messages (nothing deserialised),
    and their receive times: ``clock()`` (simulated seconds, or None) at arrival."""

    def __init__(self, topic, clock):
        import rospy
        from apf_explorer.analysis.bag import header_stamp
        self._stamp = header_stamp
        self._clock = clock
        self.stamps, self.received = [], []
        self._lock = threading.Lock()
        self.sub = rospy.Subscriber(topic, rospy.AnyMsg, self._cb, queue_size=100,
                                    buff_size=1 << 25, tcp_nodelay=True)

    def _cb(self, msg):
        t, now = self._stamp(msg._buff)[0], self._clock()
        if now is None:                 # no /clock yet: no receive time to pair it with
            return
        with self._lock:
            self.stamps.append(t)
            self.received.append(now)

    def times(self):
        """(stamps, receive times), aligned."""
        with self._lock:
            return list(self.stamps), list(self.received)


def stop_recorder(env, proc, bag, timeout=60.0):
    """SIGINT the recorder's process group and wait until the bag is closed."""
    env.terminate(proc, timeout=30.0)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and (os.path.exists(bag + ".active")
                                           or not os.path.exists(bag)):
        time.sleep(0.2)
    if not os.path.exists(bag):
        raise RuntimeError("rosbag record left no bag at %s" % bag)


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from apf_explorer.bench import perf
    from apf_explorer.analysis.bag import read_bag
    from apf_explorer.jsonio import write_json
    run_dir = tempfile.mkdtemp(prefix="apf_rates_")
    bag = os.path.join(run_dir, "rates.bag")
    recorded = [t for t, _, _ in GOALS if t != CAMERA] + [LATENCY]
    launch_args = dict(marker_id=args.marker, real_time_factor="0", gui="false",
                       rviz="false", mapping="true", record="false", run_dir=run_dir)
    notes = []
    with perf.StackRun("mission.launch", log_dir=os.path.join(run_dir, "ros"),
                       **launch_args) as run:
        recorder = run.env.run(["rosbag", "record", "--quiet", "--tcpnodelay", "-O", bag]
                               + recorded, "rosbag.log")
        camera = StampLog(CAMERA, lambda: run.sim_time)
        start, end = args.warmup, args.warmup + args.duration
        if not run.wait_sim(start, args.wall_timeout, "start of the window"):
            raise RuntimeError("the launch ended before simulated time %.1f s" % start)
        if not run.wait_sim(end + 0.5, args.wall_timeout, "end of the window"):
            notes.append("the launch ended at %.1f s simulated, before the window's end"
                         % run.sim_time)
            end = min(end, run.sim_time)
        stop_recorder(run.env, recorder, bag)
        camera.sub.unregister()
        camera_stamps, camera_received = camera.times()
    data = read_bag(bag, set(recorded))
    rows = rate_rows(data, start, end, extra_times={
        CAMERA: (camera_stamps, "header stamps (live)", camera_received)})
    latency = latency_from_bag(data, start, end)
    machine = perf.machine_info()
    print("window: simulated %.1f .. %.1f s; machine: %s, %d cores, load average %s"
          % (start, end, machine["model"], machine["cores"],
             " ".join("%.2f" % v for v in machine["loadavg"])))
    for line in format_rows(rows, latency):
        print(line)
    for n in notes:
        print("note: " + n)
    out = rows_json(rows, latency)
    out.update({"window_s": [start, end], "machine": machine, "launch_args": launch_args,
                "notes": notes, "bag": bag if args.keep_bag else None})
    if not args.keep_bag:
        os.remove(bag)
    write_json(args.out, out)
    print("wrote %s (logs in %s)" % (args.out, run_dir))
    bad = failures(rows)
    if bad:
        print("goal missed: " + ", ".join("%s %s" % (r.topic, "missing" if r.messages == 0
                                                     else "%.2f Hz" % r.rate) for r in bad))
        return 1
    return 0
