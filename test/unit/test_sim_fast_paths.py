"""The simulator's fast paths (issue 8) give what the plain versions give: the wheel PID
in floats, the lidar's back-face culling, the matcher's field from the grid's sums."""
import math
import os

import numpy as np
import pytest

from apf_explorer.sim import raycast2d
from apf_explorer.sim.pid import WheelPID
from apf_explorer.worlds.derived import footprints_2d
from apf_explorer.worlds.sdf_reader import load_world

ROOMS = os.path.join(os.path.dirname(__file__), "..", "..", "worlds", "rooms.world")


def test_pid_pair_equals_array_pid():
    a = WheelPID(100, 0.5, 10, effective_inertia=0.048, torque_limit=3.0, i_clamp=0.2)
    b = WheelPID(100, 0.5, 10, effective_inertia=0.048, torque_limit=3.0, i_clamp=0.2)
    rng = np.random.default_rng(3)
    for k in range(2000):      # saturating torques, then a steady error that clamps
        ref, meas = rng.uniform(-8, 8, 2), rng.uniform(-8, 8, 2)
        if k >= 1000:
            ref, meas = np.array([8.0, -8.0]), np.zeros(2)
        ta = a.torque(ref, meas, 0.001)
        tb = b.torque_pair(ref[0], ref[1], meas[0], meas[1], 0.001)
        assert tb == pytest.approx(tuple(ta), rel=1e-12, abs=1e-15)
        assert b.integral == pytest.approx(a.integral, rel=1e-12, abs=1e-15)
    assert np.abs(a.integral).max() == pytest.approx(0.2 / 0.5)     # the clamp was hit


def brute_force(world, origin, dirs, t_min, t_max):
    """Every footprint edge and circle against every ray, no culling."""
    best = np.full(len(dirs), np.inf)
    for fp in footprints_2d(world):
        if not fp.zmin <= origin[2] <= fp.zmax:
            continue
        if fp.kind == "circle":
            for k, (dx, dy) in enumerate(dirs):
                cx, cy = fp.centre[0] - origin[0], fp.centre[1] - origin[1]
                b = dx * cx + dy * cy
                disc = b * b - (cx * cx + cy * cy - fp.radius ** 2)
                if disc < 0:
                    continue
                for t in (b - math.sqrt(disc), b + math.sqrt(disc)):
                    if t >= t_min:
                        best[k] = min(best[k], t)
                        break
            continue
        pts = list(fp.points)
        for (px, py), (qx, qy) in zip(pts, pts[1:] + pts[:1]):
            ex, ey = qx - px, qy - py
            wx, wy = px - origin[0], py - origin[1]
            for k, (dx, dy) in enumerate(dirs):
                den = dx * ey - dy * ex
                if abs(den) <= 1e-12:
                    continue
                t, s = (wx * ey - wy * ex) / den, (wx * dy - wy * dx) / den
                if 0 <= s <= 1 and t >= t_min:
                    best[k] = min(best[k], t)
    best[best > t_max] = np.inf
    return best


def test_lidar_culling_matches_brute_force():
    world = load_world(ROOMS)
    caster = raycast2d.PlanarRaycaster(world)
    rng = np.random.default_rng(7)
    angles = np.linspace(-1.57, 1.57, 90)
    # random poses, some inside walls and right against them (culling must not apply)
    origins = [(rng.uniform(-10.3, 10.3), rng.uniform(-10.3, 10.3), 0.2) for _ in range(12)]
    origins += [(-5.0, -10.0, 0.2), (-5.0, -9.85, 0.2), (-5.0, -9.78, 0.2)]
    for ox, oy, oz in origins:
        yaw = rng.uniform(-math.pi, math.pi)
        dirs = np.column_stack((np.cos(angles + yaw), np.sin(angles + yaw)))
        fast = caster.cast((ox, oy, oz), dirs, 0.1, 30.0)
        slow = brute_force(world, (ox, oy, oz), dirs, 0.1, 30.0)
        assert np.array_equal(np.isinf(fast), np.isinf(slow))
        finite = np.isfinite(slow)
        assert fast[finite] == pytest.approx(slow[finite], abs=1e-9)


def test_lidar_kernel_gives_the_numpy_bits():
    """raycast2d_kernel.c against the numpy version: the same distances, bit for bit, in
    the rooms world (boxes and cylinders), from outside, inside and right against them."""
    world = load_world(ROOMS)
    fast = raycast2d.PlanarRaycaster(world)
    slow = raycast2d.PlanarRaycaster(world, use_kernel=False)
    if fast._kernel is None:
        pytest.skip("no C compiler: the numpy version is the one in use")
    rng = np.random.default_rng(11)
    angles = np.linspace(-1.57, 1.57, 720)
    circles = [fp for fp in fast.footprints if fp.kind == "circle"]
    assert circles                                 # the ray-circle branch is exercised
    origins = [(rng.uniform(-10.3, 10.3), rng.uniform(-10.3, 10.3), z)
               for z in (0.2, 0.05, 2.5) for _ in range(15)]
    origins += [(c.centre[0], c.centre[1], 0.2) for c in circles[:3]]   # inside a cylinder
    origins += [(-5.0, -10.0, 0.2), (-5.0, -9.85, 0.2), (-5.0, -9.78, 0.2)]
    hits = 0
    for ox, oy, oz in origins:
        yaw = rng.uniform(-math.pi, math.pi)
        dirs = np.column_stack((np.cos(angles + yaw), np.sin(angles + yaw)))
        a = fast.cast((ox, oy, oz), dirs, 0.1, 30.0)
        b = slow.cast((ox, oy, oz), dirs, 0.1, 30.0)
        assert a.tobytes() == b.tobytes(), (ox, oy, oz)
        hits += int(np.isfinite(a).sum())
    assert hits > 1000


def test_matcher_field_from_sums_equals_field_from_means():
    from apf_explorer.mapping.matcher import LikelihoodField
    rng = np.random.default_rng(5)
    shape = (40, 50)
    hits = rng.integers(0, 3, shape).astype(float)
    occupied = hits > 1
    sx, sy = rng.normal(size=shape) * hits, rng.normal(size=shape) * hits
    sux, suy = rng.normal(size=shape) * hits, rng.normal(size=shape) * hits
    with np.errstate(invalid="ignore", divide="ignore"):
        means = [a / hits for a in (sx, sy, sux, suy)]
    plain = LikelihoodField(occupied, -1.0, -2.0, 0.05, means[0], means[1], 0.4,
                            means[2], means[3])
    lazy = LikelihoodField(occupied, -1.0, -2.0, 0.05, max_dist=0.4,
                           sums=(sx, sy, sux, suy, hits))
    x, y = rng.uniform(-1.2, 1.7, 500), rng.uniform(-2.2, 0.2, 500)   # some off the map
    ux, uy = np.cos(x * 7), np.sin(x * 7)
    assert np.array_equal(plain.distance(x, y, ux, uy), lazy.distance(x, y, ux, uy))
    assert np.array_equal(plain.distance(x, y), lazy.distance(x, y))
    for a, b in zip(plain.normals(x, y), lazy.normals(x, y)):
        assert np.array_equal(a, b)
    # reusing the labels of an unchanged occupancy gives the same field
    again = LikelihoodField(occupied, -1.0, -2.0, 0.05, max_dist=0.4,
                            sums=(sx, sy, sux, suy, hits), labels=lazy.labels)
    assert np.array_equal(again.distance(x, y, ux, uy), lazy.distance(x, y, ux, uy))
