"""The navigation node's stale-input stop and controller cycle
(apf_explorer.navigation.safety), without ROS: a 100 Hz controller loop in simulated
time fed with 200 Hz odometry and 40 Hz scans (the simulator's rates, config/sim.yaml).

Bound (issue 5 and the navigation brief): inputs older than stale_timeout = 0.3 s stop
both wheels; the zero command must come within 0.1 s of simulated time after the limit.
An input missing for max_stale_time = 30 s is lost for good: the mission ends with a
reason naming it (review of issues 5/9: it never ended before).
"""
import threading
import time

import pytest

from apf_explorer.navigation.controller import IoLinController
from apf_explorer.navigation.mission import Command
from apf_explorer.navigation.safety import CatchUp, InputWatch, control_cycle

LIMIT = 0.3          # [s] config/navigation.yaml stale_timeout
GIVE_UP = 30.0       # [s] config/navigation.yaml max_stale_time
REACTION = 0.1       # [s] the stop must follow the limit within this
ODOM_DT, SCAN_DT, CTRL_DT = 1 / 200.0, 1 / 40.0, 1 / 100.0


def run(t_end, scan_ok=lambda t: True, odom_ok=lambda t: True, scan_delay=lambda t: 0.0,
        command=None, on_cycle=None):
    """Step the loop from 0 to ``t_end``; returns [(t, CycleOutput, detail)] and the last
    receipt time of each input. ``on_cycle(now, watch)`` is called after every cycle."""
    watch = InputWatch(LIMIT, ('/odom', '/scan'), report_period=2.0, give_up=GIVE_UP)
    ctrl = IoLinController(max_wheel_speed=9.0, max_wheel_accel=30.0)
    # setpoint far ahead: the wheels run near their limit until the stop
    cmd = command or Command('track', (5.0, 0.0), (1.0, 0.0))
    out, last = [], {'/odom': None, '/scan': None}
    n_odom = n_scan = 0
    k = 0
    while k * CTRL_DT <= t_end + 1e-9:
        now = k * CTRL_DT
        while n_odom * ODOM_DT <= now + 1e-9:
            t = n_odom * ODOM_DT
            if odom_ok(t):
                watch.seen('/odom', t, t)
                last['/odom'] = t
            n_odom += 1
        while n_scan * SCAN_DT <= now + 1e-9:
            t = n_scan * SCAN_DT
            if scan_ok(t):
                watch.seen('/scan', t, t - scan_delay(t))
                last['/scan'] = t
            n_scan += 1
        res = control_cycle(now, CTRL_DT, watch, ctrl, (cmd, last['/scan']), (0.0, 0.0, 0.0))
        out.append((now, res, watch.status_detail()))
        if on_cycle is not None:
            on_cycle(now, watch)
        k += 1
    return out, last


def first(out, pred, after=0.0):
    return next(((t, r, d) for t, r, d in out if t >= after and pred(r, d)), None)


@pytest.mark.parametrize("which", ['/scan', '/odom'])
def test_stale_input_stops_both_wheels_within_0p1_s_of_the_limit_then_resumes(which):
    gap = (3.0, 5.0)
    missing = lambda t: not gap[0] < t < gap[1]          # noqa: E731
    kw = {'scan_ok': missing} if which == '/scan' else {'odom_ok': missing}
    out, _ = run(6.0, **kw)
    # running before the gap, near the wheel-speed limit
    before = [r for t, r, _ in out if 1.0 < t < gap[0]]
    assert all(r.event is None and abs(r.w_left) > 5.0 for r in before)
    # the last message before the gap
    dt_in = SCAN_DT if which == '/scan' else ODOM_DT
    last = max(k * dt_in for k in range(int(gap[0] / dt_in) + 2) if k * dt_in <= gap[0])
    t_stop, r, detail = first(out, lambda r, d: r.event == 'stop')
    assert last + LIMIT - 1e-9 < t_stop <= last + LIMIT + REACTION
    # both wheels at zero at once (the rate limiter is bypassed), and they stay there
    assert r.w_left == 0.0 and r.w_right == 0.0 and r.latency is None
    held = [r for t, r, _ in out if t_stop <= t < gap[1]]
    assert all(r.w_left == 0.0 and r.w_right == 0.0 for r in held)
    assert detail.startswith("no %s for 0.3 s" % which), detail
    # the cycle before the stop still drove
    prev = [r for t, r, _ in out if t < t_stop][-1]
    assert prev.w_left != 0.0
    # fresh data again: resumes at the next cycle, the status goes back (detail None)
    t_res, r, detail = first(out, lambda r, d: r.event == 'resume')
    assert gap[1] <= t_res <= gap[1] + REACTION and detail is None
    after = [r for t, r, _ in out if t > t_res + 0.5]
    assert after and all(abs(r.w_left) > 5.0 for r in after)


