"""The simulation engine without ROS: lidar against known geometry, wheel actuation,
contacts, reset. Uses small SDF worlds written by the tests."""
import math

import numpy as np
import pytest

from apf_explorer.sim.config import SimConfig
from apf_explorer.sim.engine import Simulation
from apf_explorer.sim.robot import render_xacro
from apf_explorer.worlds.sdf_reader import load_world

HOKUYO_X = 0.15  # [m] lidar ahead of robot_footprint (URDF)

WALL_WORLD = """<?xml version="1.0"?>
<sdf version="1.6"><world name="wall">
  <model name="ground"><static>true</static><link name="link">
    <collision name="c"><geometry><plane><normal>0 0 1</normal><size>30 30</size></plane></geometry></collision>
  </link></model>
  <model name="wall"><static>true</static><pose>{x} 0 1.4 0 0 0</pose><link name="link">
    <collision name="c"><geometry><box><size>0.2 6 2.8</size></box></geometry></collision>
    <visual name="v"><geometry><box><size>0.2 6 2.8</size></box></geometry></visual>
  </link></model>
</world></sdf>
"""


@pytest.fixture(scope="module")
def urdf(robot_xacro):
    return render_xacro(robot_xacro)


def make_sim(tmp_path, urdf, wall_face_x=2.0 + HOKUYO_X, **cfg):
    path = tmp_path / "wall.world"
    path.write_text(WALL_WORLD.format(x=wall_face_x + 0.1))
    return Simulation(SimConfig(**cfg), load_world(str(path)), urdf,
                      cache_dir=str(tmp_path / "cache"))


def test_lidar_reads_wall_2m_ahead(tmp_path, urdf):
    sim = make_sim(tmp_path, urdf)  # seeded noise sd 0.01 as the original
    try:
        ranges = sim.scan()
        assert ranges.shape == (720,) and ranges.dtype == np.float32
        mid = ranges[359:361]
        assert mid == pytest.approx([2.0, 2.0], abs=0.03)
        # a ray at angle a hits the plane x = 2 at 2 / cos(a); beyond the wall's ends: inf
        angles = sim.lidar.angle_min + sim.lidar.angle_increment * np.arange(720)
        side = np.abs(angles) > math.atan2(3.0, 2.0) + 0.02
        assert np.all(np.isinf(ranges[side]))
        front = np.abs(angles) < 0.9
        assert ranges[front] == pytest.approx(2.0 / np.cos(angles[front]), abs=0.04)
    finally:
        sim.close()


def test_wheels_drive_and_turn(tmp_path, urdf):
    sim = make_sim(tmp_path, urdf, wall_face_x=20.0)
    try:
        x0 = sim.ground_truth()[0]
        sim.set_command(5.0, 5.0)
        for _ in range(4000):
            sim.step()
        sim.set_command(0.0, 0.0)
        for _ in range(1000):
            sim.step()
        x1 = sim.ground_truth()[0]
        assert math.hypot(x1[0] - x0[0], x1[1] - x0[1]) == pytest.approx(2.0, rel=0.05)
        assert sim.time == pytest.approx(5.0)
        assert sim.contacts == 0
    finally:
        sim.close()


def test_driving_into_a_wall_counts_one_contact_and_reset(tmp_path, urdf):
    sim = make_sim(tmp_path, urdf, wall_face_x=0.6)
    try:
        sim.set_command(5.0, 5.0)
        for _ in range(3000):
            sim.step()
        assert sim.contacts == 1
        sim.reset()
        assert sim.time == 0.0 and sim.contacts == 0
        pos = sim.ground_truth()[0]
        assert math.hypot(pos[0], pos[1]) < 0.005
    finally:
        sim.close()


def test_true_wheel_separation_changes_turn_rate(tmp_path, robot_xacro):
    def yaw_rate(urdf_text):
        sim = make_sim(tmp_path, urdf_text, wall_face_x=20.0)
        try:
            sim.set_command(-2.0, 2.0)
            for _ in range(1000):
                sim.step()
            return sim.ground_truth()[3][2]
        finally:
            sim.close()
    nominal = yaw_rate(render_xacro(robot_xacro))
    wide = yaw_rate(render_xacro(robot_xacro, {"wheel_separation": 0.44}))
    assert nominal == pytest.approx(1.0, rel=0.05)
    assert wide == pytest.approx(nominal * 0.4 / 0.44, rel=0.03)


def test_imu_at_rest_and_camera_frame(tmp_path, urdf):
    sim = make_sim(tmp_path, urdf)
    try:
        for _ in range(10):
            sim.step()
        q, gyro, force = sim.imu_reading()
        assert force[2] == pytest.approx(9.81, abs=0.05)
        rgb, depth = sim.render()
        assert rgb.shape == (480, 640, 3) and depth.shape == (480, 640)
        # the wall face is 2.15 m ahead of robot_footprint, the camera 0.2 ahead of it
        assert float(depth[240, 320]) == pytest.approx(1.95, abs=0.02)
    finally:
        sim.close()


ROOMS = __import__("os").path.join(__import__("os").path.dirname(__file__), "..", "..",
                                   "worlds", "rooms.world")


@pytest.mark.parametrize("pose", [(0.0, 0.0, 0.0), (0.0, 0.0, 2.0), (7.8, -2.5, -1.2),
                                  (-7.5, -1.5, 3.0), (6.0, 8.0, 0.7), (1.8, 0.3, 0.1)])
