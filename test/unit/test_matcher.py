"""Scan matcher and mapping step (apf_explorer.mapping.matcher) on synthetic worlds, and
the node's parameter checks and laser geometry (apf_explorer.mapping.node, no master).

The issue's case: a known offset of 0.2 m and 5 degrees between the odometry prediction
and the true pose is recovered against a map built from another pose. Bounds: 1 cm and
0.3 degrees, i.e. a fifth of a 5 cm cell and well below the 0.05 rad first step; the
synthetic ranges are exact, so what is left is the matcher's own error.
"""
import math
import os

import numpy as np
import pytest
import yaml

from apf_explorer.mapping import node
from apf_explorer.mapping.grid import OccupancyGrid, classify_beams
from apf_explorer.geometry import se2_compose, se2_inverse, wrap_angle
from apf_explorer.mapping.matcher import LikelihoodField, Mapper, ScanMatcher, gaussian_entropy
from apf_explorer.params import ParamError

RES = 0.05
ANGLES = np.linspace(-1.57, 1.57, 720)            # the simulated Hokuyo's beams
LASER = (0.15, 0.0)                               # laser position in the base frame

# A 10 x 8 m room with a pillar, a box and a slanted wall: enough structure to fix a pose.
SEGMENTS = [(-5, -4, 5, -4), (5, -4, 5, 4), (5, 4, -5, 4), (-5, 4, -5, -4),
            (1, 1, 2, 1), (2, 1, 2, 2), (2, 2, 1, 2), (1, 2, 1, 1),
            (-3, -1, -2, -3), (2.5, -2.5, 3.5, -2.5), (3.5, -2.5, 3.5, -1.5)]
CORRIDOR = [(-20, -1, 20, -1), (-20, 1, 20, 1)]


def raycast(pose, angles, segments):
    """Exact ranges from the laser of base ``pose`` to the nearest segment (inf if none)."""
    x, y, th = pose
    ox, oy = x + math.cos(th) * LASER[0], y + math.sin(th) * LASER[0]
    a = th + np.asarray(angles)[:, None]
    dx, dy = np.cos(a), np.sin(a)
    seg = np.asarray(segments, dtype=float)
    ax, ay, bx, by = (seg[:, k][None, :] for k in range(4))
    ex, ey = bx - ax, by - ay
    den = dx * (-ey) - dy * (-ex)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((ax - ox) * (-ey) - (ay - oy) * (-ex)) / den
        u = (dx * (ay - oy) - dy * (ax - ox)) / den
    hit = (np.abs(den) > 1e-12) & (t > 1e-9) & (u >= 0) & (u <= 1)
    return np.where(hit, t, np.inf).min(axis=1)


def beam_dirs():
    return np.column_stack((np.cos(ANGLES), np.sin(ANGLES)))


def end_points(ranges, max_urange=10.0):
    valid, length, mark = classify_beams(ranges, 0.1, 30.0, 29.99, max_urange)
    return np.asarray(LASER) + beam_dirs()[mark] * length[mark][:, None]


def build_map(poses, segments=SEGMENTS, extent=6.0):
    g = OccupancyGrid(RES, -extent, -extent, extent, extent)
    for pose in poses:
        valid, length, mark = classify_beams(raycast(pose, ANGLES, segments), 0.1, 30.0, 29.99,
                                             10.0)
        g.integrate_scan(pose, LASER, beam_dirs(), length, valid, mark)
    return g


def field_of(g):
    mx, my = g.mean_hits()
    return LikelihoodField(g.occupied_mask(), g.origin_x, g.origin_y, g.resolution, mx, my,
                           max_dist=1.0)


@pytest.fixture(scope="module")
def room_map():
    # looking around from the middle of the room, as a robot turning on the spot would
    return build_map([(0.0, 0.0, k * math.pi / 2) for k in range(4)])


