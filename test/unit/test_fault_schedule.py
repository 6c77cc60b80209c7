"""Fault schedules without ROS: parsing, validation (one line naming the entry), the
JSON round trip of faults/schedule, and the simulator's windows (sim/faults.py) on the
engine: scan loss, lidar noise, IMU yaw drift and a slipping wheel."""
import json
import math
import os

import numpy as np
import pytest

from apf_explorer.errors import UserError
from apf_explorer.faults import schedule as S
from apf_explorer.geometry import quaternion_yaw
from apf_explorer.sim.faults import SimFaults, install, rotate_yaw

CONFIG = os.path.join(os.path.dirname(__file__), '..', '..', 'config', 'faults.yaml')

GOOD = """
faults:
  - {kind: scan_loss, start: 20.0, duration: 3.0}
  - {kind: odom_loss, start: 40, duration: 2.5}
  - {kind: lidar_noise, start: 0.0, duration: 60.0, sd: 0.05}
  - {kind: imu_drift, start: 10.0, duration: 30.0, rate: -0.002}
  - {kind: wheel_slip, start: 30.0, duration: 1.0}
  - {kind: wheel_slip, start: 30.5, duration: 1.0, wheel: right, friction: 0.1}
  - {kind: kill_node, start: 50.0, node: /odometry}
  - {kind: kill_node, start: 51.0, node: /mobile_navigation_node, signal: sigterm}
  - {kind: reset_simulation, start: 60.0}
"""


def test_good_schedule_parses_with_defaults():
    sched = S.parse_text(GOOD, 'good.yaml')
    assert len(sched) == 9
    scan, odom, noise, drift, slip_l, slip_r, kill1, kill2, reset = sched.faults
    assert (scan.kind, scan.start, scan.duration, scan.end) == ('scan_loss', 20.0, 3.0, 23.0)
    assert odom.start == 40.0 and isinstance(odom.start, float)
    assert noise.options == {'sd': 0.05} and drift.options == {'rate': -0.002}
    assert slip_l.options == {'wheel': 'left', 'friction': S.DEFAULT_SLIP_FRICTION}
    assert slip_r.options == {'wheel': 'right', 'friction': 0.1}
    assert kill1.options == {'node': '/odometry', 'signal': 'KILL'}
    assert kill2.options['signal'] == 'TERM'
    assert reset.duration is None and not reset.is_window
    assert [f.index for f in sched.faults] == list(range(1, 10))
    assert [f.kind for f in sched.events()] == ['kill_node', 'kill_node', 'reset_simulation']
    # windows hold on [start, start + duration)
    assert not scan.active(19.999) and scan.active(20.0) and scan.active(22.999)
    assert not scan.active(23.0)
    assert [f.label() for f in sched.active(30.7)] == ['lidar_noise#3', 'imu_drift#4',
                                                       'wheel_slip#5', 'wheel_slip#6']
    assert not reset.active(60.0)


def test_top_level_list_and_empty():
    assert len(S.parse_text("- {kind: scan_loss, start: 1, duration: 1}\n")) == 1
    assert len(S.parse_text("")) == 0
    assert len(S.parse_text("faults: []\n")) == 0


def test_json_round_trip_keeps_entries_and_indices():
    sched = S.parse_text(GOOD, 'good.yaml')
    back = S.Schedule.from_json(sched.to_json())
    assert [f.to_dict() for f in back.faults] == [f.to_dict() for f in sched.faults]
    assert [f.index for f in back.faults] == [f.index for f in sched.faults]
    assert back.source == 'good.yaml'
    with pytest.raises(S.ScheduleError):
        S.Schedule.from_json('not json')
    # an entry without its index gets its position; a bad index is refused (bool is an
    # int to Python: true would become entry 1)
    entry = {'kind': 'scan_loss', 'start': 1.0, 'duration': 1.0}
    assert S.Schedule.from_json(json.dumps({'faults': [entry]})).faults[0].index == 1
    for index in (True, 0, 2.0, '3', None):
        with pytest.raises(S.ScheduleError, match="index=%r: expected an integer" % (index,)):
            S.Schedule.from_json(json.dumps({'faults': [dict(entry, index=index)]}))


