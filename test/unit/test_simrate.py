"""SimTicker: every tick boundary of simulated time is returned once, also after a stall."""
import threading
import time

import pytest
import rospy
import rospy.rostime

from apf_explorer.simrate import SimRate, SimTicker, TimeJumpedBack, set_sim_time


@pytest.fixture
def sim_clock():
    rospy.rostime.set_rostime_initialized(True)

    def set_time(t):
        set_sim_time(rospy.Time.from_sec(t))
    set_time(0.0)
    yield set_time
    rospy.rostime._rostime_current = None


def test_one_tick_per_period_and_catch_up(sim_clock):
    ticker = SimTicker(200.0)
    sim_clock(0.0011)
    feeder = threading.Thread(target=lambda: (time.sleep(0.05), sim_clock(0.0051)))
    feeder.start()
    assert [s.to_sec() for s in ticker.wait()] == pytest.approx([0.005])
    feeder.join()
    sim_clock(0.0302)                          # a stall: five ticks passed at once
    assert [s.to_sec() for s in ticker.wait()] == pytest.approx([0.01, 0.015, 0.02, 0.025, 0.03])
    assert ticker.skipped == 0


def test_long_stall_skips_beyond_max_catch_up(sim_clock):
    ticker = SimTicker(100.0, max_catch_up=0.05)
    sim_clock(0.0)
    threading.Timer(0.05, sim_clock, args=(0.0101,)).start()
    ticker.wait()
    sim_clock(1.0)
    stamps = [s.to_sec() for s in ticker.wait()]
    assert stamps == pytest.approx([0.96, 0.97, 0.98, 0.99, 1.0])
    assert ticker.skipped == 94           # ticks 0.02 .. 0.95


def test_time_jump_back_raises_and_restarts(sim_clock):
    ticker = SimTicker(100.0)
    sim_clock(5.0)
    threading.Timer(0.05, sim_clock, args=(5.0101,)).start()
    ticker.wait()
    sim_clock(0.001)
    with pytest.raises(TimeJumpedBack):
        ticker.wait()
    threading.Timer(0.05, sim_clock, args=(0.0102,)).start()
    assert [s.to_sec() for s in ticker.wait()] == pytest.approx([0.01])


def test_synchronous_publishers_set_tcp_nodelay_on_every_connection():
    import socket
    import types
    from apf_explorer.simrate import _NoDelay
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    client = socket.create_connection(server.getsockname())
    accepted, _ = server.accept()
    try:
        assert accepted.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY) == 0
        listener = _NoDelay()
        listener.publisher = types.SimpleNamespace(impl=types.SimpleNamespace(
            connections=[types.SimpleNamespace(socket=accepted),
                         types.SimpleNamespace(socket=None)]))    # a closed connection
        listener.peer_subscribe("/odom", None, None)
        assert accepted.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY) == 1
    finally:
        for s in (client, accepted, server):
            s.close()


# ---- the recorder's thinned connections (config/record.yaml's rates) -----------------

def test_thinning_keeps_the_first_message_of_each_tick_phase_locked():
    from apf_explorer.simrate import Thinning
    th = Thinning(50.0)
    kept = [k for k in range(400) if th.due(k / 200.0)]          # 200 Hz stamps, 2 s
    assert kept == list(range(0, 400, 4))                         # t = 0, 0.02, 0.04 ...
    th = Thinning(50.0)
    kept = [k for k in range(300) if th.due(k / 150.0)]           # 150 Hz: not a multiple
    assert len(kept) == 100 and kept[:4] == [0, 3, 6, 9]
    assert all(k / 150.0 >= i * 0.02 - 1e-9 for i, k in enumerate(kept))
    th = Thinning(10.0)                                           # a reset: time goes back
    assert th.due(5.0) and not th.due(5.05) and th.due(0.0) and not th.due(0.05)
    assert th.due(0.1)
    with pytest.raises(ValueError):
        Thinning(0.0)


def test_thinned_connection_reads_the_header_stamp_or_the_clock():
    import struct
    import types
    from apf_explorer.simrate import _ThinnedConnection
    sent = []
    inner = types.SimpleNamespace(write_data=lambda d: sent.append(d) or True,
                                  endpoint_id="/mission_recorder", fileno=lambda: 7)
    conn = _ThinnedConnection(inner, 50.0, has_header=True)
    for k in range(20):                     # length, seq, secs, nsecs: 200 Hz stamps
        t = 3.0 + k * 0.005
        secs = int(t)
        conn.write_data(struct.pack("<IIII", 12, k, secs, int(round((t - secs) * 1e9))))
    assert len(sent) == 5 and conn.forwarded == 5 and conn.dropped == 15
    assert conn.endpoint_id == "/mission_recorder" and conn.fileno() == 7
    assert conn == inner and inner in [conn]            # rospy removes it by the transport
    now = [0.0]
    sent.clear()
    conn = _ThinnedConnection(inner, 50.0, has_header=False, clock=lambda: now[0])
    for k in range(10):                     # a headerless 100 Hz topic: the node's time
        now[0] = k * 0.01
        conn.write_data(b"\x08\x00\x00\x00" + bytes(8))
    assert len(sent) == 5