def test_late_stamps_count_as_stale_and_never_received_input_after_the_limit():
    # scans arriving on time but stamped 0.5 s late from t = 1 s on are as stale as
    # missing ones: the newest data is then the scan of t = 1 s, for good
    out, _ = run(2.0, scan_delay=lambda t: 0.5 if t > 1.0 else 0.0)
    t_stop, r, _ = first(out, lambda r, d: r.event == 'stop')
    assert 1.0 + LIMIT - 1e-9 < t_stop <= 1.0 + LIMIT + REACTION and r.w_left == 0.0
    assert first(out, lambda r, d: r.event == 'resume') is None
    # a stamp in the future counts from its receipt: never stale while it arrives
    out, _ = run(2.0, scan_delay=lambda t: -5.0)
    assert first(out, lambda r, d: r.event == 'stop') is None
    # no scan ever: stopped once the limit has passed since the start
    out, _ = run(1.0, scan_ok=lambda t: False)
    t_stop, r, detail = first(out, lambda r, d: r.event == 'stop')
    assert LIMIT < t_stop <= LIMIT + REACTION and detail.startswith("no /scan yet")
    assert all(r.w_left == 0.0 and r.latency is None for t, r, _ in out if t >= t_stop)


def test_status_detail_refreshes_its_age_every_report_period():
    out, _ = run(7.0, scan_ok=lambda t: t < 1.0)
    details = [d for t, r, d in out if d is not None]
    shown = sorted(set(details), key=details.index)
    # the first one at the limit, then about every 2 s (report_period)
    assert [s.split(' for ')[1].split(' s')[0] for s in shown] == ['0.3', '2.3', '4.3']


def test_latency_is_now_minus_the_stamp_of_the_scan_behind_the_command():
    out, last = run(1.0)
    lat = [(t, r.latency) for t, r, _ in out if r.latency is not None]
    assert len(lat) == len(out)
    # the newest scan is at most one scan period old at a 100 Hz cycle
    assert all(-1e-9 <= v < SCAN_DT + 1e-9 for _, v in lat)
    # rotation and stop commands from a planner step carry it too; no command: none
    watch = InputWatch(LIMIT)
    watch.seen('/odom', 0.0, 0.0)
    watch.seen('/scan', 0.0, 0.0)
    ctrl = IoLinController()
    r = control_cycle(0.05, CTRL_DT, watch, ctrl, (Command('rotate', w=0.5), 0.02),
                      (0.0, 0.0, 0.0))
    assert r.latency == pytest.approx(0.03) and r.w_right > 0.0 > r.w_left
    r = control_cycle(0.06, CTRL_DT, watch, ctrl, None, (1.0, 2.0, 0.0))
    assert r.latency is None and (r.w_left, r.w_right) == (0.0, 0.0) and r.sp_q == (1.0, 2.0)


def lost_times(**kw):
    """Run the loop; returns (out, [(t, reason)] of the cycles where the watch says lost)."""
    lost = []
    out, _ = run(on_cycle=lambda now, w: lost.append((now, w.lost(now))) if w.lost(now) else None,
                 **kw)
    return out, lost


def test_input_lost_for_good_gives_the_reason_after_max_stale_time():
    # /odom stops at 2 s for good: the wheels stop at once (0.3 s) and stay stopped; the
    # mission is to end (the planner aborts it with this reason) 30 s after its last message
    out, lost = lost_times(t_end=2.0 + GIVE_UP + 0.5, odom_ok=lambda t: t <= 2.0)
    t_lost, reason = lost[0]
    assert 2.0 + GIVE_UP < t_lost <= 2.0 + GIVE_UP + 0.011, t_lost   # the next 100 Hz cycle
    assert reason.startswith("no /odom for 30.0 s (simulated"), reason
    assert all(t >= t_lost for t, _ in lost)                     # not before, then on
    assert all(r.w_left == 0.0 == r.w_right for t, r, _ in out if t >= 2.0 + LIMIT + REACTION)
    # never received: counted from the start
    _, lost = lost_times(t_end=GIVE_UP + 0.5, scan_ok=lambda t: False)
    assert GIVE_UP < lost[0][0] <= GIVE_UP + 0.011 and lost[0][1].startswith("no /scan yet")