@pytest.mark.parametrize("text, expected", [
    ("- {kind: scan_los, start: 1, duration: 1}", "entry 1 ({kind: scan_los, start: 1, "
     "duration: 1}): kind='scan_los': expected one of scan_loss, odom_loss"),
    ("- {kind: scan_loss, start: 1, duration: 1}\n- {kind: scan_loss, duration: 1}",
     "entry 2 ({kind: scan_loss, duration: 1}): missing start"),
    ("- {kind: scan_loss, start: -1, duration: 1}", "entry 1 ({kind: scan_loss, start: -1, "
     "duration: 1}): start=-1.0: expected a number >= 0"),
    ("- {kind: scan_loss, start: 1}", "entry 1 ({kind: scan_loss, start: 1}): missing duration"),
    ("- {kind: odom_loss, start: 1, duration: 0}", "entry 1 ({kind: odom_loss, start: 1, "
     "duration: 0}): duration=0.0: expected a number > 0"),
    ("- {kind: odom_loss, start: 1, duration: abc}", "duration='abc': expected a finite number"),
    ("- {kind: odom_loss, start: .nan, duration: 1}", "start=nan: expected a finite number"),
    ("- {kind: odom_loss, start: true, duration: 1}", "start=True: expected a finite number"),
    ("- {kind: scan_loss, start: 1, duration: 2, sd: 0.1}",
     "entry 1 ({kind: scan_loss, start: 1, duration: 2, sd: 0.1}): unknown key sd: scan_loss "
     "takes duration, kind, start"),
    ("- {kind: lidar_noise, start: 1, duration: 2}", "entry 1 ({kind: lidar_noise, start: 1, "
     "duration: 2}): lidar_noise needs sd"),
    ("- {kind: lidar_noise, start: 1, duration: 2, sd: -0.1}", "sd=-0.1: expected a number >= 0"),
    ("- {kind: imu_drift, start: 1, duration: 2, rate: 5}", "rate=5.0: expected |rate| <= 1 rad/s"),
    ("- {kind: wheel_slip, start: 1, duration: 1, wheel: middle}",
     "wheel='middle': expected one of left, right, both"),
    ("- {kind: kill_node, start: 1, duration: 1, node: /odometry}",
     "unknown key duration: kill_node takes kind, node, signal, start"),
    ("- {kind: kill_node, start: 1}", "kill_node needs node"),
    ("- {kind: kill_node, start: 1, node: odometry}",
     "node='odometry': expected a global node name"),
    ("- {kind: kill_node, start: 1, node: /odometry, signal: HUP}",
     "signal='HUP': expected one of KILL, TERM, INT"),
    ("- [scan_loss, 1, 2]", "entry 1 (['scan_loss', 1, 2]): expected a mapping"),
    ("- {kind: scan_loss, start: 1, duration: 5}\n- {kind: scan_loss, start: 3, duration: 1}",
     "entry 2 (scan_loss 3.000..4.000 s) overlaps entry 1 (1.000..6.000 s)"),
    ("- {kind: wheel_slip, start: 1, duration: 5, wheel: both}\n"
     "- {kind: wheel_slip, start: 3, duration: 1, wheel: left}", "entry 2 (wheel_slip"),
    ("scan_loss: 3", "unknown top-level key scan_loss"),
    ("42", "expected a list of fault entries"),
    ("- {kind: scan_loss, start: 1, duration: [1", "not valid YAML at line"),
])
def test_bad_schedule_one_line_naming_the_entry(text, expected):
    with pytest.raises(S.ScheduleError) as err:
        S.parse_text(text, 'bad.yaml')
    message = str(err.value)
    assert isinstance(err.value, UserError)
    assert '\n' not in message
    assert message.startswith('bad.yaml: ')
    assert expected in message, message


def test_overlap_of_different_kinds_or_wheels_is_fine():
    S.parse_text("- {kind: scan_loss, start: 1, duration: 5}\n"
                 "- {kind: odom_loss, start: 2, duration: 5}\n"
                 "- {kind: wheel_slip, start: 1, duration: 5, wheel: left}\n"
                 "- {kind: wheel_slip, start: 1, duration: 5, wheel: right}\n")


