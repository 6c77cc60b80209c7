"""Map scores that can fail (issue 15, apf_explorer.analysis.map_scores) on rooms.world:
the true map as a lidar maps it passes every goal; an all-free map, an all-occupied map,
and the true map shifted by 0.3 m or turned by 3 degrees each miss the goals (precision
>= 95 %, recall >= 90 % from issue 15), where the old agreement passed an all-free map."""
import math
import os

import numpy as np
import pytest

from apf_explorer.analysis import map_scores as S
from apf_explorer.errors import UserError
from apf_explorer.mapping.grid import compare_with_truth
from apf_explorer.mapping.mapfile import save_map
from apf_explorer.worlds.derived import Footprint

from mapworld import ORIGIN, RES, SIZE, lidar_map, moved

WORLD = os.path.join(os.path.dirname(__file__), '..', '..', 'worlds', 'rooms.world')
# Stations in free space of the base and the three rooms (bench/map_accuracy's route
# passes them); the robot turns a full circle at each: the lidar's 180 degrees see all
# round.
STATIONS = [(0.0, 0.0), (2.0, -1.5), (6.5, -2.6), (7.5, -6.0), (-6.5, -1.0), (-7.5, -6.0),
            (-1.0, 5.0), (6.5, 8.0), (7.5, 3.0)]


@pytest.fixture(scope='module')
def truth():
    return S.TrueWorld.from_sdf(WORLD)


@pytest.fixture(scope='module')
def path():
    yaws = np.arange(0.0, 2 * math.pi, 0.1)
    return np.array([(x, y, a) for x, y in STATIONS for a in yaws])


@pytest.fixture(scope='module')
def seen(truth, path):
    return truth.seen_points(S.sample_path(path), S.lidar_view_from_config())


def score(grid, truth, seen):
    return S.score_map(grid, RES, ORIGIN, truth, seen=seen)


def missed_goals(scores):
    return [name for name, _, met in S.check(scores) if not met]


def test_the_true_map_rasterised_passes_every_goal(truth, seen):
    s = score(lidar_map(truth.footprints), truth, seen)
    assert s.precision == 1.0 and s.false_occupied == 0.0
    assert s.recall == 1.0 and s.seen_wall_cells > 2000
    assert s.displacement_max_m <= RES                   # the cells on the surface
    assert S.passes(s) and missed_goals(s) == []


def test_an_all_free_map_fails_where_the_old_agreement_passed(truth, seen):
    grid = np.zeros((SIZE, SIZE), np.int8)
    s = score(grid, truth, seen)
    assert s.occupied_cells == 0 and s.precision is None      # nothing to be precise about
    assert s.recall == 0.0
    assert 'map precision >= 95 %' in missed_goals(s)
    assert 'map wall recall >= 90 %' in missed_goals(s)
    # the old figure: an agreement well above its 97 % goal for a map with no wall
    raster = truth.raster(ORIGIN[0], ORIGIN[1], RES, SIZE, SIZE)
    assert compare_with_truth(grid, raster)['agreement'] > 0.97


def test_an_all_occupied_map_fails(truth, seen):
    s = score(np.full((SIZE, SIZE), 100, np.int8), truth, seen)
    assert s.recall == 1.0                                    # every wall is "mapped" ...
    assert s.precision < 0.1 and s.false_occupied == 1.0      # ... and so is everything else
    assert s.displacement_m > 1.0
    assert {'map precision >= 95 %', 'map false-occupied <= 1 %'} <= set(missed_goals(s))


@pytest.mark.parametrize('dx, dy, turn', [(0.3, 0.0, 0.0), (0.0, 0.3, 0.0),
                                          (-0.3 / math.sqrt(2), 0.3 / math.sqrt(2), 0.0),
                                          (0.0, 0.0, 3.0), (0.0, 0.0, -3.0)])
def test_the_true_map_shifted_by_30_cm_or_turned_by_3_degrees_fails(truth, seen, dx, dy,
                                                                    turn):
    s = score(lidar_map(moved(truth.footprints, dx, dy, turn)), truth, seen)
    missed = missed_goals(s)
    assert 'map precision >= 95 %' in missed and 'map wall recall >= 90 %' in missed, s
    assert s.displacement_m > S.GOALS.displacement_max
    if not turn:                          # a shift displaces the walls across by 0.3 m
        assert s.displacement_max_m == pytest.approx(0.3, abs=1.5 * RES)