def test_se2_helpers():
    a, b = (1.0, 2.0, 0.5), (-0.3, 0.7, -2.0)
    ab = se2_compose(a, b)
    back = se2_compose(se2_inverse(a), ab)
    assert back == pytest.approx(b)
    assert se2_compose(a, se2_inverse(a)) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    assert wrap_angle(math.pi) == pytest.approx(-math.pi)
    assert wrap_angle(3 * math.pi + 0.1) == pytest.approx(-math.pi + 0.1)


def test_likelihood_field_measures_to_mean_hit_points():
    occupied = np.zeros((20, 20), bool)
    occupied[10, 5] = True
    mean_x = np.zeros((20, 20))
    mean_y = np.zeros((20, 20))
    mean_x[10, 5], mean_y[10, 5] = 0.26, 0.51      # a hit point inside cell (10, 5)
    f = LikelihoodField(occupied, 0.0, 0.0, RES, mean_x, mean_y, max_dist=0.4)
    assert f.distance(0.26, 0.51) == pytest.approx(0.0)
    assert f.distance(0.56, 0.91) == pytest.approx(0.5 if 0.5 < 0.4 else 0.4)
    assert f.distance(0.26 + 0.3, 0.51) == pytest.approx(0.3)
    assert f.distance(-5.0, 3.0) == pytest.approx(0.4)          # off the map
    gx, gy = f.gradient(np.array([0.36]), np.array([0.51]))
    assert gx[0] == pytest.approx(1.0) and gy[0] == pytest.approx(0.0, abs=1e-12)
    assert LikelihoodField(np.zeros((5, 5), bool), 0, 0, RES).empty


@pytest.mark.parametrize("true_pose", [(0.5, -0.3, 0.2), (-1.0, 1.5, -2.0), (0.3, 0.3, 3.0)])
@pytest.mark.parametrize("offset", [(0.2, 0.0, 5.0), (0.0, -0.2, -5.0),
                                    (0.2 / math.sqrt(2), 0.2 / math.sqrt(2), 5.0)])
def test_matcher_recovers_a_known_offset(room_map, true_pose, offset):
    """0.2 m and 5 degrees off, in several directions and from several poses."""
    field = field_of(room_map)
    points = end_points(raycast(true_pose, ANGLES, SEGMENTS))
    predicted = (true_pose[0] + offset[0], true_pose[1] + offset[1],
                 true_pose[2] + math.radians(offset[2]))
    result = ScanMatcher().match(field, predicted, points)
    assert result.accepted, result
    assert math.hypot(result.pose[0] - true_pose[0], result.pose[1] - true_pose[1]) < 0.01
    assert abs(wrap_angle(result.pose[2] - true_pose[2])) < math.radians(0.3)
    assert result.score > 0.8 > result.initial_score


def test_matcher_refuses_bad_matches(room_map):
    field = field_of(room_map)
    points = end_points(raycast((0.5, -0.3, 0.2), ANGLES, SEGMENTS))
    m = ScanMatcher()
    empty = LikelihoodField(np.zeros((10, 10), bool), 0.0, 0.0, RES)
    assert not m.match(empty, (0.5, -0.3, 0.2), points).accepted
    assert "end points" in m.match(field, (0.5, -0.3, 0.2), points[:5]).reason
    # far off: whatever the climb finds is either poor or too far from the prediction
    r = ScanMatcher(max_correction_linear=0.1).match(field, (0.8, -0.3, 0.2), points)
    assert not r.accepted and "beyond the limits" in r.reason
    r = ScanMatcher(minimum_score=0.99).match(field, (0.5, -0.3, 0.2), points)
    assert not r.accepted and "minimum_score" in r.reason


