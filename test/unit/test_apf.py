"""The APF planner (apf_explorer.navigation.apf), technical report eqs. 17-35."""
import math

import numpy as np
import pytest

from apf_explorer.navigation.apf import (ApfGains, ApfPlanner, attractive, repulsive,
                                         scan_obstacles)

INC = 3.14 / 719          # the lidar's 720 rays over -1.57..1.57
LASER = (0.15, 0.0, 0.0)  # hokuyo 0.15 m ahead of robot_footprint


def wall_scan(distance, laser_x=0.15, tilt=0.0):
    """Ranges of a straight wall perpendicular to the robot's heading (rotated by
    ``tilt``), ``distance`` ahead of the robot's centre; inf where a ray misses it."""
    a = -1.57 + np.arange(720) * INC
    c = np.cos(a - tilt)
    r = np.full(720, np.inf)
    ok = c > 1e-6
    r[ok] = (distance - laser_x * math.cos(tilt)) / c[ok]
    return r


def test_attractive_continuous_at_switch_radius():   # eq. 21
    goal = (3.0, 4.0)
    for direction in (0.0, 1.0, 2.5):
        u = np.array([math.cos(direction), math.sin(direction)])
        f_in, u_in = attractive(np.array(goal) - u * (1 - 1e-9), goal, 1.6)
        f_out, u_out = attractive(np.array(goal) - u * (1 + 1e-9), goal, 1.6)
        assert np.allclose(f_in, f_out, atol=1e-6)
        assert u_in == pytest.approx(u_out, abs=1e-6)
        assert np.allclose(f_out, 1.6 * u)      # pointing at the goal, modulus k_a


def test_attractive_conic_far_paraboloid_near():     # eqs. 17-20
    f, u = attractive((0.0, 0.0), (10.0, 0.0), 1.6)
    assert np.allclose(f, (1.6, 0.0)) and u == pytest.approx(16.0)       # (18), (17)
    f, u = attractive((0.0, 0.0), (0.5, 0.0), 1.6)
    assert np.allclose(f, (0.8, 0.0)) and u == pytest.approx(1.6 * 0.25)  # (20), (19)
    f, u = attractive((2.0, 2.0), (2.0, 2.0), 1.6)
    assert np.allclose(f, 0.0) and u == 0.0


def test_repulsive_points_away_from_a_wall_and_vanishes_beyond_eta0():
    pts = scan_obstacles(wall_scan(0.8), -1.57, INC, (0.0, 0.0, 0.0), LASER, math.pi / 2)
    f, u, p, nearest = repulsive((0.0, 0.0), pts, 0.08, 2.0)
    assert f[0] < -1.0 and abs(f[1]) < 1e-6 * abs(f[0]) + 1e-6   # straight back
    assert u > 0 and p > 300 and nearest == pytest.approx(0.8, abs=1e-5)
    # a rotated world: robot at (5, 5) facing +y, wall ahead of it
    pts = scan_obstacles(wall_scan(0.8), -1.57, INC, (5.0, 5.0, math.pi / 2), LASER,
                         math.pi / 2)
    f2, _, _, _ = repulsive((5.0, 5.0), pts, 0.08, 2.0)
    assert f2[1] == pytest.approx(f[0], rel=1e-9) and abs(f2[0]) < 1e-6
    # the same wall 2.2 m ahead: beyond eta_0 = 2 m, no force, no potential
    pts = scan_obstacles(wall_scan(2.2), -1.57, INC, (0.0, 0.0, 0.0), LASER, math.pi / 2)
    f, u, p, _ = repulsive((0.0, 0.0), pts, 0.08, 2.0)
    assert np.allclose(f, 0.0) and u == 0.0 and p == 0


def test_repulsive_single_obstacle_matches_eqs_25_26():
    # one fake obstacle 0.5 m away along +x; the robot is pushed along -x
    for gamma in (2.0, 3.0):
        f, u, p, _ = repulsive((0.0, 0.0), [(0.5, 0.0)], 0.08, 2.0, gamma)
        term = 1 / 0.5 - 1 / 2.0
        assert u == pytest.approx(0.08 / gamma * term ** gamma)        # (25), not 0
        assert f == pytest.approx([-0.08 / 0.25 * term ** (gamma - 1), 0.0])  # (26)
        assert p == 1


def test_scan_obstacles_sector_offset_and_yaw():   # eqs. 23, 24
    r = np.full(720, np.inf)
    r[0] = 1.0         # -90 deg: outside a 90 degree sector
    r[360] = 1.0       # straight ahead
    r[200] = 1.0       # about -40 deg: inside
    pts = scan_obstacles(r, -1.57, INC, (1.0, 2.0, math.pi / 2), LASER, math.pi / 2)
    assert len(pts) == 2
    ahead = pts[np.argmin(np.abs(pts[:, 0] - 1.0))]
    # facing +y: the laser is at (1, 2.15), the return 1 m further along +y
    assert ahead == pytest.approx([1.0, 3.15], abs=3e-3)
    full = scan_obstacles(r, -1.57, INC, (0.0, 0.0, 0.0), LASER, math.pi)
    assert len(full) == 3
    r[361] = np.nan
    r[362] = 0.01                                     # below range_min: dropped
    assert len(scan_obstacles(r, -1.57, INC, (0, 0, 0), LASER, math.pi, range_min=0.1)) == 3


