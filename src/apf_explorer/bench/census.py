"""Messages per simulated second on every connection of the full stack (issue 13).

Each message delivered costs a send in its publisher and a wake-up, a read and a
callback in its subscriber, tens of microseconds each on this machine whatever the
callback does: in this package they are most of the CPU (docs/performance.md). This
benchmark runs launch/mission.launch (marker 8, as fast as possible, lockstep and mapping
as the launch's defaults, recording with --record) on a private master and, at the
simulated times --warmup and --warmup + --duration, asks every node for its connection
counters (the slave API's getBusStats and getBusInfo, which rospy nodes answer; for a
subscriber that does not, e.g. robot_state_publisher or rosbag record in C++, the
publisher's count of that connection is taken). Prints one row per connection (topic,
publisher -> subscriber, messages per simulated second), the messages each node receives
and sends per simulated second, and the total; writes bench/results/census.json. The
benchmark's own node reads /sim/coarse_clock (20 Hz) and is left out of the table.
"""
import os
import sys
import tempfile
import xmlrpc.client

CALLER = "/apf_census"


def parse_args(argv):
    from apf_explorer.errors import ArgumentParser
    from apf_explorer.bench import perf
    ap = ArgumentParser(prog="bench/census", description=__doc__.split("\n\n")[0])
    perf.add_window_args(ap, 5.0, " (default 5)")
    ap.set_defaults(duration=30.0)
    ap.add_argument("--record", action="store_true",
                    help="record the mission bag as mission.launch record:=true does")
    ap.add_argument("--min-rate", type=float, default=1.0,
                    help="print connections of at least this many messages per simulated "
                         "second (default 1; the JSON has all)")
    perf.add_output_args(ap, "census.json")
    return perf.parse_window_args(ap, argv)


def connection_counts(node, stats, info, name_of):
    """{(topic, publisher, subscriber): (messages, reported_by)} of one node's answers.

    ``stats``: getBusStats' value ([publish stats, subscribe stats, service stats]);
    ``info``: getBusInfo's value (rows [connection id, peer, direction, transport, topic,
    connected, ...]); ``name_of(peer)``: the node name of a peer (a URI or a name)."""
    peers = {}
    for row in info:
        if len(row) >= 5:
            peers[row[0]] = name_of(row[1])
    out = {}
    pub, sub = (list(stats) + [[], []])[:2]
    for entry in pub:
        topic, conns = entry[0], entry[2] if len(entry) > 2 else []
        for conn in conns:
            out[(topic, node, peers.get(conn[0], "?"))] = (int(conn[2]), "publisher")
    for entry in sub:
        topic, conns = entry[0], entry[1] if len(entry) > 1 else []
        for conn in conns:
            out[(topic, peers.get(conn[0], "?"), node)] = (int(conn[2]), "subscriber")
    return out


def merge(counts):
    """One count per connection: the subscriber's where it reported one (what was
    delivered), else the publisher's (what was sent)."""
    merged = {}
    for key, (n, who) in counts:
        if key not in merged or who == "subscriber":
            merged[key] = n
    return merged


def rates(before, after, seconds, exclude=()):
    """Rows (rate [1/s], topic, publisher, subscriber), highest first, of the connections
    in both snapshots (a connection made or lost in between is left out)."""
    rows = []
    for key, n in after.items():
        if key in before and not (set(key[1:]) & set(exclude)):
            rows.append(((n - before[key]) / seconds,) + key)
    rows.sort(key=lambda r: (-r[0], r[1:]))
    return rows


def per_node(rows):
    """({node: received per s}, {node: sent per s})."""
    received, sent = {}, {}
    for rate, _, pub, sub in rows:
        received[sub] = received.get(sub, 0.0) + rate
        sent[pub] = sent.get(pub, 0.0) + rate
    return received, sent