def test_covariance_is_large_along_a_corridor():
    g = build_map([(0.0, 0.0, 0.0), (0.0, 0.0, math.pi)], CORRIDOR, extent=12.0)
    field = field_of(g)
    pose = (0.3, 0.1, 0.05)
    points = end_points(raycast(pose, ANGLES, CORRIDOR))
    cov = ScanMatcher().covariance(field, pose, points)
    assert cov[0, 0] > 100 * cov[1, 1]        # along the corridor: unconstrained
    assert cov[0, 0] == pytest.approx(1.0, rel=0.05)   # ... only the weak prior
    room = build_map([(0.0, 0.0, k * math.pi / 2) for k in range(4)])
    points = end_points(raycast((0.5, -0.3, 0.2), ANGLES, SEGMENTS))
    cov_room = ScanMatcher().covariance(field_of(room), (0.5, -0.3, 0.2), points)
    assert gaussian_entropy(cov_room) < gaussian_entropy(cov) - 3.0


def drive_mapper(matcher, yaw_drift_per_m=0.05):
    """A square-ish drive in the room with odometry whose yaw drifts by
    ``yaw_drift_per_m`` rad per metre; returns (true poses, mapper poses, odom poses)."""
    grid = OccupancyGrid(RES, -6.0, -6.0, 6.0, 6.0)
    mapper = Mapper(grid, matcher, linear_update=0.2, angular_update=0.1, max_range=29.99,
                    max_urange=10.0)
    waypoints = [(-2.0, -2.5), (3.0, -3.2), (4.0, 0.0), (3.0, 3.0), (-4.0, 3.0), (-4.0, -2.0)]
    truth, odom_poses, mapped = [], [], []
    pose = (-4.0, -3.0, 0.0)
    odom = pose
    step = 0.05
    for gx, gy in waypoints:
        while True:
            dx, dy = gx - pose[0], gy - pose[1]
            dist = math.hypot(dx, dy)
            if dist < step:
                break
            heading = math.atan2(dy, dx)
            turn = wrap_angle(heading - pose[2])
            if abs(turn) > 1e-9:                        # turn on the spot, in 0.05 rad steps
                dth = max(-0.05, min(0.05, turn))
                inc = (0.0, 0.0, dth)
            else:
                inc = (step, 0.0, 0.0)
            pose = se2_compose(pose, inc)
            # odometry: the same increment, with a yaw error growing with the distance
            odom = se2_compose(odom, (inc[0], inc[1], inc[2] + yaw_drift_per_m * inc[0]))
            ranges = raycast(pose, ANGLES, SEGMENTS)
            u = mapper.add_scan(0.0, odom, ranges, 0.1, 30.0, LASER, beam_dirs())
            if u.processed:
                truth.append(pose)
                mapped.append(u.pose)
                odom_poses.append(odom)
    return np.array(truth), np.array(mapped), np.array(odom_poses), mapper


def test_mapper_processes_scans_by_distance_and_angle():
    grid = OccupancyGrid(RES, -6.0, -6.0, 6.0, 6.0)
    mapper = Mapper(grid, None, linear_update=0.2, angular_update=0.1, temporal_update=1.0)
    ranges = raycast((0.0, 0.0, 0.0), ANGLES, SEGMENTS)
    add = lambda t, pose: mapper.add_scan(t, pose, ranges, 0.1, 30.0, LASER, beam_dirs())
    assert add(0.0, (0.0, 0.0, 0.0)).processed          # the first scan always
    assert not add(0.1, (0.1, 0.0, 0.0)).processed
    assert add(0.2, (0.2, 0.0, 0.0)).processed          # 0.2 m travelled
    assert not add(0.3, (0.2, 0.0, 0.06)).processed
    assert add(0.4, (0.2, 0.0, 0.12)).processed         # 0.12 rad turned
    assert not add(0.5, (0.2, 0.0, 0.12)).processed
    assert add(1.5, (0.2, 0.0, 0.12)).processed         # temporal update, 1 s later
    assert mapper.processed == 4 and mapper.correction == (0.0, 0.0, 0.0)
    mapper.reset()
    assert mapper.processed == 0 and add(2.0, (1.0, 1.0, 0.0)).processed


