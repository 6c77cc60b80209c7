"""Occupancy grid: beam rules, ray tracing on hand-made cases, a synthetic room, growth,
and the comparison with ground truth (apf_explorer.mapping.grid)."""
import math

import numpy as np
import pytest

from apf_explorer.mapping.grid import (FREE, OCCUPIED, UNKNOWN, OccupancyGrid,
                                       classify_beams, compare_with_truth,
                                       rasterize_footprints)
from apf_explorer.worlds.derived import Footprint

RES = 0.05


def square_room_ranges(pose, angles, half):
    """Exact ranges from pose (x, y, yaw) to the walls of the square |x|, |y| <= half."""
    x, y, th = pose
    a = th + np.asarray(angles)
    c, s = np.cos(a), np.sin(a)
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(c > 0, (half - x) / c, np.where(c < 0, (-half - x) / c, np.inf))
        ty = np.where(s > 0, (half - y) / s, np.where(s < 0, (-half - y) / s, np.inf))
    return np.minimum(tx, ty)


def test_classify_beams_follows_the_rules():
    r = np.array([np.nan, 0.0, -np.inf, -1.0, 0.05, np.inf, 30.0, 15.0, 5.0, 2.0, 28.0])
    valid, length, mark = classify_beams(r, range_min=0.1, range_max=30.0, max_range=25.0,
                                         max_urange=10.0)
    # NaN, 0, -inf, negative: skipped
    assert list(valid[:4]) == [False] * 4 and list(length[:4]) == [0.0] * 4
    # below range_min -> range_max -> no return; inf; = range_max: clear to maxUrange, no mark
    for k in (4, 5, 6):
        assert valid[k] and length[k] == 10.0 and not mark[k]
    assert valid[7] and length[7] == 10.0 and not mark[7]       # beyond maxUrange: cut
    assert valid[8] and length[8] == 5.0 and mark[8]            # normal
    assert valid[9] and length[9] == 2.0 and mark[9]
    assert valid[10] and length[10] == 10.0 and not mark[10]    # beyond maxRange: no return


def test_beam_along_x_clears_crossed_cells_and_marks_its_end():
    g = OccupancyGrid(RES, 0.0, 0.0, 1.0, 0.5)
    # from the centre of cell (0, 0) along +x, 0.5 m: ends in column 10
    g.integrate((0.025, 0.025), [(0.525, 0.025)], [True])
    assert g.visits[0, :10].tolist() == [1] * 10
    assert g.hits[0, :10].sum() == 0
    assert g.hits[0, 10] == 1 and g.visits[0, 10] == 1
    assert g.visits[0, 11:].sum() == 0 and g.visits[1:].sum() == 0
    occ = g.occupancy()
    assert occ[0, :10].tolist() == [FREE] * 10
    assert occ[0, 10] == OCCUPIED
    assert (occ[1:] == UNKNOWN).all()
    assert g.mean_hits()[0][0, 10] == pytest.approx(0.525)


def test_diagonal_beam_visits_the_diagonal_cells():
    g = OccupancyGrid(RES, 0.0, 0.0, 1.0, 1.0)
    g.integrate((0.025, 0.025), [(0.325, 0.325)], [True])     # cell (0, 0) -> cell (6, 6)
    expected = np.zeros_like(g.visits)
    for k in range(6):
        expected[k, k] = 1
    expected[6, 6] = 1
    assert (g.visits == expected).all()
    assert g.hits[6, 6] == 1 and g.hits.sum() == 1


def test_shallow_beam_is_a_bresenham_line():
    g = OccupancyGrid(RES, 0.0, 0.0, 1.0, 1.0)
    g.integrate((0.025, 0.025), [(0.425, 0.125)], [True])     # 8 columns, 2 rows up
    cols = {}
    for i, j in zip(*np.nonzero(g.visits)):
        cols.setdefault(j, []).append(i)
    assert sorted(cols) == list(range(9))                     # one cell per column
    assert all(len(v) == 1 for v in cols.values())
    rows = [cols[j][0] for j in range(9)]
    assert rows == sorted(rows) and rows[0] == 0 and rows[-1] == 2
    for j in range(9):                                        # nearest to the exact line
        assert abs(rows[j] - 2.0 * j / 8.0) <= 0.5