def test_load_missing_file(tmp_path):
    path = str(tmp_path / 'nope.yaml')
    with pytest.raises(S.ScheduleError) as err:
        S.load(path)
    assert str(err.value).startswith(path + ': cannot read the fault schedule')


def test_config_example_is_a_valid_schedule():
    """The commented example in config/faults.yaml parses (users copy it)."""
    lines = [l[1:] for l in open(CONFIG) if l.startswith('#   ') or l.startswith('#     ')]
    sched = S.parse_text(''.join(l[2:] if l.startswith('  ') else l for l in lines),
                         'config/faults.yaml example')
    assert {f.kind for f in sched.faults} == set(S.KINDS)


# -- simulator side without PyBullet --------------------------------------------------------
def test_sim_faults_queries():
    sched = S.parse_text(GOOD)
    f = SimFaults(sched, base_noise_sd=0.01, base_friction=1.0)
    assert f.count == 5          # scan_loss, lidar_noise, imu_drift, 2 x wheel_slip
    assert f.scan_lost(21.0) and not f.scan_lost(23.0)
    assert f.noise_sd(59.9) == 0.05 and f.noise_sd(60.0) == 0.01
    assert f.wheel_friction(29.9) == [1.0, 1.0]
    assert f.wheel_friction(30.2) == [0.05, 1.0]
    assert f.wheel_friction(30.7) == [0.05, 0.1]
    assert f.wheel_friction(31.2) == [1.0, 0.1]
    assert f.yaw_drift(5.0) == (0.0, 0.0)
    err, rate = f.yaw_drift(20.0)
    assert err == pytest.approx(-0.02) and rate == -0.002
    assert f.yaw_drift(100.0) == (pytest.approx(-0.06), 0.0)   # the error reached stays
    # none of the sim's kinds: nothing to install
    only_odom = SimFaults(S.parse_text("- {kind: odom_loss, start: 1, duration: 1}"), 0.01, 1.0)
    assert only_odom.count == 0


def test_rotate_yaw():
    q = rotate_yaw((0.0, 0.0, math.sin(0.25), math.cos(0.25)), 0.3)      # yaw 0.5 + 0.3
    assert q == pytest.approx((0.0, 0.0, math.sin(0.4), math.cos(0.4)))


# -- simulator side on the engine (PyBullet) ------------------------------------------------
@pytest.fixture(scope="module")
def engine(tmp_path_factory, robot_xacro):
    from apf_explorer.worlds.sdf_reader import load_world
    from apf_explorer.sim.config import SimConfig
    from apf_explorer.sim.engine import Simulation
    from apf_explorer.sim.robot import render_xacro
    world = os.path.join(os.path.dirname(__file__), '..', '..', 'worlds', 'empty.world')
    sim = Simulation(SimConfig(), load_world(world), render_xacro(robot_xacro),
                     cache_dir=str(tmp_path_factory.mktemp('cache')))
    yield sim
    sim.close()


def _drive(sim, seconds, left=5.0, right=5.0):
    sim.set_command(left, right)
    for _ in range(int(round(seconds / sim.cfg.physics_dt))):
        sim.step()


def _yaw(sim):
    _, q, _, _ = sim.ground_truth()
    return quaternion_yaw(q)


def _imu_yaw(sim):
    q, _, _ = sim.imu_reading()
    return quaternion_yaw(q)