def test_a_small_error_stays_within_the_tolerance(truth, seen):
    # 2 cm off (under half a cell): the surface cells stay within one cell, goals met
    s = score(lidar_map(moved(truth.footprints, dx=0.02)), truth, seen)
    assert S.passes(s), S.failures(s)
    # spurious occupied cells in open space: 2 % of the known free cells
    grid = lidar_map(truth.footprints)
    far = np.argwhere(truth.surface_distance(S._cell_centres(
        ORIGIN, RES, *np.nonzero(grid == 0))) > 0.5)
    free_rows, free_cols = np.nonzero(grid == 0)
    pick = far[:: max(1, len(far) // int(0.02 * len(free_rows)))][:, 0]
    grid[free_rows[pick], free_cols[pick]] = 100
    s = score(grid, truth, seen)
    assert 0.015 < s.false_occupied < 0.03
    assert 'map false-occupied <= 1 %' in missed_goals(s)


def test_surface_distance_outside_inside_and_cylinders():
    box = Footprint('b', 'polygon', ((0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (0.0, 1.0)),
                    (1.0, 0.5), 0.0, 0.0, 1.0)
    cyl = Footprint('c', 'circle', (), (5.0, 0.0), 0.5, 0.0, 1.0)
    tw = S.TrueWorld.__new__(S.TrueWorld)
    tw.footprints = [box, cyl]
    pts = [(-1.0, 0.5), (1.0, 0.5), (0.1, 0.5), (3.0, 2.0), (5.0, 0.0), (6.0, 0.0)]
    assert tw.surface_distance(pts) == pytest.approx([1.0, 0.5, 0.1, math.sqrt(2), 0.5, 0.5])
    assert list(tw.inside(pts)) == [False, True, True, False, True, False]


def test_path_sampling_and_the_lidar_view_from_config():
    dense = np.column_stack((np.linspace(0, 1, 101), np.zeros(101), np.zeros(101)))
    kept = S.sample_path(dense)
    assert len(kept) == 11 and kept[-1][0] == 1.0
    yaw = np.arange(0.0, 6.2, 0.2)                        # turning on the spot
    spin = np.column_stack((np.zeros(len(yaw)), np.zeros(len(yaw)), yaw))
    assert len(S.sample_path(spin)) == len(yaw)
    view = S.lidar_view_from_config()
    # config/sim.yaml's lidar reaches 30 m; config/mapping.yaml uses beams up to 20 m
    assert view.range_max == 20.0 and view.samples == 720
    assert view.angle_min == pytest.approx(-1.57) and view.angle_max == pytest.approx(1.57)


def test_bad_input_is_one_line(truth, tmp_path):
    for args, what in [((np.zeros(5), RES, ORIGIN), 'expected a 2-D grid'),
                       ((np.zeros((4, 4)), 0.0, ORIGIN), 'resolution 0.0'),
                       ((np.zeros((4, 4)), RES, (float('nan'), 0, 0)), 'origin')]:
        with pytest.raises(UserError, match=what) as err:
            S.score_map(*args, truth)
        assert '\n' not in str(err.value)
    with pytest.raises(UserError, match='no such file'):
        S.TrueWorld.from_sdf(str(tmp_path / 'none.world'))
    # no map file: no scores, and every goal missed
    assert S.score_map_file(str(tmp_path / 'map.yaml'), truth) is None
    assert [met for _, _, met in S.check(None)] == [False] * 4


def test_score_map_file_reads_a_saved_map(truth, path, tmp_path):
    grid = lidar_map(truth.footprints)
    save_map(str(tmp_path / 'map'), grid.ravel().tolist(), SIZE, SIZE, RES, ORIGIN[0],
             ORIGIN[1], 0.0)
    s = S.score_map_file(str(tmp_path / 'map.yaml'), truth, path=path)
    assert s.path_poses == len(S.sample_path(path)) and S.passes(s)


def test_the_bag_report_scores_the_run_folders_map(tmp_path):
    """analyze_bag (analysis.cli) over a run folder with a bag and map.yaml: the key figures
    carry the map scores, each against its goal."""
    import json
    from apf_explorer.analysis.cli import analyse
    from bagtools import synthetic_bag
    truth = S.TrueWorld.from_sdf(WORLD)
    bag = synthetic_bag(str(tmp_path / 'mission.bag'), [(0.0, 0.0), (0.05, 0.0)], [0])
    grid = lidar_map(moved(truth.footprints, dx=0.3))
    save_map(str(tmp_path / 'map'), grid.ravel().tolist(), SIZE, SIZE, RES, ORIGIN[0],
             ORIGIN[1], 0.0)
    report, _, runs = analyse([bag], world=WORLD)
    s = runs[0].map_scores
    assert s is not None and s.path_poses == 2 and s.precision < 0.95
    text = open(report).read()
    assert 'Map precision >= 95 %' in text and 'MISSED' in text
    doc = json.load(open(str(tmp_path / 'analysis.json')))
    assert doc['runs'][0]['map_scores']['precision'] == pytest.approx(s.precision)
