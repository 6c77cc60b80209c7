"""SimTicker: every tick boundary of simulated time is returned once, also after a stall."""
import threading
import time

import pytest
import rospy
import rospy.rostime

from apf_explorer.simrate import SimTicker, TimeJumpedBack


@pytest.fixture
def sim_clock():
    rospy.rostime.set_rostime_initialized(True)

    def set_time(t):
        rospy.rostime._set_rostime(rospy.Time.from_sec(t))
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