def test_matching_keeps_the_pose_despite_odometry_yaw_drift():
    truth, mapped, odom, mapper = drive_mapper(ScanMatcher())
    _, unmatched, _, _ = drive_mapper(None)
    err = np.hypot(*(mapped[:, :2] - truth[:, :2]).T)
    err_odom = np.hypot(*(unmatched[:, :2] - truth[:, :2]).T)
    yaw_err = np.abs(wrap_angle(mapped[:, 2] - truth[:, 2]))
    assert err_odom.max() > 0.5                 # the drift is real: half a metre and more
    assert err.max() < 0.03 and yaw_err.max() < math.radians(0.5)
    assert mapper.matched == mapper.processed - 1
    # the correction is what turns odometry into the map pose
    assert se2_compose(mapper.correction, tuple(odom[-1])) == pytest.approx(tuple(mapped[-1]),
                                                                         abs=1e-9)


def test_both_faces_of_a_thin_wall_are_told_apart():
    """A 0.2 m wall mapped from both sides: a scan of one face, predicted 0.2 m off
    (onto the other face), scores as well there as at the truth by distance alone; with
    the beams' directions the other face does not count and the match is right."""
    wall = [(-4, 0.1, 4, 0.1), (-4, -0.1, 4, -0.1), (-4, -0.1, -4, 0.1), (4, -0.1, 4, 0.1),
            (1, 0.1, 1, 3), (-1, -0.1, -1, -3)]           # a fin on each side fixes x
    g = OccupancyGrid(RES, -6.0, -6.0, 6.0, 6.0)
    for pose in [(0.0, 2.0, -math.pi / 2), (2.5, 2.0, -math.pi / 2), (-2.5, 2.0, -math.pi / 2),
                 (0.0, -2.0, math.pi / 2), (2.5, -2.0, math.pi / 2), (-2.5, -2.0, math.pi / 2)]:
        valid, length, mark = classify_beams(raycast(pose, ANGLES, wall), 0.1, 30.0, 29.99, 10.0)
        g.integrate_scan(pose, LASER, beam_dirs(), length, valid, mark)
    mx, my = g.mean_hits()
    ux, uy = g.mean_directions()
    field = LikelihoodField(g.occupied_mask(), g.origin_x, g.origin_y, RES, mx, my, 1.0, ux, uy)
    true_pose = (0.3, 1.5, -math.pi / 2 + 0.05)
    valid, length, mark = classify_beams(raycast(true_pose, ANGLES, wall), 0.1, 30.0, 29.99, 10.0)
    points = np.asarray(LASER) + beam_dirs()[mark] * length[mark][:, None]
    dirs = beam_dirs()[mark]
    wrong = (true_pose[0], true_pose[1] - 0.2, true_pose[2])
    m = ScanMatcher()
    # by distance alone the other face fits the wall's part of the scan just as well
    s_true, s_wrong = m.scores(field, [true_pose, wrong], points)
    assert s_wrong > 0.95 * s_true
    # with directions only the fin still fits there (the wall's points, most of the scan,
    # no longer do); the score at the truth is unchanged
    s_true_d, s_wrong_d = m.scores(field, [true_pose, wrong], points, dirs=dirs)
    assert s_true_d == pytest.approx(s_true)
    assert s_wrong_d < 0.5 * s_true_d
    r = m.match(field, (wrong[0], wrong[1] + 0.02, wrong[2] + 0.02), points, dirs)
    assert r.accepted
    assert math.hypot(r.pose[0] - true_pose[0], r.pose[1] - true_pose[1]) < 0.02


# -- the node's parameters and laser geometry (rospy imported, no master needed) --------

CONFIG = os.path.join(os.path.dirname(__file__), "..", "..", "config", "mapping.yaml")


def getter(values):
    return lambda name, default: values.get(name.lstrip("~"), default)