def test_inf_beam_clears_to_max_urange_and_marks_nothing():
    g = OccupancyGrid(RES, -1.0, -1.0, 1.0, 1.0)
    dirs = np.array([[1.0, 0.0]])
    valid, length, mark = classify_beams([np.inf], 0.1, 30.0, 29.99, 0.5)
    g.integrate_scan((0.0, 0.0, 0.0), (0.0, 0.0), dirs, length, valid, mark)
    assert g.hits.sum() == 0
    row = g.visits[20]                    # y = 0 is the bottom edge of row 20
    assert row[20:30].tolist() == [1] * 10    # x from 0 to 0.5: columns 20..29 crossed
    assert row[30:].sum() == 0                # the end cell at 0.5 m is not even cleared
    assert g.visits.sum() == 10


def test_end_in_the_start_cell_marks_only_it():
    g = OccupancyGrid(RES, 0.0, 0.0, 0.5, 0.5)
    g.integrate((0.01, 0.01), [(0.04, 0.02)], [True])
    assert g.visits.sum() == 1 and g.hits[0, 0] == 1


def test_occupancy_threshold_is_strict():
    g = OccupancyGrid(RES, 0.0, 0.0, 0.5, 0.5, occ_thresh=0.25)
    g.hits[0, 0], g.visits[0, 0] = 1, 4          # 0.25: not above -> free
    g.hits[0, 1], g.visits[0, 1] = 2, 7          # 0.29 -> occupied
    occ = g.occupancy()
    assert occ[0, 0] == FREE and occ[0, 1] == OCCUPIED and occ[0, 2] == UNKNOWN
    assert occ.dtype == np.int8


def test_synthetic_scan_in_a_square_room():
    """720 exact beams from inside a 4 x 4 m room: walls in the boundary cells, free inside."""
    half = 2.0
    g = OccupancyGrid(RES, -3.0, -3.0, 3.0, 3.0)
    angles = np.linspace(-math.pi, math.pi, 720, endpoint=False)
    dirs = np.column_stack((np.cos(angles), np.sin(angles)))
    pose = (0.3, -0.2, 0.4)
    # beams in the base frame: the laser at (0.1, 0) of the base
    laser_yaw_world = pose[2]
    lx = pose[0] + 0.1 * math.cos(pose[2])
    ly = pose[1] + 0.1 * math.sin(pose[2])
    ranges = square_room_ranges((lx, ly, laser_yaw_world), angles, half - 1e-9)
    valid, length, mark = classify_beams(ranges, 0.1, 30.0, 29.99, 10.0)
    g.integrate_scan(pose, (0.1, 0.0), dirs, length, valid, mark)
    occ = g.occupancy()
    xs, ys = g.cell_centres()
    cx, cy = np.meshgrid(xs, ys)
    occupied = occ == OCCUPIED
    # every occupied cell touches the wall line (its centre within half a cell + noise 0)
    wall_dist = np.minimum(np.abs(np.abs(cx) - half), np.abs(np.abs(cy) - half))
    assert occupied.sum() > 200
    assert (wall_dist[occupied] <= RES / 2 + 1e-9).all()
    assert (np.maximum(np.abs(cx[occupied]), np.abs(cy[occupied])) < half).all()   # inner side
    # the inside is known and free (away from the wall cells), the outside unknown
    inner = np.maximum(np.abs(cx), np.abs(cy)) < half - 2 * RES
    assert (occ[inner] == FREE).all()
    assert (occ[np.maximum(np.abs(cx), np.abs(cy)) > half + RES] == UNKNOWN).all()
    # the walls are closed: every boundary cell row/column has its wall cell
    for k, y in enumerate(ys):
        if abs(y) < half - RES:
            assert occ[k, np.argmin(np.abs(xs - (half - RES / 2)))] == OCCUPIED
            assert occ[k, np.argmin(np.abs(xs + (half - RES / 2)))] == OCCUPIED


