"""Global fallback planner timing (issue 14: < 50 ms for the 20 x 20 m map at 0.05 m):
bench/global_planner [--world W] [--repeat N]. Rasterises the world's footprints (a
perfect map: walls, cylinders, a trap) into an occupancy grid of the mapping node's size
(24 x 24 m at 0.05 m, config/mapping.yaml), then times, over N runs, the cost grid
(inflation) and A* between the legs' points of the tour (compiled kernel, and the Python
search once for comparison). Prints the figures; no ROS needed."""
import argparse
import time

import numpy as np


def raster(world, x0, y0, size, res):
    from apf_explorer.worlds.derived import footprints_2d
    n = int(round(size / res))
    ys, xs = np.mgrid[0:n, 0:n]
    cx, cy = x0 + (xs + 0.5) * res, y0 + (ys + 0.5) * res
    occ = np.zeros((n, n), bool)
    for fp in footprints_2d(world):
        if fp.kind == "circle":
            occ |= np.hypot(cx - fp.centre[0], cy - fp.centre[1]) <= fp.radius
            continue
        p = np.asarray(fp.points, dtype=float)
        inside = np.ones_like(occ)
        area = np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
        for a, b in zip(p, np.roll(p, -1, axis=0)):
            cross = (b[0] - a[0]) * (cy - a[1]) - (b[1] - a[1]) * (cx - a[0])
            inside &= cross * np.sign(area) >= -1e-9
        occ |= inside
    return np.where(occ, 100, 0).astype(np.int8)


def main():
    from apf_explorer.navigation import global_planner as gp
    from apf_explorer.worlds.sdf_reader import load_world
    from apf_explorer.worlds import generator
    ap = argparse.ArgumentParser(prog="bench/global_planner", description=__doc__.split("\n")[0])
    ap.add_argument("--world", help="world file (default: a generated trap world on the way "
                                    "to room 2)")
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    if args.world:
        world = load_world(args.world)
    else:
        world = generator.trap_world(0).world
    res = 0.05
    data = raster(world, -12.0, -12.0, 24.0, res)
    grid = gp.GridMap(data, res, (-12.0, -12.0, 0.0))
    planner = gp.GlobalPlanner()
    print("grid %d x %d cells (%.0f x %.0f m at %.2f m), compiled kernel: %s"
          % (data.shape[1], data.shape[0], 24.0, 24.0, res,
             "yes" if planner.use_kernel else "no (Python)"))
    legs = [((0.0, 0.0), (7.8, -2.5)), ((4.5, -1.5), (-7.5, -1.5)),
            ((-4.0, -1.5), (7.5, 8.0)), ((4.2, 6.9), (0.0, 0.0)), ((-7.5, -1.5), (7.5, 8.0))]
    costs = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        gp.cost_grid(grid, planner.cfg)
        costs.append(time.perf_counter() - t0)
    print("cost grid (inflation): median %.1f ms, max %.1f ms" % (
        1e3 * np.median(costs), 1e3 * max(costs)))
    for a, b in legs:
        times = []
        for _ in range(args.repeat):
            fresh = gp.GridMap(data, res, (-12.0, -12.0, 0.0))   # no cached costs
            plan = planner.plan(fresh, a, b)
            times.append(plan.seconds)
        py = gp.GlobalPlanner(use_kernel=False).plan(grid, a, b)
        print("(%5.1f, %5.1f) -> (%5.1f, %5.1f): %-7s %5.1f m; plan incl. cost grid median "
              "%.1f ms, max %.1f ms (Python A* search alone: %.0f ms)"
              % (a + b + (plan.status, plan.length, 1e3 * np.median(times), 1e3 * max(times),
                          1e3 * py.seconds)))
    return 0
