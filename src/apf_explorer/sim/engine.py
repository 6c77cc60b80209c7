"""The simulation without ROS: world, robot, wheel PIDs, sensors, contacts, time.

`Simulation` owns one PyBullet client. The ROS node (sim/node.py) drives it step by step
and publishes what it reads; benchmarks and tests may drive it directly.
Time is an integer count of physics steps, so rates derived from it do not drift.
"""

import numpy as np
import pybullet as pb

from apf_explorer.robotgeometry import NOMINAL
from apf_explorer.sim.config import SimConfig  # noqa: F401 (re-exported)
from apf_explorer.sim.pid import WheelPID
from apf_explorer.sim.robot import PyBulletRobot
from apf_explorer.sim.sensors import CameraModel, ImuModel, LidarModel
from apf_explorer.sim import raycam, raycast2d, world as world_builder
from apf_explorer.sim.renderer import PyBulletCamera

GRAVITY = 9.81  # [m/s^2]


class Simulation:
    """World + robot in PyBullet, stepped at ``physics_dt``."""

    def __init__(self, config, world, urdf_text, gui=False, cache_dir=None):
        self.cfg = config
        self.client = pb.connect(pb.GUI if gui else pb.DIRECT)
        pb.setGravity(0, 0, -GRAVITY, physicsClientId=self.client)
        pb.setTimeStep(config.physics_dt, physicsClientId=self.client)
        self.world = world
        self.built = world_builder.build_world(self.client, world, cache_dir)
        self.ground = self.built.ground_id
        self.spawn = (config.spawn_x, config.spawn_y, config.spawn_yaw)
        self.robot = PyBulletRobot(self.client, urdf_text, self._spawn_position(),
                                   config.spawn_yaw, config.wheel_friction,
                                   caster_stiffness=config.caster_stiffness,
                                   caster_damping=config.caster_damping,
                                   merge_fixed_links=config.merge_fixed_links)
        # the nominal radius (robotgeometry, the URDF's), also with a true_* geometry
        radius = NOMINAL.radius
        inertia = config.effective_inertia or (
            max(self.robot.wheel_inertia) + self.robot.total_mass * radius ** 2 / 2.0)
        self.pid = WheelPID(config.pid_p, config.pid_i, config.pid_d, inertia,
                            config.torque_limit, config.i_clamp)
        self.lidar = LidarModel(config.lidar_samples, config.lidar_angle_min,
                                config.lidar_angle_max, config.lidar_range_min,
                                config.lidar_range_max, config.lidar_noise_sd, seed=config.seed)
        self.imu = ImuModel((0, 0, -GRAVITY), config.imu_gyro_noise_sd,
                            config.imu_accel_noise_sd, config.imu_yaw_noise_sd,
                            config.imu_yaw_drift_rate, seed=config.seed + 1)
        self.camera = CameraModel(config.camera_width, config.camera_height,
                                  config.camera_hfov, config.camera_near, config.camera_far)
        # camera renderer: raycam where it can draw the world, else PyBullet's TinyRenderer
        self.camera_renderer, self.camera_fallback = "pybullet", None
        if config.camera_renderer == "raycast":
            self.camera_fallback = raycam.unsupported(world)
            if self.camera_fallback is None:
                self.camera_renderer = "raycast"
        self.texture_filter = config.texture_filter
        self._drawer = None              # made on the first render(): a node rendering in
                                         # a second process (camera_process) never needs it
        self.raycaster = None
        if config.lidar_backend == "analytic" and raycast2d.supports(world):
            self.raycaster = raycast2d.PlanarRaycaster(world)
        self.steps = 0
        self._dt, self._client = config.physics_dt, self.client   # read every step
        self._contact_period = config.contact_check_period
        self.faults = None               # sim.faults.SimFaults while a fault schedule is set
        self.command = np.zeros(2)
        self.torques = (0.0, 0.0)        # [N m] of the last step (left, right)
        self.wheel_pos, self.wheel_vel = [0.0, 0.0], [0.0, 0.0]
        self.contacts = 0
        self._touching = set()
        self._settle()

    def _spawn_position(self):
        return (self.spawn[0], self.spawn[1], 0.001)

    def _settle(self):
        """Let the robot come to rest on its wheels before time starts."""
        for _ in range(200):
            pb.stepSimulation(physicsClientId=self.client)
        self.wheel_pos, self.wheel_vel = self.robot.wheel_states()

    @property
    def time(self):
        """Simulated time [s]."""
        return self.steps * self.cfg.physics_dt

    def set_command(self, left, right):
        """Wheel velocity references [rad/s]; non-finite values are the caller's to drop."""
        self.command[0], self.command[1] = left, right

    def step(self):
        """One physics step: PID torques from the last wheel state, then integrate."""
        if self.faults is not None:
            self.faults.before_step(self)
        cmd, vel = self.command, self.wheel_vel
        # plain floats: numpy on arrays of two costs more than the arithmetic (1 kHz)
        self.torques = self.pid.torque_pair(float(cmd[0]), float(cmd[1]), vel[0], vel[1],
                                            self._dt)
        self.robot.apply_torques(self.torques)
        pb.stepSimulation(physicsClientId=self._client)
        self.steps += 1
        self.wheel_pos, self.wheel_vel = self.robot.wheel_states()
        if self.steps % self._contact_period == 0:
            self._update_contacts()

    def _update_contacts(self):
        touching = {c[2] for c in pb.getContactPoints(bodyA=self.robot.body,
                                                      physicsClientId=self.client)
                    if c[2] != self.ground}
        self.contacts += len(touching - self._touching)
        self._touching = touching

    def ground_truth(self):
        """(position, quaternion, linear velocity world, angular velocity world) of robot_footprint."""
        return self.robot.base_state()

    def scan(self):
        """Lidar ranges [m] (float32, inf where nothing is hit) from the hokuyo frame."""
        pos, quat = self.robot.link_state("hokuyo")
        if self.raycaster is not None:
            return self.lidar.ranges_from_distances(
                self.raycaster.cast(pos, self.lidar.planar_directions(quat),
                                    self.lidar.range_min, self.lidar.range_max))
        start, end = self.lidar.rays(pos, quat)
        hits = pb.rayTestBatch(start.tolist(), end.tolist(), physicsClientId=self.client)
        fractions = np.fromiter((h[2] for h in hits), dtype=float, count=len(hits))
        hit = np.fromiter((h[0] >= 0 for h in hits), dtype=bool, count=len(hits))
        return self.lidar.ranges(fractions, hit)

    def imu_reading(self):
        """(orientation xyzw, angular velocity body, specific force body) of the imu link."""
        pos, quat, lin, ang = self.robot.link_state("imu", velocity=True)
        q, gyro, force = self.imu.reading(self.time, quat, lin, ang)
        if self.faults is not None:
            q, gyro = self.faults.imu(self.time, q, gyro)
        return q, gyro, force

    def camera_pose(self):
        """(eye, target, up) of the camera link for the view matrix."""
        pos, quat = self.robot.link_state("camera")
        return self.camera.view_target_up(pos, quat)

    def render(self):
        """(rgb HxWx3 uint8, depth HxW float32 [m], NaN where nothing is drawn) from the
        camera link, in this process, with ``camera_renderer`` (raycast or pybullet)."""
        if self._drawer is None:
            self._drawer = (raycam.RayCamera(self.world, self.camera,
                                             texture_filter=self.texture_filter)
                            if self.camera_renderer == "raycast"
                            else PyBulletCamera(self.client, self.camera))
        return self._drawer.render_view(*self.camera_pose())

    def reset(self):
        """Back to the spawn pose at time 0 (as Gazebo's reset_simulation)."""
        self.reset_world()
        self.imu.reset()
        self.contacts = 0
        self.steps = 0

    def reset_world(self):
        """The robot back to the spawn pose at rest, wheel commands 0; time, the IMU's
        drift and the running contact count go on (as Gazebo's reset_world). The world's
        other models are static: nothing else to put back."""
        self.robot.reset(self._spawn_position(), self.spawn[2])
        self.pid.reset()
        self.command[:] = 0.0
        self._touching = set()
        self._settle()

    def place(self, x, y, yaw):
        """Teleport the robot to (x [m], y [m], yaw [rad]) on the ground, at rest (as
        Gazebo's set_model_state with a zero twist); time, the wheel commands and the
        wheels' angles go on. Settled on its wheels before the next step."""
        self.robot.reset((x, y, 0.001), yaw, keep_wheel_angles=True)
        self.pid.reset()
        self._touching = set()
        self._settle()

    def close(self):
        if pb.isConnected(self.client):
            pb.disconnect(self.client)