def format_census(rows, sim_seconds, wall_seconds, min_rate):
    received, sent = per_node(rows)
    total = sum(r[0] for r in rows)
    lines = ["%.1f s simulated in %.1f s wall; %.0f messages per simulated second delivered "
             "on %d connections" % (sim_seconds, wall_seconds, total, len(rows)),
             "", "%9s  %-40s %s" % ("msgs/s", "topic", "publisher -> subscriber")]
    for rate, topic, pub, sub in rows:
        if rate >= min_rate:
            lines.append("%9.1f  %-40s %s -> %s" % (rate, topic, pub, sub))
    lines += ["", "%-32s %9s %9s" % ("node", "in/s", "out/s")]
    for node in sorted(set(received) | set(sent),
                       key=lambda n: -(received.get(n, 0.0) + sent.get(n, 0.0))):
        lines.append("%-32s %9.1f %9.1f" % (node, received.get(node, 0.0),
                                            sent.get(node, 0.0)))
    lines.append("%-32s %9.1f" % ("total", total))
    return "\n".join(lines)


def _value(reply):
    """The value of a ROS slave API reply [code, status, value], or None for a failure
    code or a reply without a value (a node shutting down answers [-1, reason])."""
    if isinstance(reply, (list, tuple)) and len(reply) >= 3 and reply[0] == 1:
        return reply[2]
    return None


class Bus:
    """The nodes of a master and their connection counters."""

    def __init__(self, master_uri):
        self.master = xmlrpc.client.ServerProxy(master_uri)
        self.uris = {}

    def refresh(self):
        _, _, state = self.master.getSystemState(CALLER)
        names = {n for group in state for _, nodes in group for n in nodes}
        for name in names:
            code, _, uri = self.master.lookupNode(CALLER, name)
            if code == 1:
                self.uris[name] = uri

    def name_of(self, peer):
        for name, uri in self.uris.items():
            if peer in (uri, name):
                return name
        return peer

    def snapshot(self):
        counts = []
        for name, uri in sorted(self.uris.items()):
            try:
                proxy = xmlrpc.client.ServerProxy(uri)
                stats = _value(proxy.getBusStats(CALLER))
                info = _value(proxy.getBusInfo(CALLER))
            except (OSError, xmlrpc.client.Error):
                continue                      # a node gone: its connections drop out
            if stats is None or info is None:
                continue                      # a node that answers without its counters
            counts.extend(connection_counts(name, stats, info, self.name_of).items())
        return merge(counts)


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    import time
    from apf_explorer.bench import perf
    from apf_explorer.errors import UserError
    from apf_explorer.jsonio import write_json
    run_dir = tempfile.mkdtemp(prefix="apf_census_")
    launch_args = dict(marker_id=args.marker, real_time_factor="0", gui="false",
                       rviz="false", mapping="true",
                       record="true" if args.record else "false", run_dir=run_dir)
    with perf.StackRun("mission.launch", log_dir=os.path.join(run_dir, "ros"),
                       clock_topic="/sim/coarse_clock", **launch_args) as run:
        bus = Bus(run.env.uri)
        if not run.wait_sim(args.warmup, args.wall_timeout, "the window's start"):
            raise UserError("the mission ended before %.1f s simulated" % args.warmup)
        bus.refresh()
        t0, w0, before = run.sim_time, time.monotonic(), bus.snapshot()
        end = args.warmup + args.duration
        if not run.wait_sim(end, args.wall_timeout, "the window's end"):
            raise UserError("the mission ended before %.1f s simulated" % end)
        t1, w1, after = run.sim_time, time.monotonic(), bus.snapshot()
    import rospy
    rows = rates(before, after, t1 - t0, exclude=(rospy.get_name(),))
    print(format_census(rows, t1 - t0, w1 - w0, args.min_rate))
    received, sent = per_node(rows)
    write_json(args.out, {"sim_seconds": t1 - t0, "wall_seconds": w1 - w0,
                          "record": args.record, "total_per_sim_s": sum(r[0] for r in rows),
                          "received_per_sim_s": received, "sent_per_sim_s": sent,
                          "connections": [{"per_sim_s": r[0], "topic": r[1],
                                           "publisher": r[2], "subscriber": r[3]}
                                          for r in rows]})
    return 0
