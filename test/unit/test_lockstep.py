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
