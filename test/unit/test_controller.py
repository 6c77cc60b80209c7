"""The I/O-linearization controller (apf_explorer.navigation.controller), eqs. 36-46."""
import math

import pytest

from apf_explorer.kinematics import wheels_to_unicycle
from apf_explorer.navigation.controller import IoLinController

R, D = 0.1, 0.4


def test_unicycle_inputs_eqs_40_43():
    c = IoLinController(b=0.1, k1=0.1, k2=0.1)
    v, w, err = c.unicycle(0.0, 0.0, 0.0, (0.0, 0.0), (1.0, 0.0))
    assert (v, w, err) == pytest.approx((1.0, 0.0, 0.0))
    v, w, _ = c.unicycle(0.0, 0.0, 0.0, (0.0, 0.0), (0.0, 1.0))
    assert (v, w) == pytest.approx((0.0, 10.0))                 # w = u2 / b
    v, w, err = c.unicycle(1.0, 2.0, math.pi / 2, (1.0, 3.0), (0.0, 0.0))
    # position error 1 m along the heading: u2 = k2 * 1 -> v = 0.1, w = 0
    assert (v, w, err) == pytest.approx((0.1, 0.0, 1.0))


def test_wheels_eqs_44_45_and_rotation_mode():
    c = IoLinController()
    out = c.track(0.0, 0.0, 0.0, (0.0, 0.0), (0.5, 0.0), 0.01)
    assert (out.w_left, out.w_right) == pytest.approx((5.0, 5.0))
    out = c.rotate(0.5, 0.01)
    assert out.v == 0.0 and out.w == pytest.approx(0.5)
    assert (out.w_left, out.w_right) == pytest.approx((-1.0, 1.0))   # d w / (2 rho)


def test_speed_limit_keeps_curvature_and_rate_limiter_bounds_steps():
    c = IoLinController(b=0.1, max_wheel_speed=5.0)
    free = IoLinController(b=0.1)
    for sp_v in ((1.5, 0.3), (0.2, -1.0), (-1.0, 0.5)):
        a = c.track(0.0, 0.0, 0.3, (0.0, 0.0), sp_v, 0.01)
        b = free.track(0.0, 0.0, 0.3, (0.0, 0.0), sp_v, 0.01)
        assert max(abs(a.w_left), abs(a.w_right)) <= 5.0 + 1e-9
        assert a.w_left * b.w_right == pytest.approx(a.w_right * b.w_left)  # same ratio
    r = IoLinController(max_wheel_accel=10.0)
    out = r.track(0.0, 0.0, 0.0, (0.0, 0.0), (1.0, 0.0), 0.01)
    assert (out.w_left, out.w_right) == pytest.approx((0.1, 0.1))     # 10 rad/s^2 * 10 ms
    out = r.stop()                                 # safety stop: at once, not ramped
    assert (out.w_left, out.w_right) == (0.0, 0.0)


def simulate(controller, reference, pose, seconds, dt=0.01, lag=0.0):
    """A unicycle driven by the controller's wheel speeds (optional first-order lag [s])."""
    x, y, th = pose
    wl = wr = 0.0
    errors = []
    for k in range(int(seconds / dt)):
        sp_q, sp_v = reference(k * dt)
        out = controller.track(x, y, th, sp_q, sp_v, dt)
        a = 1.0 if lag == 0.0 else 1.0 - math.exp(-dt / lag)
        wl += a * (out.w_left - wl)
        wr += a * (out.w_right - wr)
        v, w = wheels_to_unicycle(wl, wr, R, D)
        x += v * dt * math.cos(th + w * dt / 2)
        y += v * dt * math.sin(th + w * dt / 2)
        th += w * dt
        errors.append(math.hypot(sp_q[0] - x, sp_q[1] - y))
    return errors, (x, y, th)


def line(t):
    """Straight-line reference along +x at y = 1 m, 0.5 m/s."""
    return (0.5 * t, 1.0), (0.5, 0.0)


@pytest.mark.parametrize("b, k", [(0.1, 0.1), (0.3, 0.1), (0.3, 1.0)])
def test_wheel_speeds_drive_a_unicycle_onto_a_straight_line(b, k):
    c = IoLinController(b=b, k1=k, k2=k)
    errors, (x, y, th) = simulate(c, line, (0.0, 0.0, 0.0), 60.0)
    # the error on C decays with time constant 1/k (B's error converges exactly; C
    # trails B by b along the heading, which ends up along the line)
    assert errors[0] == pytest.approx(1.0, abs=0.01)
    assert errors[-1] < 0.05 + 1.2 * math.exp(-k * 60.0)
    assert abs(y - 1.0) < 0.05 and abs(math.remainder(th, 2 * math.pi)) < 0.05