def test_only_subscribers_that_asked_are_thinned_at_their_rate_for_the_topic():
    import threading
    import types
    from apf_explorer.simrate import _NoDelay, _ThinnedConnection, requested_rate
    assert requested_rate("/imu", {"/imu": 50}) == 50.0
    assert requested_rate("imu", {"/imu": 50}) == 50.0
    assert requested_rate("/imu", {"imu": 50}) == 50.0
    assert requested_rate("/odom", {"/imu": 50}) is None
    assert requested_rate("/imu", {"/imu": 0}) is None
    assert requested_rate("/imu", {"/imu": True}) is None
    assert requested_rate("/imu", None) is None
    conns = [types.SimpleNamespace(socket=None, endpoint_id=e, write_data=lambda d: True)
             for e in ("/odometry", "/mission_recorder", "/record_99")]
    tables = {"/mission_recorder": {"/imu": 50.0}, "/odometry": {"/odom": 10.0}}
    asked = []

    def rates(caller):
        asked.append(caller)
        return tables.get(caller)

    impl = types.SimpleNamespace(connections=list(conns), c_lock=threading.Lock())
    listener = _NoDelay(get_rates=rates)
    listener.publisher = types.SimpleNamespace(impl=impl, data_class=types.SimpleNamespace(
        _has_header=True))
    listener.peer_subscribe("/imu", None, None)
    kinds = [type(c).__name__ for c in impl.connections]
    assert kinds == ["SimpleNamespace", "_ThinnedConnection", "SimpleNamespace"]
    assert impl.connections[1]._connection is conns[1]
    assert impl.connections[1]._thinning.period == pytest.approx(0.02)
    assert sorted(asked) == ["/mission_recorder", "/odometry", "/record_99"]
    listener.peer_subscribe("/imu", None, None)   # a later connection: each read once
    assert len(asked) == 3 and isinstance(impl.connections[1], _ThinnedConnection)


class _ClockCond:
    """A stand-in for rospy's time condition: each wait is one /clock message ``step``
    [ns] later, so a sleep's wake-ups are the same on any machine."""

    def __init__(self, step):
        self.step = step

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def wait(self, timeout=None):
        t = rospy.rostime.get_rostime()
        set_sim_time(rospy.Time(nsecs=t.secs * 1000000000 + t.nsecs + self.step))


def _wakeups(make_rate, work_ns, monkeypatch, step=1000000, start=3000000000):
    """Simulated times [ns] after each sleep of a loop whose i-th cycle takes
    ``work_ns[i]`` of simulated time, clock messages every ``step`` ns."""
    monkeypatch.setattr(rospy.rostime, "get_rostime_cond", lambda: _ClockCond(step))
    set_sim_time(rospy.Time(nsecs=start))
    rate = make_rate(100.0)
    out = []
    for w in work_ns:
        t = rospy.rostime.get_rostime()
        set_sim_time(rospy.Time(nsecs=t.secs * 1000000000 + t.nsecs + w))
        rate.sleep()
        t = rospy.rostime.get_rostime()
        out.append(t.secs * 1000000000 + t.nsecs)
    return out


def test_sim_rate_wakes_when_rospy_rate_does(sim_clock, monkeypatch):
    # on time, a late cycle (15 ms of a 10 ms period), one three periods late (reset),
    # then on time again; clock messages every 1 ms and, second case, every 5 ms
    work = [2000000, 2000000, 15000000, 1000000, 1000000, 35000000, 3000000, 0, 9999999]
    for step in (1000000, 5000000):
        ours = _wakeups(SimRate, work, monkeypatch, step)
        theirs = _wakeups(rospy.Rate, work, monkeypatch, step)
        assert ours == theirs
        if step == 1000000:      # every period on the tick; late by 15: the next is 3.035;
            assert ours[:6] == [3010000000, 3020000000, 3035000000, 3040000000, 3050000000,
                                3085000000]      # ... 3 periods late: starts again there
            assert ours[6] == 3095000000


def test_sim_rate_tick_is_the_grid_the_loop_woke_for(sim_clock, monkeypatch):
    """A cycle that runs late (the clock has moved on) keeps its tick: the ticks are
    3.00, 3.01, 3.02, ... whatever the clock read after each sleep, until a cycle two
    periods late starts a new grid at its own time."""
    monkeypatch.setattr(rospy.rostime, "get_rostime_cond", lambda: _ClockCond(1000000))
    set_sim_time(rospy.Time(nsecs=3000000000))
    rate = SimRate(100.0)
    ticks, clocks = [rate.tick], []
    for w in [2000000, 15000000, 1000000, 1000000, 35000000, 3000000]:
        t = rospy.rostime.get_rostime()
        set_sim_time(rospy.Time(nsecs=t.secs * 1000000000 + t.nsecs + w))
        rate.sleep()
        ticks.append(rate.tick)
        clocks.append(rospy.get_time())
    assert ticks[:5] == pytest.approx([3.0, 3.01, 3.02, 3.03, 3.04], abs=1e-9)
    assert clocks[1] == pytest.approx(3.025)     # the clock read 3.025 for tick 3.02
    assert len(set(ticks)) == len(ticks)         # no stamp twice
    # 35 ms of work from 3.04: three periods late, a new grid from 3.075
    assert ticks[5:] == pytest.approx([3.075, 3.085], abs=1e-9)