def test_analytic_lidar_matches_pybullet_ray_casts(tmp_path, urdf, pose):
    world = load_world(ROOMS)
    sims = [Simulation(SimConfig(lidar_noise_sd=0.0, lidar_backend=b, spawn_x=pose[0],
                                 spawn_y=pose[1], spawn_yaw=pose[2]),
                       world, urdf, cache_dir=str(tmp_path / "cache"))
            for b in ("analytic", "pybullet")]
    try:
        assert sims[0].raycaster is not None and sims[1].raycaster is None
        analytic, bullet = (s.scan() for s in sims)
        # Walls agree to 1e-3 m; PyBullet's cylinders deviate up to ~5 mm from the exact
        # circle, both far below the lidar's 10 mm noise. A ray grazing a box corner or a
        # cylinder's tangent may go either way: allow 1 % of the rays to differ.
        same = np.isclose(analytic, bullet, atol=6e-3, rtol=0) | (np.isinf(analytic) & np.isinf(bullet))
        assert np.count_nonzero(~same) <= 7, np.flatnonzero(~same)
    finally:
        for s in sims:
            s.close()


def test_analytic_lidar_falls_back_for_tilted_worlds(tmp_path, urdf):
    path = tmp_path / "tilted.world"
    path.write_text(WALL_WORLD.format(x=2.25).replace("<pose>2.25 0 1.4 0 0 0</pose>",
                                                      "<pose>2.25 0 1.4 0 0.3 0</pose>"))
    sim = Simulation(SimConfig(lidar_backend="analytic"), load_world(str(path)), urdf,
                     cache_dir=str(tmp_path / "cache"))
    try:
        assert sim.raycaster is None
        assert np.isfinite(sim.scan()[360])
    finally:
        sim.close()


def test_weight_rests_on_the_wheels_and_the_robot_stops(tmp_path, urdf):
    import pybullet as pb
    sim = make_sim(tmp_path, urdf, wall_face_x=20.0)
    try:
        for _ in range(500):
            sim.step()
        load = {}
        names = {v: k for k, v in sim.robot.link_index.items()}
        for c in pb.getContactPoints(bodyA=sim.robot.body, physicsClientId=sim.client):
            load[names[c[3]]] = load.get(names[c[3]], 0.0) + c[9]
        weight = sim.robot.total_mass * 9.81
        assert load["left_wheel"] + load["right_wheel"] > 0.9 * weight
        sim.set_command(5.0, 5.0)
        encoder = 0.0
        for _ in range(2000):
            sim.step()
            encoder += 0.1 * (sim.wheel_vel[0] + sim.wheel_vel[1]) / 2 * sim.cfg.physics_dt
        sim.set_command(0.0, 0.0)
        for _ in range(1000):
            sim.step()
            encoder += 0.1 * (sim.wheel_vel[0] + sim.wheel_vel[1]) / 2 * sim.cfg.physics_dt
        # stopped within 1 s (10 PID time constants; rigid casters left it coasting)
        assert max(abs(v) for v in sim.wheel_vel) < 0.01
        assert sim.ground_truth()[0][0] == pytest.approx(encoder, abs=0.005)  # no slip
    finally:
        sim.close()


def _drive(sim, steps, command):
    sim.set_command(*command)
    for _ in range(steps):
        sim.step()


def test_lumped_fixed_links_keep_their_frames_and_the_robot_its_motion(tmp_path, urdf):
    """merge_fixed_links (Gazebo's lumping of fixed joints): the chassis, lidar, camera,
    optical frame and IMU are lumped into the body, the casters and wheels stay links;
    every link's pose, the IMU's velocity and the ground truth agree with the nine-link
    robot's at rest, after a drive and after a teleport; the mass is the same."""
    import numpy as np
    states = {}
    for merge in (False, True):
        (tmp_path / str(merge)).mkdir()
        sim = make_sim(tmp_path / str(merge), urdf, wall_face_x=20.0, merge_fixed_links=merge)
        try:
            robot = sim.robot
            if merge:
                assert sorted(robot.lumped) == ["camera", "camera_link_optical", "chassis",
                                                "hokuyo", "imu"]
                assert sorted(robot.link_index) == ["back_caster", "front_caster",
                                                    "left_wheel", "right_wheel",
                                                    "robot_footprint"]
            else:
                assert not robot.lumped
            out = {"mass": robot.total_mass}
            for _ in range(300):
                sim.step()
            for name in ("robot_footprint", "chassis", "hokuyo", "camera", "imu",
                         "camera_link_optical", "front_caster", "left_wheel"):
                out["rest_" + name] = np.r_[robot.link_state(name)[0], robot.link_state(name)[1]]
            _drive(sim, 1500, (4.0, 6.0))      # an arc: turning and driving
            pos, quat, lin, ang = robot.link_state("imu", velocity=True)
            out["imu"] = np.r_[pos, quat, lin, ang]
            gt = sim.ground_truth()
            out["truth"] = np.r_[gt[0], gt[1], gt[2], gt[3]]
            sim.place(3.0, -1.0, 2.0)
            out["placed"] = np.r_[sim.ground_truth()[0], sim.ground_truth()[1]]
            states[merge] = out
        finally:
            sim.close()
    nine, lumped = states[False], states[True]
    assert lumped["mass"] == pytest.approx(nine["mass"], rel=1e-9)
    for key in nine:
        if key.startswith("rest_") or key == "placed":
            assert lumped[key] == pytest.approx(nine[key], abs=5e-4), key
    # after 1.5 s of driving the two models have moved the same within a centimetre
    assert lumped["truth"][:3] == pytest.approx(nine["truth"][:3], abs=0.01)
    assert lumped["imu"][7:] == pytest.approx(nine["imu"][7:], abs=0.02)   # velocities
    # the IMU's velocity is its point's, not the body's centre of mass: v + w x r
    assert lumped["imu"][7:10] == pytest.approx(
        lumped["truth"][7:10] + np.cross(lumped["truth"][10:], lumped["imu"][:3]
                                         - lumped["truth"][:3]), abs=1e-6)
