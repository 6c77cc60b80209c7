"""Odometry maths (report eqs. 1, 2, 8-16) and the node's ROS-free logic; no ROS master.

Numerical bounds used here, and where they come from:
- ARC_TOL 1e-6 m: RK2 with the midpoint heading is exact in heading and shortens each
  chord by a factor sinc(w Ts / 2), i.e. by v Ts (w Ts)^2 / 24 per step. For v = 0.5 m/s,
  w = 0.5 rad/s, Ts = 5 ms (the report's 200 Hz) and 1 s that sums to 1.3e-7 m, well
  inside 1e-6; explicit Euler is off by ~6e-4 m on the same arc, so the bound separates
  the two (checked below).
"""
import math

import pytest

from apf_explorer.kinematics import unicycle_to_wheels, wheels_to_unicycle
from apf_explorer.geometry import mean_angle, quaternion_yaw, wrap_angle
from apf_explorer.odometry.integrator import UNOBSERVED_VARIANCE, OdometryIntegrator, rk2_step

ARC_TOL = 1e-6     # [m] see the module docstring
TS = 0.005         # [s] the report's sample time (200 Hz)


def exact_arc(x0, y0, yaw0, v, w, t):
    """Closed-form pose after t seconds at constant v, w (w != 0)."""
    yaw = yaw0 + w * t
    return (x0 + v / w * (math.sin(yaw) - math.sin(yaw0)),
            y0 - v / w * (math.cos(yaw) - math.cos(yaw0)),
            wrap_angle(yaw))


def angle_diff(a, b):
    return abs(wrap_angle(a - b))


def quaternion_from_rpy(roll, pitch, yaw):
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


# -- pure functions --------------------------------------------------------------------

