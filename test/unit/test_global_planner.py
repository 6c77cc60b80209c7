"""The global fallback planner (apf_explorer.navigation.global_planner, issue 14) on small
grids: a path around a U, no path when walled in, the inflation by the robot's radius and
the margin, unknown cells allowed at a cost, the compiled A* against the Python one."""
import math

import numpy as np
import pytest

from apf_explorer.navigation import global_planner as gp
from apf_explorer.params import ParamError

RES = 0.05


def empty(h=80, w=80, value=0):
    return np.full((h, w), value, dtype=np.int8)


def u_grid():
    """4 x 4 m; a U (arms 1.5 m, 2 m wide) open toward the start (west), the goal
    behind its back (east)."""
    d = empty()
    d[20:61, 50] = 100          # back, x = 2.5 m, y 1..3 m
    d[20, 20:51] = 100          # arms, x 1..2.5 m
    d[60, 20:51] = 100
    return gp.GridMap(d, RES)


def cells(grid, path):
    r, c = grid.to_cell(path)
    return np.floor(r).astype(int), np.floor(c).astype(int)


@pytest.mark.parametrize("use_kernel", [True, False])
def test_path_goes_around_a_u_and_never_through_it(use_kernel):
    grid = u_grid()
    planner = gp.GlobalPlanner(use_kernel=use_kernel)
    start, goal = (1.8, 2.0), (3.5, 2.0)          # inside the U's pocket; behind its back
    plan = planner.plan(grid, start, goal)
    assert plan.ok, plan.status
    assert np.allclose(plan.points[0], start, atol=RES) and np.allclose(plan.points[-1], goal,
                                                                        atol=RES)
    # it leaves through the mouth (west of the arms' ends) and goes round an arm
    assert plan.points[:, 0].min() < 1.0 - planner.cfg.robot_radius + RES
    assert plan.points[:, 1].max() > 3.0 + planner.cfg.robot_radius or \
        plan.points[:, 1].min() < 1.0 - planner.cfg.robot_radius
    # no point within the robot's radius of an occupied cell
    occ = np.argwhere(grid.data >= 50)
    occ_xy = grid.to_world(occ[:, 0], occ[:, 1])
    nearest = np.min(np.hypot(*(plan.points[:, None, :] - occ_xy[None]).transpose(2, 0, 1)),
                     axis=1)
    assert nearest.min() >= planner.cfg.robot_radius - RES
    # longer than the straight line, shorter than a silly detour
    assert 1.7 + 2.0 < plan.length < 8.0


@pytest.mark.parametrize("use_kernel", [True, False])
def test_no_path_when_walled_in(use_kernel):
    d = empty()
    d[30:51, 30] = d[30:51, 50] = 100
    d[30, 30:51] = d[50, 30:51] = 100              # a closed 1 m box around the start
    plan = gp.GlobalPlanner(use_kernel=use_kernel).plan(gp.GridMap(d, RES), (2.0, 2.0),
                                                        (3.5, 3.5))
    assert not plan.ok and plan.status == 'no path'


def test_a_gap_narrower_than_the_robot_is_closed_a_wider_one_open():
    cfg = gp.PlannerConfig(robot_radius=0.3, margin=0.2)
    for gap, passable in ((0.5, False), (0.8, True)):
        d = empty()
        d[:, 40] = 100                             # a wall across at x = 2 m ...
        half = int(round(gap / RES / 2))
        d[40 - half:40 + half, 40] = 0             # ... with a gap of ``gap`` m
        plan = gp.GlobalPlanner(cfg).plan(gp.GridMap(d, RES), (0.5, 2.0), (3.5, 2.0))
        assert plan.ok == passable, (gap, plan.status)


def two_gap_wall():
    """8 x 6 m; a wall across at x = 4 m with a 1.4 m gap on the straight line from the
    start to the goal (y = 2 m) and another one, 1.4 m too, 2.5 m north of it."""
    d = empty(120, 160)
    d[:, 80] = 100
    d[26:54, 80] = 0                               # y 1.3 .. 2.7 m
    d[76:104, 80] = 0                              # y 3.8 .. 5.2 m
    return gp.GridMap(d, RES)