def test_engine_wheel_slip_noise_and_drift(engine):
    """Starting from rest at 5 rad/s on both wheels: with the left wheel slipping for the
    first second only the right wheel pushes and the robot turns left, without the slip
    it goes straight. Noise sd and the IMU yaw follow their windows; the friction and
    noise are back after them, the yaw error reached by the drift stays."""
    import pybullet as pb
    sim = engine
    install(sim, None)
    sim.reset()
    _drive(sim, 1.2)
    straight = _yaw(sim)
    assert abs(straight) < 0.05
    sim.reset()
    sched = S.parse_text(
        "- {kind: wheel_slip, start: 0.0, duration: 1.0, wheel: left, friction: 0.02}\n"
        "- {kind: lidar_noise, start: 0.0, duration: 1.0, sd: 0.05}\n"
        "- {kind: imu_drift, start: 0.2, duration: 0.8, rate: 0.1}\n")
    install(sim, SimFaults(sched, sim.cfg.lidar_noise_sd, sim.cfg.wheel_friction))
    assert sim.faults is not None
    _drive(sim, 0.6)
    friction = pb.getDynamicsInfo(sim.robot.body, sim.robot.wheels[0],
                                  physicsClientId=sim.client)[1]
    assert friction == pytest.approx(0.02)
    assert sim.lidar.noise_sd == 0.05
    assert _imu_yaw(sim) - _yaw(sim) == pytest.approx(0.1 * (sim.time - 0.2), abs=2e-3)
    _drive(sim, 0.6)                                      # past the end of the windows
    assert _yaw(sim) - straight > 0.1                     # turned left: right wheel alone
    friction = pb.getDynamicsInfo(sim.robot.body, sim.robot.wheels[0],
                                  physicsClientId=sim.client)[1]
    assert friction == pytest.approx(sim.cfg.wheel_friction)
    assert sim.lidar.noise_sd == sim.cfg.lidar_noise_sd
    assert _imu_yaw(sim) - _yaw(sim) == pytest.approx(0.08, abs=2e-3)
    install(sim, None)
    assert sim.faults is None


def _state(sim):
    pos, q, lin, ang = sim.ground_truth()
    return np.concatenate([pos, q, lin, ang])


def test_schedule_outside_its_windows_leaves_the_engine_as_without_one(engine):
    """The same drive (a left turn from rest) with no schedule and with one whose windows
    of every simulator kind lie ahead: the same physics to the bit, the same IMU yaw,
    the configured noise and friction. A schedule replaced in the middle of a slip
    puts the friction and noise back at once."""
    import pybullet as pb
    sim = engine

    def friction():
        return [pb.getDynamicsInfo(sim.robot.body, w, physicsClientId=sim.client)[1]
                for w in sim.robot.wheels[:2]]

    def drive():
        sim.reset()
        _drive(sim, 0.5, left=3.0, right=5.0)
        return _state(sim), _imu_yaw(sim) - _yaw(sim)
    install(sim, None)
    plain, plain_imu = drive()
    assert abs(plain[7:10]).max() > 0.1          # it moved: a comparison worth making
    later = S.parse_text(
        "- {kind: wheel_slip, start: 50.0, duration: 1.0, wheel: both, friction: 0.02}\n"
        "- {kind: lidar_noise, start: 50.0, duration: 1.0, sd: 0.5}\n"
        "- {kind: imu_drift, start: 50.0, duration: 1.0, rate: 0.5}\n"
        "- {kind: scan_loss, start: 50.0, duration: 1.0}\n")
    faults = install(sim, SimFaults(later, sim.cfg.lidar_noise_sd, sim.cfg.wheel_friction))
    assert faults is not None and faults.count == 4
    scheduled, scheduled_imu = drive()
    np.testing.assert_array_equal(scheduled, plain)
    assert scheduled_imu == pytest.approx(plain_imu, abs=1e-12)
    assert not faults.scan_lost(sim.time)
    assert sim.lidar.noise_sd == sim.cfg.lidar_noise_sd
    assert friction() == pytest.approx([sim.cfg.wheel_friction] * 2)
    # replaced while a slip and a noise window hold: back to the configuration at once
    now = S.parse_text("- {kind: wheel_slip, start: 0.0, duration: 9.0, wheel: both, "
                       "friction: 0.02}\n- {kind: lidar_noise, start: 0.0, duration: 9.0, "
                       "sd: 0.5}\n")
    install(sim, SimFaults(now, sim.cfg.lidar_noise_sd, sim.cfg.wheel_friction))
    sim.reset()
    _drive(sim, 0.1)
    assert friction() == pytest.approx([0.02, 0.02]) and sim.lidar.noise_sd == 0.5
    assert install(sim, None) is None
    assert friction() == pytest.approx([sim.cfg.wheel_friction] * 2)
    assert sim.lidar.noise_sd == sim.cfg.lidar_noise_sd