def test_wrap_angle_range_and_values():
    assert wrap_angle(math.pi) == pytest.approx(-math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(-math.pi)
    assert wrap_angle(1.5 * math.pi) == pytest.approx(-0.5 * math.pi)
    assert wrap_angle(-1.5 * math.pi) == pytest.approx(0.5 * math.pi)
    assert wrap_angle(0.3 + 6 * math.pi) == pytest.approx(0.3)
    for k in range(-50, 51):
        a = wrap_angle(0.37 * k)
        assert -math.pi <= a < math.pi


def test_mean_angle_across_the_seam():
    assert mean_angle(0.1, 0.3) == pytest.approx(0.2)
    # 3.1 and -3.1 are 0.083 rad apart across +-pi: their mean is pi, not 0.
    assert angle_diff(mean_angle(3.1, -3.1), math.pi) < 1e-12


@pytest.mark.parametrize('yaw', [0.0, 0.5, -2.0, 3.1, -3.1, math.pi / 2])
def test_quaternion_yaw_unnormalised_and_with_roll_pitch(yaw):
    x, y, z, w = quaternion_from_rpy(0.0, 0.0, yaw)
    assert angle_diff(quaternion_yaw((x, y, z, w)), yaw) < 1e-12
    # not normalised
    assert angle_diff(quaternion_yaw((2 * x, 2 * y, 2 * z, 2 * w)), yaw) < 1e-12
    # roll and pitch do not leak into yaw (ZYX convention)
    x, y, z, w = quaternion_from_rpy(0.05, -0.08, yaw)
    assert angle_diff(quaternion_yaw((x, y, z, w)), yaw) < 1e-12


def test_rk2_single_step_is_the_chord_scaled_by_sinc():
    x0, y0, yaw0, v, w = 1.0, -2.0, 0.3, 0.5, 0.5
    x, y, yaw = rk2_step(x0, y0, yaw0, v, w, TS)
    ex, ey, eyaw = exact_arc(x0, y0, yaw0, v, w, TS)
    assert angle_diff(yaw, eyaw) < 1e-15          # heading exact (eq. 10)
    # exact chord = RK2 chord * sinc(w Ts / 2): difference v Ts (w Ts)^2 / 24 = 6.5e-10
    half = w * TS / 2
    sinc = math.sin(half) / half
    assert x0 + (x - x0) * sinc == pytest.approx(ex, abs=1e-15)
    assert y0 + (y - y0) * sinc == pytest.approx(ey, abs=1e-15)
    assert math.hypot(x - ex, y - ey) < 1e-9


def test_rk2_many_steps_follow_the_closed_form_arc():
    x0, y0, yaw0, v, w = 1.0, -2.0, 0.3, 0.5, 0.5
    x, y, yaw = x0, y0, yaw0
    ex_, ey_ = x0, y0
    for _ in range(200):                           # 1 s at 200 Hz
        x, y, yaw = rk2_step(x, y, yaw, v, w, TS)
    ex, ey, eyaw = exact_arc(x0, y0, yaw0, v, w, 200 * TS)
    assert math.hypot(x - ex, y - ey) < ARC_TOL
    assert angle_diff(yaw, eyaw) < 1e-12
    # the bound is meaningful: forward Euler misses by far more
    yaw_e = yaw0
    for _ in range(200):
        ex_ += v * TS * math.cos(yaw_e)
        ey_ += v * TS * math.sin(yaw_e)
        yaw_e += w * TS
    assert math.hypot(ex_ - ex, ey_ - ey) > 100 * ARC_TOL


# -- the integrator ----------------------------------------------------------------------

def make(**kw):
    kw.setdefault('yaw_source', 'encoders')
    return OdometryIntegrator(**kw)


def test_defaults_are_the_urdf_geometry():
    odo = OdometryIntegrator()
    assert odo.wheel_radius == 0.1 and odo.wheel_separation == 0.4
    assert odo.yaw_source == 'imu'
    assert (odo.x, odo.y, odo.yaw) == (0.0, 0.0, 0.0)


def test_encoder_to_unicycle_mapping():
    odo = make()
    for wl, wr in [(5.0, 5.0), (-3.0, 3.0), (1.0, 4.0), (-2.0, -7.5)]:
        v, w = odo.unicycle(wl, wr)
        assert v == pytest.approx(0.1 * (wr + wl) / 2)          # eq. (1)
        assert w == pytest.approx(0.1 * (wr - wl) / 0.4)        # eq. (2)
        assert (v, w) == pytest.approx(wheels_to_unicycle(wl, wr, 0.1, 0.4))
        assert unicycle_to_wheels(v, w, 0.1, 0.4) == pytest.approx((wl, wr))


def test_calibration_factors_in_the_mapping():
    odo = make(left_radius_factor=0.9, right_radius_factor=1.1, wheelbase_factor=1.2)
    v, w = odo.unicycle(2.0, 3.0)
    assert v == pytest.approx((0.1 * 1.1 * 3.0 + 0.1 * 0.9 * 2.0) / 2)
    assert w == pytest.approx((0.1 * 1.1 * 3.0 - 0.1 * 0.9 * 2.0) / (1.2 * 0.4))


def test_straight_line():
    odo = make(initial_x=1.0, initial_y=2.0, initial_yaw=math.pi / 4)
    for _ in range(400):                              # 2 s at v = 0.5 m/s
        odo.step(5.0, 5.0, TS)
    assert odo.v == pytest.approx(0.5) and odo.w == 0.0
    assert odo.x == pytest.approx(1.0 + math.sqrt(0.5), abs=1e-12)
    assert odo.y == pytest.approx(2.0 + math.sqrt(0.5), abs=1e-12)
    assert odo.yaw == pytest.approx(math.pi / 4)
    assert odo.distance == pytest.approx(1.0)
    assert odo.angle == 0.0


def test_pure_rotation():
    odo = make(initial_x=-1.0, initial_y=0.5)
    for _ in range(200):                              # 1 s at w = 1 rad/s
        odo.step(-2.0, 2.0, TS)
    assert odo.v == 0.0 and odo.w == pytest.approx(1.0)
    assert (odo.x, odo.y) == (-1.0, 0.5)
    assert odo.yaw == pytest.approx(1.0)
    assert odo.distance == 0.0 and odo.angle == pytest.approx(1.0)


def test_yaw_wraps_and_the_arc_stays_continuous():
    v, w = 0.5, 0.5
    wl, wr = unicycle_to_wheels(v, w, 0.1, 0.4)
    odo = make(initial_yaw=3.0)
    for _ in range(200):
        odo.step(wl, wr, TS)
        assert -math.pi <= odo.yaw < math.pi
    ex, ey, eyaw = exact_arc(0.0, 0.0, 3.0, v, w, 1.0)
    assert odo.yaw < 0.0                              # 3.5 rad wrapped to -2.78
    assert angle_diff(odo.yaw, eyaw) < 1e-12
    assert math.hypot(odo.x - ex, odo.y - ey) < ARC_TOL


def test_variable_and_skipped_steps_integrate_the_elapsed_time():
    a, b = make(), make()
    for _ in range(100):
        a.step(5.0, 5.0, TS)
    for _ in range(50):
        b.step(5.0, 5.0, 2 * TS)                     # every other tick skipped
    assert (a.x, a.y) == pytest.approx((b.x, b.y), abs=1e-12)
    b.step(5.0, 5.0, 0.0)                            # no time: no motion
    assert b.x == pytest.approx(0.25)


def test_imu_yaw_mode_uses_the_imu_relative_to_its_reference():
    odo = OdometryIntegrator(yaw_source='imu', initial_yaw=0.5)
    with pytest.raises(ValueError):
        odo.step(5.0, 5.0, TS)                       # imu mode needs imu_yaw
    odo.set_imu_reference(1.0)                       # first IMU message said 1.0 rad
    # Encoders claim a turn (w = 0.5 rad/s); the IMU says the heading is constant.
    for _ in range(200):
        odo.step(4.0, 6.0, TS, imu_yaw=1.0)
    assert odo.yaw == pytest.approx(0.5)
    assert odo.x == pytest.approx(0.5 * math.cos(0.5), abs=1e-12)
    assert odo.y == pytest.approx(0.5 * math.sin(0.5), abs=1e-12)
    assert odo.w == pytest.approx(0.5)               # the twist still reports eq. (2)


def test_imu_yaw_midpoint_is_the_mean_of_previous_and_current():
    odo = OdometryIntegrator(yaw_source='imu')
    odo.step(5.0, 5.0, TS, imu_yaw=2.0)              # reference taken here: yaw 0
    x0, y0 = odo.x, odo.y
    assert odo.imu_reference == 2.0 and odo.yaw == 0.0
    odo.step(5.0, 5.0, TS, imu_yaw=2.2)              # yaw 0 -> 0.2, midpoint 0.1
    d = 0.5 * TS
    assert odo.yaw == pytest.approx(0.2)
    assert odo.x - x0 == pytest.approx(d * math.cos(0.1), abs=1e-15)
    assert odo.y - y0 == pytest.approx(d * math.sin(0.1), abs=1e-15)


def test_imu_yaw_midpoint_across_the_seam():
    odo = OdometryIntegrator(yaw_source='imu', initial_yaw=3.1)
    odo.set_imu_reference(0.0)
    odo.step(5.0, 5.0, TS, imu_yaw=0.0)
    x0, y0 = odo.x, odo.y
    odo.step(5.0, 5.0, TS, imu_yaw=0.1)              # yaw 3.1 -> 3.2 (= -3.083)
    d = 0.5 * TS
    assert angle_diff(odo.yaw, 3.2) < 1e-12
    assert odo.x - x0 == pytest.approx(d * math.cos(3.15), abs=1e-15)
    assert odo.y - y0 == pytest.approx(d * math.sin(3.15), abs=1e-15)


def test_reset_returns_to_the_initial_pose_and_forgets_the_imu_reference():
    odo = OdometryIntegrator(yaw_source='imu', initial_x=2.0, initial_y=-1.0,
                             initial_yaw=1.0)
    for _ in range(10):
        odo.step(5.0, 6.0, TS, imu_yaw=0.3)
    odo.reset()
    assert (odo.x, odo.y, odo.yaw, odo.distance) == (2.0, -1.0, 1.0, 0.0)
    assert odo.imu_reference is None
    odo.step(5.0, 5.0, TS, imu_yaw=-2.0)             # new reference
    assert odo.yaw == pytest.approx(1.0)


def test_hold_keeps_the_pose_and_zeroes_the_twist():
    odo = make()
    odo.step(3.0, 5.0, TS)
    pose = (odo.x, odo.y, odo.yaw)
    odo.hold()
    assert (odo.x, odo.y, odo.yaw) == pose and odo.v == 0.0 and odo.w == 0.0


def test_world_velocities_eqs_14_to_16():
    odo = make(initial_yaw=0.7)
    odo.step(5.0, 5.0, 0.0)
    assert odo.world_velocity() == pytest.approx((0.5 * math.cos(0.7), 0.5 * math.sin(0.7), 0.0))


def test_covariance_grows_with_distance_not_with_rotation():
    odo = make(cov_initial_xy=1e-6, cov_k_distance=1e-3, cov_initial_yaw=1e-6,
               cov_k_angle=2e-3)
    cov0 = odo.pose_covariance()
    assert len(cov0) == 36 and cov0[0] == cov0[7] == 1e-6 and cov0[35] == 1e-6
    assert cov0[14] == cov0[21] == cov0[28] == UNOBSERVED_VARIANCE
    for _ in range(400):                             # 1 m straight (2 s at 0.5 m/s)
        odo.step(5.0, 5.0, TS)
    one = odo.pose_covariance()
    assert one[0] == pytest.approx(1e-6 + 1e-3 * 1.0)
    for _ in range(400):                             # 1 m backwards: distance counts |v|
        odo.step(-5.0, -5.0, TS)
    two = odo.pose_covariance()
    assert two[0] == pytest.approx(1e-6 + 1e-3 * 2.0) and two[7] == two[0]
    assert two[35] == cov0[35]                       # no turning, no yaw growth
    for _ in range(200):                             # turn 1 rad on the spot
        odo.step(-2.0, 2.0, TS)
    three = odo.pose_covariance()
    assert three[0] == two[0]
    assert three[35] == pytest.approx(1e-6 + 2e-3 * 1.0)
    assert all(three[i] == 0.0 for i in range(36) if i not in (0, 7, 14, 21, 28, 35))


def test_imu_yaw_covariance_grows_slowly_with_time_only():
    odo = OdometryIntegrator(yaw_source='imu', cov_initial_yaw=1e-6, cov_imu_yaw_rate=1e-6)
    for i in range(200):                             # 1 s turning at 1 rad/s
        odo.step(-2.0, 2.0, TS, imu_yaw=i * TS)
    assert odo.pose_covariance()[35] == pytest.approx(1e-6 + 1e-6 * 1.0)


def test_twist_covariance_is_constant():
    odo = make(twist_var_v=2e-4, twist_var_w=3e-3)
    before = odo.twist_covariance()
    odo.step(1.0, 9.0, TS)
    assert odo.twist_covariance() == before
    assert before[0] == before[7] == 2e-4 and before[35] == 3e-3


def test_bad_constructor_arguments():
    with pytest.raises(ValueError):
        OdometryIntegrator(yaw_source='gps')
    with pytest.raises(ValueError):
        OdometryIntegrator(wheel_radius=0.0)


# -- the node module, without a master -------------------------------------------------

from apf_explorer.odometry import node  # noqa: E402  (rospy import only, no master)


def getter(values):
    return lambda name, default=None: values.get(name, default)


def test_node_module_imports_without_a_master():
    # importing must not contact a master (none runs here) or init a node
    assert callable(node.main) and hasattr(node, 'OdometryNode')
    assert 'Private parameters' in node.OdometryNode.__doc__


def test_read_params_defaults():
    p = node.read_params(getter({}))
    assert p['rate'] == 200.0 and p['yaw_source'] == 'imu'
    assert p['wheel_radius'] == 0.1 and p['wheel_separation'] == 0.4
    assert (p['initial_x'], p['initial_y'], p['initial_yaw']) == (0.0, 0.0, 0.0)
    assert p['odom_frame'] == 'odom' and p['base_frame'] == 'robot_footprint'
    assert p['stale_timeout'] == 0.2 and p['calibration_file'] == ''
    assert p['wheelbase_factor'] == p['left_radius_factor'] == p['right_radius_factor'] == 1.0


@pytest.mark.parametrize('name,value', [
    ('~rate', -5.0), ('~rate', 0), ('~yaw_source', 'gps'), ('~wheel_radius', -0.1),
    ('~stale_timeout', -1.0), ('~initial_x', float('nan')), ('~odom_frame', ''),
    ('~base_frame', '/robot_footprint'), ('~wheelbase_factor', 0.0),
    ('~cov_k_distance', -1e-3), ('~rate', 'fast'),
])
def test_read_params_rejects_bad_values_naming_the_parameter(name, value):
    with pytest.raises(node.params.ParamError) as err:
        node.read_params(getter({name: value}))
    message = str(err.value)
    assert name in message and '\n' not in message


def test_bad_parameter_exits_2_with_one_line(capsys):
    def main():
        node.read_params(getter({'~rate': -1.0}))
    with pytest.raises(SystemExit) as ex:
        node.run_main(main, node.PROG)
    assert ex.value.code == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and err.startswith('odometry: error: parameter ~rate=')


def test_calibration_file_sets_the_factors(tmp_path):
    from apf_explorer.odometry.umbmark import write_calibration_yaml
    path = str(tmp_path / 'cal.yaml')
    write_calibration_yaml(path, 1.05, 0.99, 1.01, side_length=4.0)
    p = node.read_params(getter({'~calibration_file': path, '~wheelbase_factor': 1.2}))
    assert p['wheelbase_factor'] == 1.05                # the file wins
    assert (p['left_radius_factor'], p['right_radius_factor']) == (0.99, 1.01)


def test_missing_or_malformed_calibration_file_is_a_user_error(tmp_path):
    from apf_explorer.errors import UserError
    with pytest.raises(UserError) as err:
        node.read_params(getter({'~calibration_file': str(tmp_path / 'none.yaml')}))
    assert 'none.yaml' in str(err.value)
    bad = tmp_path / 'bad.yaml'
    bad.write_text('wheelbase_factor: [1.0\n')
    with pytest.raises(UserError):
        node.read_params(getter({'~calibration_file': str(bad)}))


# -- the node's loop logic, with fake publishers and a fake clock -----------------------

class _Recorder(object):
    def __init__(self, *args, **kwargs):
        self.sent = []

    def publish(self, msg):
        if hasattr(msg, 'transforms'):                 # tf2_msgs/TFMessage on /tf
            self.sendTransform(msg.transforms)
            return
        p = msg.pose.pose
        self.sent.append((msg.header.stamp.to_sec(), p.position.x, p.position.y,
                          quaternion_yaw((p.orientation.x, p.orientation.y,
                                          p.orientation.z, p.orientation.w)),
                          msg.twist.twist.linear.x, msg.twist.twist.angular.z,
                          msg.pose.covariance[0], msg.header.frame_id, msg.child_frame_id))

    def sendTransform(self, transforms):
        t = transforms[0]
        self.sent.append((t.header.stamp.to_sec(), t.transform.translation.x,
                          t.header.frame_id, t.child_frame_id))


@pytest.fixture
def fake_ros(monkeypatch):
    rospy = node.rospy
    clock = {'t': rospy.Time(0)}
    pubs = []

    def publisher(name, *a, **k):
        pubs.append((name, _Recorder()))
        return pubs[-1][1]

    monkeypatch.setattr(rospy, 'Publisher', publisher)
    monkeypatch.setattr(rospy, 'Subscriber', lambda *a, **k: object())
    monkeypatch.setattr(rospy, 'Service', lambda *a, **k: object())
    monkeypatch.setattr(rospy.Time, 'now', staticmethod(lambda: clock['t']))

    class Fake(object):
        def make(self, **values):
            self.node = node.OdometryNode(getter({'~' + k: v for k, v in values.items()}))
            sent = {name: rec.sent for name, rec in pubs}
            self.odom = sent['odom']
            self.tf = sent['/tf']
            return self.node

        def at(self, t):
            clock['t'] = rospy.Time.from_sec(t)
            return clock['t']
    return Fake()


def _raw(msg):
    """``msg`` as the node's rospy.AnyMsg subscribers get it: its serialised bytes."""
    import io
    buff = io.BytesIO()
    msg.serialize(buff)
    raw = node.rospy.AnyMsg()
    raw._buff = buff.getvalue()
    return raw


def wheels(*values):
    from std_msgs.msg import Float32MultiArray
    return _raw(Float32MultiArray(data=list(values)))


def imu(yaw):
    from sensor_msgs.msg import Imu
    m = Imu()
    m.orientation.z, m.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return _raw(m)


def test_node_waits_for_encoders_then_integrates_with_elapsed_time(fake_ros):
    n = fake_ros.make(yaw_source='encoders')
    n.update(fake_ros.at(10.0))
    n.update(fake_ros.at(10.005))
    assert fake_ros.odom == []                       # nothing before the first encoder msg
    fake_ros.at(10.006)
    n._on_wheels(wheels(5.0, 5.0))                   # v = 0.5 m/s
    t = 10.010
    n.update(fake_ros.at(t))
    for k in range(1, 100):
        t = 10.010 + 0.005 * k
        if k % 10 == 0:
            continue                                 # a skipped tick
        fake_ros.at(t - 0.001)
        n._on_wheels(wheels(5.0, 5.0))
        n.update(fake_ros.at(t))
    last = fake_ros.odom[-1]
    assert last[0] == pytest.approx(t)
    assert last[1] == pytest.approx(0.5 * (t - 10.005), abs=1e-9)
    assert last[4] == pytest.approx(0.5) and last[7:] == ('odom', 'robot_footprint')
    assert len(fake_ros.tf) == len(fake_ros.odom)
    assert fake_ros.tf[-1][0] == last[0] and fake_ros.tf[-1][1] == last[1]
    assert fake_ros.tf[-1][2:] == ('odom', 'robot_footprint')


def test_node_holds_on_stale_encoders_and_drops_malformed(fake_ros):
    n = fake_ros.make(yaw_source='encoders')
    fake_ros.at(1.0)
    n._on_wheels(wheels(5.0, 5.0))
    n.update(fake_ros.at(1.0))
    n.update(fake_ros.at(1.1))                       # fresh: 0.1 s integrated
    assert fake_ros.odom[-1][1] == pytest.approx(0.05)
    n._on_wheels(wheels(float('nan'), 5.0))          # dropped
    n._on_wheels(wheels(1.0))                        # too short: dropped
    n.update(fake_ros.at(1.3))                       # 0.3 s since last valid: stale
    assert fake_ros.odom[-1][1] == pytest.approx(0.05) and fake_ros.odom[-1][4] == 0.0
    n.update(fake_ros.at(1.345))                     # still stale: still held
    assert fake_ros.odom[-1][1] == pytest.approx(0.05)
    assert fake_ros.odom[-1][0] == pytest.approx(1.345)   # but still published
    fake_ros.at(1.35)
    n._on_wheels(wheels(5.0, 5.0))
    n.update(fake_ros.at(1.355))                     # only the last 10 ms integrated
    assert fake_ros.odom[-1][1] == pytest.approx(0.055)


def test_node_waits_for_imu_and_resets_when_time_jumps_back(fake_ros):
    n = fake_ros.make(yaw_source='imu', initial_x=1.0, initial_yaw=0.5)
    fake_ros.at(5.0)
    n._on_wheels(wheels(5.0, 5.0))
    n.update(fake_ros.at(5.005))
    assert fake_ros.odom == []                       # imu mode: waits for the imu
    n._on_imu(imu(2.0))                              # reference: 2.0 rad means 0.5
    n._on_wheels(wheels(5.0, 5.0))
    n.update(fake_ros.at(5.01))
    n._on_imu(imu(2.0))
    n._on_wheels(wheels(5.0, 5.0))
    n.update(fake_ros.at(5.11))
    s = fake_ros.odom[-1]
    assert s[3] == pytest.approx(0.5)
    assert s[1] == pytest.approx(1.0 + 0.5 * 0.105 * math.cos(0.5))   # 5.005 -> 5.11
    assert s[6] > 1e-6                               # covariance has grown
    count = len(fake_ros.odom)
    n.update(fake_ros.at(0.5))                       # /gazebo/reset_simulation
    assert len(fake_ros.odom) == count
    assert (n.integrator.x, n.integrator.yaw) == (1.0, 0.5)
    n.update(fake_ros.at(0.505))
    assert len(fake_ros.odom) == count               # inputs forgotten: wait again
    n._on_imu(imu(-1.0))                             # new reference
    n._on_wheels(wheels(5.0, 5.0))
    n.update(fake_ros.at(0.51))
    n.update(fake_ros.at(0.52))
    s = fake_ros.odom[-1]
    assert s[0] == pytest.approx(0.52) and s[3] == pytest.approx(0.5)
    assert s[1] == pytest.approx(1.0 + 0.5 * 0.015 * math.cos(0.5))   # 0.505 -> 0.52


# -- issue 17 item 4: reset_pose (the odometry follows a teleport only when told) ------
def test_integrator_set_pose_moves_the_estimate_and_keeps_the_path_driven():
    odo = OdometryIntegrator(yaw_source='encoders')
    for _ in range(100):
        odo.step(5.0, 5.0, 0.01)                     # 0.5 m/s for 1 s
    distance, var_before = odo.distance, odo.var_xy
    odo.set_pose(3.0, -1.0, 4.0)
    assert (odo.x, odo.y) == (3.0, -1.0)
    assert odo.yaw == pytest.approx(4.0 - 2 * math.pi)   # wrapped
    assert odo.distance == distance and odo.var_xy < var_before
    odo.step(5.0, 5.0, 0.1)                          # drives on from the new pose
    assert odo.x == pytest.approx(3.0 + 0.05 * math.cos(odo.yaw))


def test_integrator_set_pose_with_imu_takes_the_latest_reading_as_the_new_yaw():
    odo = OdometryIntegrator(yaw_source='imu')
    odo.step(0.0, 0.0, 0.01, imu_yaw=0.3)            # reference: raw 0.3 means yaw 0
    odo.step(0.0, 0.0, 0.01, imu_yaw=0.8)
    assert odo.yaw == pytest.approx(0.5)
    odo.set_pose(1.0, 1.0, -1.0, raw_imu_yaw=0.8)
    odo.step(0.0, 0.0, 0.01, imu_yaw=0.8)
    assert odo.yaw == pytest.approx(-1.0)
    odo.step(0.0, 0.0, 0.01, imu_yaw=1.0)            # turns on from there
    assert odo.yaw == pytest.approx(-0.8)
    odo.reset()                                      # reset goes back to initial_yaw
    odo.step(0.0, 0.0, 0.01, imu_yaw=2.0)
    assert odo.yaw == pytest.approx(0.0)


def test_node_reset_pose_moves_odom_at_the_next_cycle(fake_ros):
    from apf_explorer.srv import ResetPoseRequest
    n = fake_ros.make(yaw_source='encoders')
    fake_ros.at(1.0)
    n._on_wheels(wheels(0.0, 0.0))
    n.update(fake_ros.at(1.0))
    n.update(fake_ros.at(1.005))
    assert fake_ros.odom[-1][1:4] == pytest.approx((0.0, 0.0, 0.0))
    response = n._on_reset_pose(ResetPoseRequest(x=2.0, y=-3.0, yaw=1.5))
    assert response.success, response.status_message
    fake_ros.at(1.008)
    n._on_wheels(wheels(0.0, 0.0))
    n.update(fake_ros.at(1.010))
    assert fake_ros.odom[-1][1:4] == pytest.approx((2.0, -3.0, 1.5))
    assert fake_ros.tf[-1][1] == pytest.approx(2.0)


def test_node_reset_pose_refuses_a_non_finite_pose_in_one_line(fake_ros):
    from apf_explorer.srv import ResetPoseRequest
    n = fake_ros.make(yaw_source='encoders')
    response = n._on_reset_pose(ResetPoseRequest(x=float('nan'), y=0.0, yaw=float('inf')))
    assert not response.success
    assert "x=nan" in response.status_message and "yaw=inf" in response.status_message
    assert "\n" not in response.status_message
    assert n._pending_pose is None


def _clock(t):
    from rosgraph_msgs.msg import Clock
    return Clock(clock=node.rospy.Time.from_sec(t))


def _spin_with_clocks(monkeypatch, n, times, fake_ros):
    """n.spin() under simulated time, its clock thread fed ``times`` (each also the node's
    rospy time, as rospy sets it before the callback); returns what spin raised."""
    rospy = node.rospy
    shutdowns = []
    monkeypatch.setattr(rospy, 'get_param', lambda name, default=None:
                        True if name == '/use_sim_time' else default)
    monkeypatch.setattr(rospy, 'signal_shutdown', shutdowns.append)

    def spin():
        for t in times:
            fake_ros.at(t)
            n._on_clock(_clock(t))
    monkeypatch.setattr(rospy, 'spin', spin)
    try:
        n.spin()
    except Exception as err:          # noqa: BLE001 -- the test looks at it
        return err, shutdowns
    return None, shutdowns


def test_clock_callbacks_run_one_cycle_per_tick(fake_ros, monkeypatch):
    n = fake_ros.make(yaw_source='encoders')
    fake_ros.at(0.999)
    n._on_wheels(wheels(5.0, 5.0))
    err, shutdowns = _spin_with_clocks(monkeypatch, n, [1.0 + 0.005 * k for k in range(11)],
                                       fake_ros)
    assert err is None and shutdowns == []
    assert [round(o[0], 3) for o in fake_ros.odom] == [round(1.0 + 0.005 * k, 3)
                                                       for k in range(1, 11)]


def test_an_error_in_a_cycle_shuts_the_node_down_and_spin_raises_it(fake_ros, monkeypatch):
    n = fake_ros.make(yaw_source='encoders')
    fake_ros.at(0.999)
    n._on_wheels(wheels(5.0, 5.0))
    calls = []
    real = n.update

    def update(stamp):
        calls.append(stamp)
        if len(calls) == 3:
            raise ZeroDivisionError("a bug")
        return real(stamp)
    n.update = update
    err, shutdowns = _spin_with_clocks(monkeypatch, n, [1.0 + 0.005 * k for k in range(8)],
                                       fake_ros)
    assert isinstance(err, ZeroDivisionError)        # spin ends the node with it
    assert len(shutdowns) == 1 and "a bug" in shutdowns[0]
    assert len(calls) == 3                           # no cycle after the failure
