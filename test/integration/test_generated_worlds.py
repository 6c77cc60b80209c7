"""Integration: the simulator starts on a generated world and on a trap world
(apf_explorer.worlds.generator) and its /scan shows that world, not the original.

Each scan taken at rest is compared ray by ray with the world's geometry cast from the
lidar's ground-truth pose (the 2-D ray caster on the generated file): nearly every ray
agrees within 5 cm (lidar noise sd 0.01 m), and clearly more rays agree with the
generated world than with worlds/rooms.world, where the moved cylinder (or the trap)
is not.
"""
import math

from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rospy
from sensor_msgs.msg import LaserScan

from apf_explorer.geometry import quaternion_yaw
from apf_explorer.sim import raycast2d
from apf_explorer.testing.probe import TopicLog, wait_until
from apf_explorer.worlds import generator
from apf_explorer.worlds.config import load_config
from apf_explorer.worlds.sdf_reader import load_world

LIDAR_OFFSET = (0.15, 0.0, 0.2)   # [m] hokuyo in robot_footprint (urdf/robot.urdf.xacro)
AGREE = 0.05                      # [m] a ray agrees with the geometry within this
MIN_AGREEING = 0.97               # fraction of rays that must agree with the world loaded
WORLD_SEED = 0                    # cylinder_1, ahead of the spawn, moves 0.40 m
TRAP_SEED = 0


def expected_ranges(world, scan, gt):
    p, q = gt.pose.pose.position, gt.pose.pose.orientation
    yaw = quaternion_yaw((q.x, q.y, q.z, q.w))
    c, s = math.cos(yaw), math.sin(yaw)
    origin = (p.x + c * LIDAR_OFFSET[0] - s * LIDAR_OFFSET[1],
              p.y + s * LIDAR_OFFSET[0] + c * LIDAR_OFFSET[1], p.z + LIDAR_OFFSET[2])
    angles = yaw + scan.angle_min + scan.angle_increment * np.arange(len(scan.ranges))
    dirs = np.column_stack((np.cos(angles), np.sin(angles)))
    return raycast2d.PlanarRaycaster(world).cast(origin, dirs, scan.range_min, scan.range_max)


def agreement(measured, expected):
    both_inf = np.isinf(measured) & np.isinf(expected)
    close = np.abs(np.where(np.isfinite(measured) & np.isfinite(expected),
                            measured - expected, np.inf)) <= AGREE
    return float(np.mean(both_inf | close))


def scan_at_rest(env, start_sim, name, world_path, **spawn):
    launch, _ = start_sim(name, world=world_path, **spawn)
    try:
        scans, gt = TopicLog("/scan", LaserScan), TopicLog("/ground_truth/odom", Odometry)
        wait_until(lambda: scans.count > 5 and gt.count > 5 and rospy.get_time() > 1.0, 120,
                   "/scan and /ground_truth/odom on %s" % name)
        scan, pose = scans.last, gt.last
        scans.unregister()
        gt.unregister()
    finally:
        env.terminate(launch)
    assert scan.header.frame_id == "hokuyo"
    return np.array(scan.ranges, dtype=float), scan, pose


@pytest.fixture(scope="module")
def worlds(tmp_path_factory):
    out = tmp_path_factory.mktemp("generated")
    cfg = load_config()
    base = load_world(cfg.path(cfg.base_world))
    random_path, trap_path = str(out / "random.world"), str(out / "trap.world")
    random_world = generator.save(generator.generate_world(WORLD_SEED, cfg), random_path)
    trap_gen = generator.trap_world(TRAP_SEED, cfg)
    trap_world = generator.save(trap_gen, trap_path)
    return base, (random_path, random_world), (trap_path, trap_world, trap_gen.metadata)


def test_sim_on_a_generated_world_publishes_its_scan(ros_env, start_sim, worlds):
    base, (path, world), _ = worlds
    ranges, scan, gt = scan_at_rest(ros_env, start_sim, "sim_generated", path)
    assert len(ranges) == 720 and np.isfinite(ranges).sum() > 100
    ours = agreement(ranges, expected_ranges(world, scan, gt))
    original = agreement(ranges, expected_ranges(base, scan, gt))
    assert ours >= MIN_AGREEING, (ours, original)
    assert ours - original > 0.02, (ours, original)      # the moved cylinder is seen


def test_sim_on_a_trap_world_sees_the_trap(ros_env, start_sim, worlds):
    base, _, (path, world, meta) = worlds
    trap = meta["trap"]
    start, back = np.array(trap["leg_start"]), np.array(trap["back"])
    yaw = math.atan2(*(back - start)[::-1])                # face the U's mouth
    ranges, scan, gt = scan_at_rest(ros_env, start_sim, "sim_trap", path, x=str(start[0]),
                                    y=str(start[1]), yaw=str(yaw))
    ours = agreement(ranges, expected_ranges(world, scan, gt))
    original = agreement(ranges, expected_ranges(base, scan, gt))
    assert ours >= MIN_AGREEING, (ours, original)
    assert ours - original > 0.02, (ours, original)
    # straight ahead: the inside of the U's back, not the far wall of room 2
    ahead = ranges[len(ranges) // 2 - 2: len(ranges) // 2 + 3]
    distance = float(np.linalg.norm(back - start)) - LIDAR_OFFSET[0]
    assert np.median(ahead) == pytest.approx(distance, abs=0.1)
