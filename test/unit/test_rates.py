"""apf_explorer.bench.rates: loop rates in a window, missed ticks, latency (bench/rates)."""
import numpy as np
import pytest

from apf_explorer.bench import rates
from apf_explorer.analysis.bag import Bag, Series


def series(topic, t, stamped=True, t_recv=None, **fields):
    t = np.asarray(t, dtype=float)
    recv = t if t_recv is None else np.asarray(t_recv, dtype=float)
    return Series(topic, "x/Y", t, recv, stamped,
                  {k: np.asarray(v) for k, v in fields.items()})


def test_rate_of_a_regular_loop_and_of_one_missing_ticks():
    t = np.arange(0, 2001) * 0.005                       # 200 Hz for 10 s
    row = rates.rate_row("/odom", "odometry", 200.0, t, 1.0, 9.0, "header stamps")
    assert row.rate == pytest.approx(200.0) and row.ok
    assert (row.missed_ticks, row.repeats, row.messages) == (0, 0, 1601)
    slow = np.delete(t, np.arange(1, len(t), 20))        # every 20th tick lost: -5 %
    row = rates.rate_row("/odom", "odometry", 200.0, slow, 1.0, 9.0, "header stamps")
    assert row.rate == pytest.approx(190.0, rel=2e-3) and not row.ok
    assert row.missed_ticks == 80
    twice = np.sort(np.r_[t, t[::100]])                  # repeated stamps
    assert rates.tick_faults(twice, 200.0) == (0, 21)


def test_two_percent_bounds():
    for rate, ok in ((98.1, True), (101.9, True), (97.9, False), (102.1, False)):
        t = np.arange(0, int(rate * 10) + 1) / rate
        assert rates.rate_row("/a", "a", 100.0, t, 0.0, 10.0, "").ok is ok, rate
    assert not rates.rate_row("/a", "a", 100.0, [], 0.0, 10.0, "").ok


def test_rate_rows_from_a_bag_and_extra_times():
    t = np.arange(0, 801) * 0.025                        # 40 Hz for 20 s
    cmd = np.arange(0, 2001) * 0.01
    bag = Bag("x.bag", {"/scan": series("/scan", t),
                        "/left_wheel_velocity_controller/command":
                            series("/left", cmd, stamped=False, data=np.zeros(len(cmd))),
                        rates.LATENCY: series(rates.LATENCY, cmd, stamped=False,
                                              data=np.linspace(0.01, 0.03, len(cmd)))},
              {}, 0.0, 20.0)
    rows = rates.rate_rows(bag, 2.0, 18.0, {rates.CAMERA: (np.arange(0, 201) * 0.1, "live")})
    by = {r.topic: r for r in rows}
    assert by["/scan"].ok and by["/scan"].time_base == "header stamps"
    assert by["/left_wheel_velocity_controller/command"].time_base == "receive times"
    assert by[rates.CAMERA].ok and by[rates.CAMERA].rate == pytest.approx(10.0)
    assert by["/odom"].messages == 0 and not by["/odom"].ok
    assert [r.topic for r in rates.failures(rows)] == [
        "/odom", "/navigation/apf_force", "/navigation/setpoint",
        "/right_wheel_velocity_controller/command", "/imu",
        "/joint_states"]
    lat = rates.latency_from_bag(bag, 2.0, 18.0)
    assert lat.count == 1601 and lat.mean == pytest.approx(0.02)
    assert lat.max == pytest.approx(0.01 + 0.02 * 1800 / 2000) and lat.p95 < lat.max
    lines = rates.format_rows(rows, lat)
    assert "MISSING" in lines[1] and "p95" in lines[-1]
    # the bag's stamped topic is measured on its receive times too (here = the stamps);
    # an unstamped one has only its receive times, and no lag
    assert by["/scan"].recv_rate == pytest.approx(40.0) and by["/scan"].lag.max == 0.0
    left = by["/left_wheel_velocity_controller/command"]
    assert left.recv_rate is None and left.lag is None and left.recv_max_gap is None
    assert by[rates.CAMERA].recv_rate is None       # no receive times given for it
    js = rates.rows_json(rows, lat)
    assert js["all_ok"] is False and js["scan_to_command_latency_s"]["count"] == 1601
    assert rates.latency_stats([np.nan]).count == 0


def test_receive_times_show_late_and_bursty_cycles():
    """Stamps of a ticker at exactly 200 Hz; the messages themselves arrive in bursts of
    ten every 50 ms (up to 45 ms late), or later and later (the loop falls behind)."""
    t = np.arange(0, 2001) * 0.005                           # 10 s
    burst = np.ceil(t / 0.05 - 1e-9) * 0.05                  # each at the next 50 ms mark
    bag = Bag("b.bag", {"/odom": series("/odom", t, t_recv=burst)}, {}, 0.0, 10.0)
    row = rates.rate_rows(bag, 1.0, 9.0, goals=(("/odom", "odometry", 200.0),))[0]
    assert row.rate == pytest.approx(200.0) and row.missed_ticks == 0   # stamps: perfect
    assert row.recv_rate == pytest.approx(200.0, rel=0.01) and row.ok   # the mean holds
    assert row.lag.max == pytest.approx(0.045) and row.lag.mean == pytest.approx(0.0225,
                                                                           abs=1e-3)
    assert row.recv_max_gap == pytest.approx(0.05)
    # falling behind: each message 1 % later than the last -> receive rate 1 % low...
    late = t * 1.01
    bag = Bag("b.bag", {"/odom": series("/odom", t, t_recv=late)}, {}, 0.0, 10.1)
    row = rates.rate_rows(bag, 1.0, 9.0, goals=(("/odom", "odometry", 200.0),))[0]
    assert row.recv_rate == pytest.approx(200.0 / 1.01) and row.ok
    # ... 3 % later: the stamps are still perfect, the loop misses its goal
    bag = Bag("b.bag", {"/odom": series("/odom", t, t_recv=t * 1.03)}, {}, 0.0, 10.3)
    row = rates.rate_rows(bag, 1.0, 9.0, goals=(("/odom", "odometry", 200.0),))[0]
    assert row.rate == pytest.approx(200.0) and not row.ok
    assert row.lag.max == pytest.approx(0.27) and row.recv_ratio == pytest.approx(1 / 1.03)
    js = rates.rows_json([row])
    loop = js["loops"][0]
    assert loop["receive_rate_hz"] == pytest.approx(200.0 / 1.03) and loop["ok"] is False
    assert loop["lag_s"]["max"] == pytest.approx(0.27)
    line = rates.format_rows([row])[1]
    assert "194.17" in line and "270.0 ms" in line and "MISSED" in line


def test_extra_times_with_receive_times():
    stamps = np.arange(0, 101) * 0.1                       # the camera at 10 Hz
    received = stamps + np.where(np.arange(101) % 50 == 0, 0.08, 0.005)  # 3 late
    rows = rates.rate_rows(None, 0.0, 10.0, {rates.CAMERA: (stamps, "live", received)},
                           goals=((rates.CAMERA, "camera", 10.0),))
    row = rows[0]
    assert row.ok and row.recv_rate == pytest.approx(10.0, rel=0.01)
    assert row.lag.max == pytest.approx(0.08) and row.lag.p95 < 0.08
    assert row.recv_max_gap == pytest.approx(0.175)
