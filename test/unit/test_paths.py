"""PathAccumulator keeps a pose per min_step metres or min_turn radians."""
import math

from apf_explorer.viz.paths import PathAccumulator


def yaw_q(yaw):
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def test_decimation_by_distance_and_turn():
    acc = PathAccumulator(min_step=0.0999, min_turn=0.5)
    for i in range(101):                      # 1 m in 1 cm steps
        acc.add(i * 0.01, (i * 0.01, 0.0, 0.0), yaw_q(0.0))
    assert len(acc.poses) == 11
    for k in range(1, 7):                     # turning on the spot, 0.3 rad steps
        acc.add(2 + k, (1.0, 0.0, 0.0), yaw_q(0.3 * k))
    assert len(acc.poses) == 11 + 3


def test_cap_halves_density():
    acc = PathAccumulator(min_step=0.01, max_poses=100)
    for i in range(150):
        acc.add(i, (i * 0.1, 0.0, 0.0), yaw_q(0.0))
    assert len(acc.poses) <= 100
    assert acc.poses[0][1] == 0.0