def test_gaps_shorter_than_max_stale_time_only_stop_the_wheels():
    # the scan comes back for 1 s every 20 s: stopped again and again, never lost
    out, lost = lost_times(t_end=70.0, scan_ok=lambda t: t % 20.0 < 1.0)
    assert not lost
    assert sum(1 for _, r, _ in out if r.event == 'stop') == 4
    # no give_up: never lost; a give_up not above the limit is refused
    watch = InputWatch(LIMIT)
    assert watch.lost(1000.0) is None
    with pytest.raises(ValueError):
        InputWatch(LIMIT, give_up=LIMIT)


def test_an_input_with_a_wall_limit_is_stale_only_when_late_in_both_times():
    """The ArUco id list (no lockstep holds the simulator for it): a detector that lags a
    fast simulator by seconds of simulated time but not of wall time is not stale; one
    that stopped (late in both) is, and is lost past give_up."""
    wall = [0.0]
    watch = InputWatch(0.3, ('/odom', '/ids'), give_up=3.0, limits={'/ids': 1.0},
                       wall_limits={'/ids': 1.0}, wall_clock=lambda: wall[0])
    watch.seen('/odom', 0.0, 0.0)
    watch.seen('/ids', 0.0)
    # 5 s simulated in 0.5 s wall (real-time factor 10), the list not renewed: lagging
    watch.seen('/odom', 5.0, 5.0)
    wall[0] = 0.5
    assert watch.stale(5.0) is None and watch.lost(5.0) is None
    # 1.2 s wall without a list: now late in both
    wall[0] = 1.2
    assert watch.stale(5.0) == ('/ids', 5.0)
    assert watch.lost(5.0).startswith('no /ids for 5.0 s')
    # a list again: fresh; and an input without a wall limit is stale on simulated time
    watch.seen('/ids', 5.0)
    assert watch.stale(5.0) is None
    assert watch.stale(5.4) == ('/odom', pytest.approx(0.4))


# -- the controller's wait for inputs still on their way (safety.CatchUp, issue 15) ----------
# A loaded machine let a receiving thread fall behind the node's clock by more than the stop
# limit while its messages waited in the socket: false stops in healthy runs. These tests
# use real threads and a simulated clock that a lockstep holds (it stays put) or not.
class _Clock:
    def __init__(self, t):
        self.t = t

    def __call__(self):
        return self.t


def _catchup(wall_limit=1.0, hold=0.1):
    watch = InputWatch(LIMIT, ('/odom', '/scan'), report_period=2.0, give_up=GIVE_UP)
    watch.seen('/odom', 0.0, 0.0)
    watch.seen('/scan', 0.0, 0.0)
    lock = threading.Lock()
    return watch, CatchUp(watch, ('/odom', '/scan'), hold, wall_limit), lock, \
        threading.Condition(lock)


def _deliver_later(lock, cond, watch, catchup, name, stamp, delay):
    def send():
        time.sleep(delay)
        with lock:
            watch.seen(name, stamp, stamp)
            catchup.seen(name)
            cond.notify_all()
    th = threading.Thread(target=send, daemon=True)
    th.start()
    return th


def test_catchup_waits_for_a_late_message_and_no_false_stop_follows():
    watch, catchup, lock, cond = _catchup()
    clock = _Clock(0.25)           # held by the lockstep; /odom and /scan read up to 0.0
    ths = [_deliver_later(lock, cond, watch, catchup, '/odom', 0.25, 0.05),
           _deliver_later(lock, cond, watch, catchup, '/scan', 0.25, 0.15)]
    with lock:
        spent = catchup.wait(cond, clock, lambda: False)
    for th in ths:
        th.join()
    assert 0.1 <= spent < 0.9, spent          # until the later (scan) one came
    assert catchup.waits == 1 and catchup.gave_up == 0
    clock.t = 0.35                 # past the 0.3 s limit from 0.0: no stop, the data came
    assert watch.check(clock.t) is None and not watch.active


