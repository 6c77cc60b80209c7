"""ROS-free checks of the wheel/unicycle mapping (report eqs. 1, 2, 44, 45), the wheel PID
and the sensor models' pure maths."""
import math

import numpy as np
import pytest

from apf_explorer.kinematics import unicycle_to_wheels, wheels_to_unicycle
from apf_explorer.sim.pid import WheelPID
from apf_explorer.sim.sensors import CameraModel, ImuModel, LidarModel, quat_to_matrix

R, D = 0.1, 0.4  # nominal wheel radius and separation [m]


def test_wheels_to_unicycle_straight_and_turn():
    assert wheels_to_unicycle(5.0, 5.0, R, D) == pytest.approx((0.5, 0.0))
    v, w = wheels_to_unicycle(-2.0, 2.0, R, D)
    assert v == pytest.approx(0.0)
    assert w == pytest.approx(R * 4.0 / D)  # eq. 2: rho (wR - wL) / d


@pytest.mark.parametrize("v,w", [(0.3, 0.0), (0.0, 0.5), (-0.2, 1.3), (0.7, -0.4)])
def test_unicycle_wheels_round_trip(v, w):
    wl, wr = unicycle_to_wheels(v, w, R, D)
    assert wheels_to_unicycle(wl, wr, R, D) == pytest.approx((v, w))
    # eqs. 44, 45 written out
    assert wl == pytest.approx(v / R - D * w / (2 * R))
    assert wr == pytest.approx(v / R + D * w / (2 * R))


def simulate_wheel(pid, J, ref, seconds, dt=0.001, load=0.0):
    """Integrate J w' = tau - load explicitly, as the physics engine does."""
    w = np.zeros(2)
    for _ in range(int(round(seconds / dt))):
        tau = pid.torque(ref, w, dt)
        w = w + dt * (tau - load) / J
    return w


def test_pid_stable_and_converges_with_original_gains():
    J = 0.048
    pid = WheelPID(100, 0.01, 10, effective_inertia=J, torque_limit=3.0, i_clamp=1.0)
    w = simulate_wheel(pid, J, [5.0, -3.0], 2.0)
    assert w == pytest.approx([5.0, -3.0], abs=0.01)


def test_pid_time_constant_is_that_of_the_continuous_pid():
    J = 0.048
    pid = WheelPID(100, 0.0, 10, effective_inertia=J, torque_limit=1e9, i_clamp=0.0)
    tau_c = (J + 10) / 100  # (J + D) / P
    w = simulate_wheel(pid, J, [1.0, 1.0], tau_c)
    assert w[0] == pytest.approx(1 - math.exp(-1), abs=0.01)


def test_pid_stable_when_true_inertia_is_much_smaller():
    # a wheel spinning in the air has ~1/15 of the modelled inertia: still no oscillation
    pid = WheelPID(100, 0.01, 10, effective_inertia=0.048, torque_limit=3.0, i_clamp=1.0)
    w = simulate_wheel(pid, 0.003, [5.0, 5.0], 1.0)
    assert w == pytest.approx([5.0, 5.0], abs=0.01)


def test_pid_torque_limit_and_integral_clamp():
    pid = WheelPID(100, 1.0, 10, effective_inertia=0.048, torque_limit=2.0, i_clamp=0.5)
    tau = pid.torque([100.0, -100.0], [0.0, 0.0], 0.001)
    assert np.all(np.abs(tau) <= 2.0)
    for _ in range(10000):
        pid.torque([100.0, -100.0], [0.0, 0.0], 0.001)
    assert np.all(np.abs(pid.integral * pid.i) <= 0.5 + 1e-12)


def test_pid_rejects_bad_gains():
    with pytest.raises(ValueError):
        WheelPID(-1, 0, 0, 0.05, 1.0, 1.0)


def test_camera_intrinsics_match_horizontal_fov():
    cam = CameraModel(640, 480, 1.047)
    assert cam.fx == pytest.approx(320 / math.tan(1.047 / 2))
    assert cam.fy == cam.fx
    assert (cam.cx, cam.cy) == (319.5, 239.5)
    # the horizontal FOV recovered from K, and P = [K | 0]
    assert 2 * math.atan(cam.width / 2 / cam.K[0]) == pytest.approx(1.047)
    assert cam.P[0:3] == cam.K[0:3] and cam.P[4:7] == cam.K[3:6] and cam.P[3] == 0
    assert cam.vfov == pytest.approx(2 * math.atan(240 / cam.fy))


def test_camera_depth_linearisation():
    cam = CameraModel(near=0.1, far=20.0)
    # OpenGL depth of a point at distance z
    z = np.array([0.1, 1.0, 2.0, 19.0])
    zb = (1 / cam.near - 1 / z) / (1 / cam.near - 1 / cam.far)
    assert cam.linear_depth(zb) == pytest.approx(z, rel=1e-4)
    assert np.isnan(cam.linear_depth(np.array([1.0]))[0])


def test_lidar_rays_and_ranges():
    lidar = LidarModel(720, -1.57, 1.57, 0.1, 30.0, noise_sd=0.0)
    assert lidar.angle_increment == pytest.approx(3.14 / 719)
    yaw90 = (0, 0, math.sin(math.pi / 4), math.cos(math.pi / 4))
    start, end = lidar.rays((1.0, 2.0, 0.2), yaw90)
    mid = 360  # angle +0.0022 rad, about straight ahead, which is +y for this yaw
    assert end[mid] == pytest.approx([1.0 - 30 * math.sin(lidar.angle_min + mid * lidar.angle_increment), 32.0, 0.2], abs=0.1)
    assert np.linalg.norm(start[0] - np.array([1.0, 2.0, 0.2])) == pytest.approx(0.1)
    r = lidar.ranges(np.array([0.0, 0.5, 1.0]), np.array([True, True, False]))
    assert r[0] == pytest.approx(0.1) and r[1] == pytest.approx(0.1 + 0.5 * 29.9)
    assert math.isinf(r[2])


def test_lidar_noise_is_seeded():
    a = LidarModel(noise_sd=0.01, seed=3).ranges(np.full(720, 0.1), np.ones(720, bool))
    b = LidarModel(noise_sd=0.01, seed=3).ranges(np.full(720, 0.1), np.ones(720, bool))
    assert np.array_equal(a, b)
    assert 0.005 < np.std(a) < 0.015


def test_imu_reads_gravity_at_rest_and_body_rates():
    imu = ImuModel()
    yaw = 0.7
    q = (0, 0, math.sin(yaw / 2), math.cos(yaw / 2))
    imu.reading(0.0, q, (0, 0, 0), (0, 0, 0.5))
    q_out, gyro, force = imu.reading(0.01, q, (0, 0, 0), (0, 0, 0.5))
    assert force == pytest.approx([0, 0, 9.81])
    assert gyro == pytest.approx([0, 0, 0.5])
    # accelerating at 1 m/s^2 along the robot's heading reads +1 on body x
    heading = quat_to_matrix(q)[:, 0]
    _, _, force = imu.reading(0.02, q, 0.01 * heading, (0, 0, 0.5))
    assert force == pytest.approx([1.0, 0, 9.81], abs=1e-9)


def test_imu_yaw_drift():
    imu = ImuModel(yaw_drift_rate=0.01)
    q, _, _ = imu.reading(10.0, (0, 0, 0, 1), (0, 0, 0), (0, 0, 0))
    assert 2 * math.atan2(q[2], q[3]) == pytest.approx(0.1)