def test_sim_rate_raises_as_rospy_when_time_moves_back(sim_clock, monkeypatch):
    class Back(_ClockCond):
        def wait(self, timeout=None):
            set_sim_time(rospy.Time.from_sec(1.0))
    monkeypatch.setattr(rospy.rostime, "get_rostime_cond", lambda: Back(0))
    set_sim_time(rospy.Time.from_sec(5.0))
    rate = SimRate(100.0)
    with pytest.raises(rospy.exceptions.ROSTimeMovedBackwardsException):
        rate.sleep()
    with pytest.raises(ValueError):
        SimRate(0.0)


def test_due_returns_each_tick_once_without_blocking():
    ticker = SimTicker(200.0)
    assert ticker.due(1.0) == []                 # the first call sets the grid
    assert ticker.due(1.004) == []
    assert [t.to_sec() for t in ticker.due(1.005)] == pytest.approx([1.005])
    assert ticker.due(1.005) == []               # the same clock again: nothing new
    # a stall: the missed ticks, each with its own stamp
    assert [t.to_sec() for t in ticker.due(1.0201)] == pytest.approx([1.01, 1.015, 1.02])
    with pytest.raises(TimeJumpedBack):
        ticker.due(0.5)
    assert ticker.due(0.5) == []                 # started again on the new time line


def test_a_message_no_thinned_subscriber_would_take_is_not_serialised(monkeypatch):
    """The synchronous publisher leaves out (without serialising) the messages that every
    one of its connections, all thinned, would drop; the subscribers get exactly what
    they got before. Never with an unthinned subscriber, nor for a latched topic."""
    import io
    import struct
    import types
    from nav_msgs.msg import Odometry
    from tf2_msgs.msg import TFMessage
    from apf_explorer.simrate import _publish_only_wanted, _ThinnedConnection

    serialised = []

    def fake_publisher(data_class, conns, latch=False):
        impl = types.SimpleNamespace(connections=conns, is_latch=latch, seq=0,
                                     acquire=lambda: None, release=lambda: None)
        pub = types.SimpleNamespace(data_class=data_class, impl=impl)

        def rospy_publish(msg):            # what rospy does: number, serialise, write
            impl.seq += 1
            if data_class._has_header:
                msg.header.seq = impl.seq
            buff = io.BytesIO()
            msg.serialize(buff)
            data = struct.pack("<I", buff.tell()) + buff.getvalue()
            serialised.append(data)
            for c in pub.impl.connections:
                c.write_data(data)
        pub.publish = rospy_publish
        return _publish_only_wanted(pub)

    def run(data_class, conns, latch=False, stamped=True):
        serialised.clear()
        pub = fake_publisher(data_class, conns, latch)
        for k in range(200):                                   # 200 Hz, 1 s
            t = 2.0 + k * 0.005
            msg = data_class()
            if stamped:
                msg.header.stamp = rospy.Time.from_sec(t)
            else:
                monkeypatch.setattr(rospy, "get_time", lambda t=t: t)
            pub.publish(msg)
        return len(serialised)

    def inner():
        sent = []
        return sent, types.SimpleNamespace(write_data=lambda d: sent.append(d) or True)

    (a, ia), (b, ib) = inner(), inner()
    thinned = [_ThinnedConnection(ia, 40.0, True), _ThinnedConnection(ib, 5.0, True)]
    assert run(Odometry, thinned) == 40                        # the 5 Hz ticks are in those
    assert len(a) == 40 and len(b) == 5
    seqs = [struct.unpack_from("<I", d, 4)[0] for d in a]      # numbered as if all were sent
    assert seqs == list(range(1, 201, 5))
    assert thinned[0].dropped == 0                             # none serialised for nothing
    (a, ia), (c, ic) = inner(), inner()
    assert run(Odometry, [_ThinnedConnection(ia, 40.0, True), ic]) == 200   # one takes all
    assert len(a) == 40 and len(c) == 200
    (a, ia), = [inner()]
    assert run(Odometry, [_ThinnedConnection(ia, 40.0, True)], latch=True) == 200
    assert len(a) == 40
    (a, ia), = [inner()]                                       # no header: the node's time
    conn = _ThinnedConnection(ia, 40.0, False, clock=lambda: rospy.get_time())
    assert conn.takes(None)                                    # the connection's own clock
    assert run(TFMessage, [conn], stamped=False) == 40 and len(a) == 40