def test_grid_grows_to_keep_far_beams_and_old_cells():
    g = OccupancyGrid(RES, -1.0, -1.0, 1.0, 1.0, grow_step=1.0, max_size=10.0)
    g.integrate((0.0, 0.0), [(0.5, 0.0)], [True])
    before = g.occupancy().copy()
    g.integrate((0.0, 0.0), [(-2.5, 0.0)], [True])
    assert g.origin_x == pytest.approx(-3.0) and g.origin_y == pytest.approx(-1.0)
    assert g.width == 80 and g.height == 40
    j, i = g.cell_of(-2.5, 0.0)
    assert g.occupancy()[i, j] == OCCUPIED
    j, i = g.cell_of(0.5, 0.0)
    assert g.occupancy()[i, j] == OCCUPIED
    # the old cells right of the second beam's start are untouched, shifted by 40 columns
    assert (g.occupancy()[:, 60:] == before[:, 20:]).all()
    assert (before[:, 20:] != UNKNOWN).sum() == 11


def test_grid_growth_is_capped_at_max_size():
    g = OccupancyGrid(RES, -1.0, -1.0, 1.0, 1.0, grow_step=1.0, max_size=3.0)
    g.integrate((0.0, 0.0), [(-10.0, 0.0)], [True])
    assert g.width == 60 and g.height == 40
    assert g.hits.sum() == 0                             # the end lies off the capped map
    assert g.visits[g.cell_of(0, 0)[1]].sum() == 41        # cleared up to the map edge


def test_reset_forgets_everything():
    g = OccupancyGrid(RES, -1.0, -1.0, 1.0, 1.0)
    g.integrate((0.0, 0.0), [(0.5, 0.3)], [True])
    g.reset()
    assert (g.occupancy() == UNKNOWN).all() and g.sum_x.sum() == 0


def test_rasterize_box_and_circle():
    box = Footprint("box", "polygon", ((0.0, 0.0), (1.0, 0.0), (1.0, 0.5), (0.0, 0.5)),
                    (0.5, 0.25), 0.0, 0.0, 1.0)
    circle = Footprint("cyl", "circle", (), (-1.0, -1.0), 0.5, 0.0, 1.0)
    high = Footprint("shelf", "circle", (), (1.0, -1.0), 0.3, 1.5, 2.0)
    mask = rasterize_footprints([box, circle, high], -2.0, -2.0, RES, 80, 80, zmin=0.2, zmax=0.2)
    assert mask.sum() * RES * RES == pytest.approx(0.5 + math.pi * 0.25, rel=0.03)
    xs = -2.0 + (np.arange(80) + 0.5) * RES
    assert mask[np.searchsorted(xs, 0.25), np.searchsorted(xs, 0.5)]
    assert not mask[np.searchsorted(xs, -1.0), np.searchsorted(xs, 1.0)]   # above the lidar


def test_compare_with_truth_scores_a_perfect_and_a_shifted_map():
    h = w = 60
    truth = np.zeros((h, w), bool)
    truth[:, 10:14] = True                          # a wall 4 cells (0.2 m) thick
    occupancy = np.full((h, w), UNKNOWN, np.int8)
    occupancy[:, 14:40] = FREE                      # seen from the right
    occupancy[:, 13] = OCCUPIED                     # its face
    perfect = compare_with_truth(occupancy, truth)
    assert perfect["agreement"] == 1.0
    assert perfect["seen_wall_cells"] == 60         # the front face only, not the back
    assert perfect["wall_coverage"] == 1.0
    assert perfect["occupied_precision"] == 1.0 and perfect["free_error"] == 0.0
    one_off = occupancy.copy()
    one_off[:, 13] = UNKNOWN
    one_off[:, 14] = OCCUPIED                       # one cell in front: within tolerance
    assert compare_with_truth(one_off, truth)["agreement"] == 1.0
    assert compare_with_truth(one_off, truth)["wall_coverage"] == 1.0
    shifted = occupancy.copy()
    shifted[:, 13] = UNKNOWN
    shifted[:, 16] = OCCUPIED                       # drawn 3 cells in front of the face
    worse = compare_with_truth(shifted, truth)
    assert worse["occupied_precision"] == 0.0
    assert worse["wall_coverage"] == 0.0
    assert worse["agreement"] == pytest.approx(25 / 26)
    inside = occupancy.copy()
    inside[:, 11] = FREE                            # free deep inside the wall: wrong
    assert compare_with_truth(inside, truth)["free_error"] > 0
    with pytest.raises(ValueError):
        compare_with_truth(occupancy[:10], truth)