@pytest.mark.parametrize("use_kernel", [True, False])
def test_a_disc_to_avoid_sends_the_path_through_the_other_gap(use_kernel):
    grid, planner = two_gap_wall(), gp.GlobalPlanner(use_kernel=use_kernel)
    start, goal, gap = (1.5, 2.0), (6.5, 2.0), np.array([4.0, 2.0])
    plain = planner.plan(grid, start, goal)
    assert plain.ok and np.hypot(*(plain.points - gap).T).min() < 0.1   # the near gap
    disc = (gap - (0.5, 0.0), 0.75, 10.0)       # a minimum met in front of it, twice
    plan = planner.plan(grid, start, goal, avoid=[disc])
    assert plan.ok, plan.status
    assert np.hypot(*(plan.points - disc[0]).T).min() > disc[1]       # round the disc ...
    crossing = plan.points[np.argmin(np.abs(plan.points[:, 0] - 4.0))]
    assert 3.8 < crossing[1] < 5.2                                     # ... via the far gap
    assert plan.length > plain.length
    # the cached cost grid is not changed by a search's discs
    assert planner.plan(grid, start, goal).length == pytest.approx(plain.length)


def test_a_disc_to_avoid_is_soft_the_only_way_still_passes_through_it():
    d = empty(120, 160)
    d[:, 80] = 100
    d[26:54, 80] = 0                               # one gap only
    grid, planner = gp.GridMap(d, RES), gp.GlobalPlanner()
    disc = ((4.0, 2.0), 0.75, 10.0)
    plan = planner.plan(grid, (1.5, 2.0), (6.5, 2.0), avoid=[disc])
    assert plan.ok, plan.status
    assert np.hypot(*(plan.points - disc[0]).T).min() < 0.25            # through its middle


def test_add_discs_raises_the_cost_inside_the_disc_only_and_keeps_lethal_cells():
    grid = two_gap_wall()
    cost = gp.cost_grid(grid, gp.PlannerConfig())
    out = gp.add_discs(grid, cost, [((2.0, 2.0), 0.5, 7.0), ((9.0, 9.0), 0.5, 7.0),
                                    ((4.0, 0.5), 0.6, 7.0)])
    r, c = grid.cell_index((2.0, 2.0))
    assert out[r, c] == pytest.approx(cost[r, c] + 7.0)
    r, c = grid.cell_index((2.0, 2.6))             # 0.6 m from the centre: outside
    assert out[r, c] == cost[r, c]
    assert np.array_equal(np.isfinite(out), np.isfinite(cost))
    changed = np.argwhere(out != cost)
    xy = grid.to_world(changed[:, 0], changed[:, 1])
    assert (np.minimum(np.hypot(*(xy - (2.0, 2.0)).T), np.hypot(*(xy - (4.0, 0.5)).T))
            <= 0.6 + RES).all()


def test_inflation_lethal_within_the_radius_then_a_falling_cost_band():
    d = empty(40, 81)
    d[:, 40] = 100                                 # a wall along x = 2.025 m
    cfg = gp.PlannerConfig(robot_radius=0.3, margin=0.3, margin_cost=6.0, unknown_cost=0.0)
    cost = gp.cost_grid(gp.GridMap(d, RES), cfg)
    row = cost[20]
    dist = np.abs(np.arange(81) - 40) * RES        # distance of each cell centre to the wall's
    assert np.all(np.isinf(row[dist < 0.3 - 1e-9]))
    band = (dist >= 0.3) & (dist < 0.6)
    expected = 1.0 + 6.0 * (1.0 - (dist[band] - 0.3) / 0.3)
    assert row[band] == pytest.approx(expected, abs=1e-5)
    assert np.all(row[dist >= 0.6] == 1.0)


def test_obstacle_distance_is_euclidean_up_to_its_limit():
    occ = np.zeros((30, 30), bool)
    occ[10, 12] = occ[25, 3] = True
    d = gp.obstacle_distance(occ, 8)
    rr, cc = np.mgrid[0:30, 0:30]
    brute = np.minimum(np.hypot(rr - 10, cc - 12), np.hypot(rr - 25, cc - 3))
    near = brute <= 8
    assert d[near] == pytest.approx(brute[near])
    assert np.all((d[~near] > 8.0) & (d[~near] <= 9.0))