def test_catchup_does_not_wait_for_messages_received_before_its_clock_moved():
    """A deadlock seen in bench/rtf (a 1 s give-up, the whole stack held): /odom stamped
    48.000 .. 48.030 arrived while this node's clock still read 47.990, then the clock
    jumped to 48.030. Counted from their receipt (47.990) they are 0.04 old, above the
    30 ms hold age, but nothing newer can come: the odometry needs the simulator's next
    tick, and the lockstep holds the simulator for this cycle's setpoint. The wait reads
    the stamps: the 48.030 message is here, nothing to wait for."""
    watch = InputWatch(LIMIT, ('/odom', '/scan'), report_period=2.0, give_up=GIVE_UP)
    for k in range(7):
        watch.seen('/odom', 47.990, 48.0 + 0.005 * k)
    watch.seen('/scan', 47.990, 48.0)
    catchup = CatchUp(watch, ('/odom', '/scan'), {'/odom': 0.03, '/scan': 0.1}, 1.0)
    assert watch.age('/odom', 48.030) == pytest.approx(0.04)    # the stop's age: receipt
    assert catchup.lagging(48.030) == []
    cond = threading.Condition(threading.Lock())
    with cond:
        assert catchup.wait(cond, lambda: 48.030, lambda: False) == 0.0
    assert catchup.lagging(48.065) == ['/odom']     # the newest, 48.030, is 35 ms old


def test_catchup_without_the_wait_the_same_lag_is_a_stop():
    """The case the wait exists for: the same timing with no wait stops the wheels."""
    watch, _, _, _ = _catchup()
    assert watch.check(0.35) == 'stop'


def test_catchup_gives_up_on_a_dead_input_once_and_its_stop_still_comes():
    watch, catchup, lock, cond = _catchup(wall_limit=0.2)
    clock = _Clock(0.15)
    watch.seen('/odom', 0.15, 0.15)           # /odom fine, /scan dead since 0.0
    with lock:
        spent = catchup.wait(cond, clock, lambda: False)
    assert 0.2 <= spent < 0.8 and catchup.gave_up == 1
    with lock:                                 # not waited for again
        assert catchup.wait(cond, clock, lambda: False) == 0.0
    assert catchup.waits == 1
    watch.seen('/odom', 0.31, 0.31)
    assert watch.check(0.31) == 'stop' and watch.stale_input == '/scan'
    # it returns: waited for again when late later
    watch.seen('/scan', 0.4, 0.4)
    catchup.seen('/scan')
    watch.seen('/odom', 0.55, 0.55)
    assert catchup.lagging(0.55) == ['/scan']


def test_catchup_ends_at_the_stop_limit_when_simulated_time_runs_on():
    """No lockstep: time goes on while the controller waits; the wait ends when the age
    reaches the stop limit (not the long wall limit), and the stop follows."""
    watch, catchup, lock, cond = _catchup(wall_limit=30.0)
    clock = _Clock(0.2)
    watch.seen('/odom', 0.2, 0.2)

    def run_on():
        while clock.t < 1.0:
            time.sleep(0.005)
            clock.t += 0.01
    th = threading.Thread(target=run_on, daemon=True)
    th.start()
    with lock:
        spent = catchup.wait(cond, clock, lambda: False)
    assert spent < 5.0 and catchup.gave_up == 0
    assert watch.age('/scan', clock.t) > LIMIT
    th.join()


def test_catchup_does_not_wait_for_fresh_or_never_received_inputs():
    watch, catchup, lock, cond = _catchup()
    with lock:
        assert catchup.wait(cond, _Clock(0.05), lambda: False) == 0.0
    assert catchup.waits == 0
    fresh = InputWatch(LIMIT, ('/odom', '/scan'))
    never = CatchUp(fresh, ('/odom', '/scan'), 0.1, 1.0)
    assert never.lagging(0.2) == []           # the start-up wait is the node's own


def test_catchup_holds_each_input_to_its_own_age():
    """/odom is held to 30 ms (the lockstep's hold on the odometry), /scan to 0.1 s."""
    watch = InputWatch(LIMIT, ('/odom', '/scan'))
    watch.seen('/odom', 1.0, 1.0)
    watch.seen('/scan', 1.0, 1.0)
    catchup = CatchUp(watch, ('/odom', '/scan'), {'/odom': 0.03, '/scan': 0.1}, 1.0)
    assert catchup.lagging(1.02) == []
    assert catchup.lagging(1.05) == ['/odom']
    assert catchup.lagging(1.15) == ['/odom', '/scan']
