"""Lockstep: holds time while a topic lags, releases a silent one, reads raw stamps."""
import struct
import threading
import time

from apf_explorer.sim.lockstep import Lockstep, header_stamp


def test_header_stamp_from_raw_bytes():
    buff = struct.pack("<III", 7, 12, 500000000) + b"\x05\x00\x00\x00odom"
    assert header_stamp(buff) == 12.5


def test_waits_for_a_lagging_topic_until_it_catches_up():
    lock = Lockstep(["/odom"], slack=0.02, timeout=5.0)
    lock.wait(10.0)                         # not published yet: not waited for
    lock.update("/odom", 1.0)
    assert lock.lagging(1.015, time.monotonic()) is None
    assert lock.lagging(1.05, time.monotonic()) == "/odom"
    threading.Timer(0.2, lock.update, args=("/odom", 1.04)).start()
    start = time.monotonic()
    lock.wait(1.05)
    assert time.monotonic() - start >= 0.15


def test_silent_topic_is_released_then_counts_again():
    lock = Lockstep(["/a"], slack=0.01, timeout=0.2)
    lock.update("/a", 1.0)
    start = time.monotonic()
    lock.wait(5.0)                          # released after the timeout
    assert 0.15 <= time.monotonic() - start
    assert "/a" in lock.released
    lock.update("/a", 5.0)
    assert "/a" not in lock.released and lock.lagging(5.5, time.monotonic()) == "/a"
    lock.reset()
    assert lock.lagging(100.0, time.monotonic()) is None


def test_a_frame_topic_has_its_own_slack():
    """A topic published once per camera frame (0.1 s) with a slack of one frame period
    plus the common one: time runs on to the next frame, not to the one after."""
    lock = Lockstep(["/setpoint", "/frames"], slack=0.02, timeout=5.0,
                    slacks={"/frames": 0.12})
    lock.update("/setpoint", 1.2)
    lock.update("/frames", 1.0)
    now = time.monotonic()
    assert lock.lagging(1.1, now) is None          # the next frame may be published
    assert lock.lagging(1.115, now) is None
    assert lock.lagging(1.13, now) == "/frames"    # not the one after it
    lock.update("/frames", 1.1)
    assert lock.lagging(1.2, now) is None
    assert lock.lagging(1.25, now) == "/setpoint"  # the others keep the common slack


def test_a_frame_topic_counts_from_the_start_of_time():
    lock = Lockstep(["/frames"], slack=0.02, timeout=5.0, slacks={"/frames": 0.12})
    assert lock.lagging(0.5, time.monotonic()) is None   # not counted: not published yet
    lock.count_from(["/frames", "/unknown"], 0.0)
    assert lock.lagging(0.1, time.monotonic()) is None
    assert lock.lagging(0.13, time.monotonic()) == "/frames"
    assert "/unknown" not in lock.latest
    lock.update("/frames", 0.1)
    lock.count_from(["/frames"], 0.0)                     # a stamp it has is kept
    assert lock.latest["/frames"][0] == 0.1


def test_a_stamp_from_before_a_reset_is_ignored():
    """After simulated time went back, a node still on the old time line sends a stamp
    later than the new time: taken, it would let the simulator run free until the new
    time caught up with it."""
    lock = Lockstep(["/frames"], slack=0.02, timeout=5.0, slacks={"/frames": 0.12})
    lock.update("/frames", 57.2, now=57.25)
    lock.reset()
    lock.count_from(["/frames"], 0.0)
    assert lock.update("/frames", 57.3, now=0.01) is False       # the old frame, late
    assert lock.latest["/frames"][0] == 0.0
    assert lock.lagging(0.13, time.monotonic()) == "/frames"     # still held for frame 0
    assert lock.update("/frames", 0.1, now=0.1) is True           # a stamp of now counts
    assert lock.lagging(0.2, time.monotonic()) is None