def ideal_run(planner, start, goal, obstacles=np.zeros((0, 2)), seconds=30.0):
    """The robot tracks the setpoints perfectly: q = sp_q, q_dot = sp_v."""
    planner.reset(start)
    steps, fired = [], []
    for _ in range(int(seconds / planner.gains.dt)):
        st = planner.step(planner.sp_q, planner.sp_v, goal, obstacles)
        steps.append(st)
        fired.append(st.local_minimum)
    return steps, fired


def test_damped_double_integrator_settles_on_the_goal():   # eqs. 30-34
    planner = ApfPlanner(ApfGains())          # the report's gains
    steps, fired = ideal_run(planner, (0.0, 0.0), (4.0, -3.0), seconds=25.0)
    last = steps[-1]
    assert last.sp_q == pytest.approx([4.0, -3.0], abs=0.02)
    assert np.hypot(*last.sp_v) < 0.01
    assert not any(fired)                      # eq. 35 never fires on the way or at the goal
    peak = max(np.hypot(*s.sp_v) for s in steps)
    assert peak == pytest.approx(1.6 / 2.5, rel=0.05)   # cruise at k_a / k
    # without damping the integrator keeps oscillating around the goal (6.1.3)
    undamped = ApfPlanner(ApfGains(k_d=0.0))
    steps, _ = ideal_run(undamped, (0.0, 0.0), (4.0, -3.0), seconds=25.0)
    assert max(np.hypot(*(s.sp_q - (4.0, -3.0))) for s in steps[-500:]) > 0.5


def trap_points():
    """A U-shaped obstacle open toward the robot, symmetric about y = 0."""
    ys = np.linspace(-1.5, 1.5, 61)
    xs = np.linspace(2.0, 3.0, 21)
    return np.vstack([np.column_stack((np.full_like(ys, 3.0), ys)),
                      np.column_stack((xs, np.full_like(xs, 1.5))),
                      np.column_stack((xs, np.full_like(xs, -1.5)))])


def test_eq35_fires_in_a_symmetric_trap_not_at_the_start():
    planner = ApfPlanner(ApfGains(lm_grace=1.0))
    steps, fired = ideal_run(planner, (0.0, 0.0), (6.0, 0.0), trap_points(), seconds=30.0)
    first = fired.index(True)
    assert first * planner.gains.dt > 1.0
    st = steps[first]
    assert np.hypot(*st.f_t) < 0.05 and st.u_t > 0.5
    assert 1.0 < st.sp_q[0] < 3.0 and abs(st.sp_q[1]) < 0.05      # stuck inside the U
    # a robot sitting still where the forces balance is "at the start" for lm_grace
    planner.reset(st.sp_q)
    assert not planner.step(st.sp_q, (0.0, 0.0), (6.0, 0.0), trap_points()).local_minimum


def test_eq35_persistence_and_speed_clamp():
    planner = ApfPlanner(ApfGains(lm_persist=0.5, max_speed=0.3))
    steps, fired = ideal_run(planner, (0.0, 0.0), (6.0, 0.0), trap_points(), seconds=30.0)
    assert max(np.hypot(*s.sp_v) for s in steps) <= 0.3 + 1e-9
    assert any(fired)
    held = [s for s in steps if np.hypot(*s.f_t) < 0.05 and s.u_t > 0.5]
    assert len(held) > 50                  # it only fired once the condition had held 0.5 s


def test_step_overrides_the_range_of_influence_and_the_speed_clamp_for_one_cycle():
    wall = np.array([[1.0, y] for y in np.linspace(-1.0, 1.0, 41)])   # 1 m ahead
    planner = ApfPlanner(ApfGains(max_speed=1.0))
    planner.reset((0.0, 0.0))
    full = planner.step((0.0, 0.0), (0.0, 0.0), (5.0, 0.0), wall)
    assert full.obstacles == 41 and full.f_r[0] < 0.0
    planner.reset((0.0, 0.0))
    near = planner.step((0.0, 0.0), (0.0, 0.0), (5.0, 0.0), wall, eta_0=0.8)
    assert near.obstacles == 0 and not near.f_r.any()       # nothing within 0.8 m
    planner.reset((0.0, 0.0))
    planner.sp_v = np.array([0.9, 0.0])
    slow = planner.step((0.0, 0.0), (0.9, 0.0), (5.0, 0.0), [], max_speed=0.5)
    assert math.hypot(*slow.sp_v) == pytest.approx(0.5)
    again = planner.step((0.0, 0.0), (0.5, 0.0), (5.0, 0.0), [])   # the gains' clamp again
    assert 0.5 < math.hypot(*again.sp_v) <= 1.0 + 1e-9