def test_config_file_is_read_whole_and_valid():
    with open(CONFIG) as fh:
        cfg = yaml.safe_load(fh)
    asked = set()

    def get(name, default):
        asked.add(name.lstrip("~"))
        return cfg.get(name.lstrip("~"), default)
    p = node.read_params(get)
    assert set(cfg) <= asked, "config keys the node does not read: %s" % (set(cfg) - asked)
    assert p["occ_thresh"] == 0.25 and p["delta"] == 0.05 and p["particles"] == 1
    assert p["base_frame"] == "robot_footprint" and p["transform_publish_period"] == 0.05
    mapper = node.build_mapper(p, 30.0)
    assert mapper.max_range == pytest.approx(29.99) and mapper.max_urange == p["maxUrange"]
    assert mapper.matcher is not None and mapper.grid.width == 480


@pytest.mark.parametrize("values, culprit", [
    ({"particles": 30}, "~particles"), ({"delta": -0.05}, "~delta"),
    ({"occ_thresh": 1.5}, "~occ_thresh"), ({"xmin": 5.0, "xmax": 1.0}, "~xmax"),
    ({"map_frame": "odom"}, "~map_frame"), ({"base_frame": "/base"}, "~base_frame"),
    ({"iterations": 2.5}, "~iterations"), ({"sigma": 0}, "~sigma"),
    ({"scan_matching": "yes"}, "~scan_matching"), ({"max_map_size": 10.0}, "~max_map_size"),
    ({"delta": 0.005, "max_map_size": 100.0}, "~max_map_size"),
    ({"map_update_interval": 0}, "~map_update_interval"), ({"maxUrange": -1}, "~maxUrange")])
def test_bad_parameters_give_one_line_naming_them(values, culprit):
    with pytest.raises(ParamError) as err:
        node.read_params(getter(values))
    message = str(err.value)
    assert culprit in message and "\n" not in message


def test_max_ranges_default_to_the_scan():
    p = node.read_params(getter({"maxRange": 0.0, "maxUrange": 0.0}))
    mapper = node.build_mapper(p, 5.6)
    assert mapper.max_range == pytest.approx(5.59) and mapper.max_urange == pytest.approx(5.59)
    assert node.build_mapper(dict(p, scan_matching=False), 5.6).matcher is None


class _T:
    def __init__(self, xyz, quat):
        from geometry_msgs.msg import Transform
        self.msg = Transform()
        self.msg.translation.x, self.msg.translation.y, self.msg.translation.z = xyz
        (self.msg.rotation.x, self.msg.rotation.y, self.msg.rotation.z,
         self.msg.rotation.w) = quat


def test_laser_geometry_upright_upside_down_and_tilted():
    origin, dirs = node.laser_geometry(_T((0.15, 0.0, 0.2), (0, 0, 0, 1)).msg, -1.57, 0.01, 315)
    assert origin.tolist() == [0.15, 0.0]
    angles = -1.57 + 0.01 * np.arange(315)
    assert dirs == pytest.approx(np.column_stack((np.cos(angles), np.sin(angles))))
    # upside down (roll pi): the beams sweep the other way
    _, flipped = node.laser_geometry(_T((0, 0, 0), (1, 0, 0, 0)).msg, -1.57, 0.01, 315)
    assert flipped == pytest.approx(np.column_stack((np.cos(angles), -np.sin(angles))))
    # yawed by 90 degrees
    _, yawed = node.laser_geometry(
        _T((0, 0, 0), (0, 0, math.sin(math.pi / 4), math.cos(math.pi / 4))).msg, 0.0, 0.1, 3)
    assert yawed[0] == pytest.approx([0.0, 1.0])
    with pytest.raises(ValueError, match="planar"):
        node.laser_geometry(_T((0, 0, 0), (math.sin(0.05), 0, 0, math.cos(0.05))).msg, 0, 0.1, 3)