def test_unknown_cells_are_allowed_but_cost_more():
    d = empty(40, 80, value=-1)                    # all unknown ...
    d[:20] = 0                                     # ... but the lower half, seen free
    planner = gp.GlobalPlanner(gp.PlannerConfig(unknown_cost=3.0))
    through = planner.plan(gp.GridMap(d, RES), (0.5, 1.5), (3.5, 1.5))
    assert through.ok                              # start and goal in unknown cells
    r, _ = cells(gp.GridMap(d, RES), through.points[len(through.points) // 2])
    assert r < 20                                  # it dips into the known free half
    d[:20] = -1
    assert gp.GlobalPlanner().plan(gp.GridMap(d, RES), (0.5, 1.5), (3.5, 1.5)).ok


def test_start_and_goal_in_the_lethal_band_move_to_the_nearest_free_cell():
    d = empty()
    d[:, 40] = 100
    d[30:50, 40] = 0                               # a 1 m door
    planner = gp.GlobalPlanner()
    plan = planner.plan(gp.GridMap(d, RES), (1.85, 0.5), (2.2, 0.5))  # both near the wall
    assert plan.ok
    assert math.hypot(*(plan.points[0] - (1.85, 0.5))) <= planner.cfg.start_search_radius
    assert planner.plan(gp.GridMap(d, RES), (1.85, 0.5), (2.2, 0.5)).length > 2.0


def test_rotated_and_shifted_grid_plans_in_the_planning_frame():
    grid = u_grid()
    yaw = 0.3
    moved = gp.GridMap(grid.data, RES, (1.0, -2.0, yaw))
    c, s = math.cos(yaw), math.sin(yaw)

    def place(p):
        return (1.0 + c * p[0] - s * p[1], -2.0 + s * p[0] + c * p[1])
    # start and goal at cell centres: on a cell boundary (1.8 m = 36 cells) the rounding
    # of the rotation picks either cell, and the two plans start from different cells
    start, goal = (1.825, 2.025), (3.525, 2.025)
    a = gp.GlobalPlanner().plan(grid, start, goal)
    b = gp.GlobalPlanner().plan(moved, place(start), place(goal))
    assert b.ok and b.length == pytest.approx(a.length, rel=1e-6)
    assert np.allclose(b.points[-1], place(a.points[-1]), atol=1e-9)


def test_kernel_and_python_agree_on_random_grids():
    if gp.load_kernel() is None:
        pytest.skip("no C compiler: only the Python A* runs here")
    rng = np.random.default_rng(3)
    for _ in range(20):
        cost = rng.uniform(1.0, 4.0, (30, 40)).astype(np.float32)
        cost[rng.random((30, 40)) < 0.25] = np.inf
        cost[0, 0] = cost[29, 39] = 1.0
        a = gp.astar(cost, (0, 0), (29, 39), use_kernel=True)
        b = gp.astar_python(cost, (0, 0), (29, 39))
        assert (a is None) == (b is None)
        if a is not None:
            def length(p):
                return sum((math.sqrt(2) if (r0 != r1 and c0 != c1) else 1.0)
                           * 0.5 * (cost[r0, c0] + cost[r1, c1])
                           for (r0, c0), (r1, c1) in zip(p, p[1:]))
            assert length(a) == pytest.approx(length(b), rel=1e-4)


def test_from_flat_reads_an_occupancy_grids_data_and_refuses_a_wrong_size():
    flat = np.array([0, 100, -1, 0, 0, 0], dtype=np.int8)
    g = gp.GridMap.from_flat(flat.tobytes(), 3, 2, 0.1, (0.0, 0.0, 0.0))
    assert g.data.shape == (2, 3) and g.data[0, 1] == 100 and g.data[0, 2] == -1
    assert g.cell_index((0.15, 0.05)) == (0, 1) and g.cell_index((0.35, 0.0)) is None
    with pytest.raises(ValueError):
        gp.GridMap.from_flat(flat, 4, 2, 0.1, (0.0, 0.0, 0.0))


def test_bad_configuration_is_a_one_line_error():
    with pytest.raises(ParamError, match="robot_radius"):
        gp.PlannerConfig(robot_radius=-1.0).check()
    with pytest.raises(ParamError, match="occupied_threshold"):
        gp.PlannerConfig(occupied_threshold=0).check()
