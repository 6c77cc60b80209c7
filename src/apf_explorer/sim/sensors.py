"""Sensor models of the simulator, free of ROS and of PyBullet (they work on poses and
ray-cast results the engine passes in), so they are tested without either.

- LidarModel: Hokuyo-like planar scanner (original: 720 rays over -1.57..1.57 rad, range
  0.10..30 m, Gaussian noise sd 0.01, out-of-range reads inf).
- CameraModel: pinhole intrinsics from a horizontal field of view, the OpenGL matrices
  PyBullet renders with, and depth-buffer linearisation.
- ImuModel: orientation, body angular velocity and specific force (gravity included).
"""
import math

import numpy as np

from apf_explorer.geometry import quat_to_matrix, quaternion_multiply


class LidarModel:
    """Planar scanner: ray end points from the sensor pose, ranges from hit fractions."""

    def __init__(self, samples=720, angle_min=-1.57, angle_max=1.57, range_min=0.10,
                 range_max=30.0, noise_sd=0.01, seed=0):
        if samples < 2 or angle_max <= angle_min or not 0 <= range_min < range_max:
            raise ValueError("lidar: need samples >= 2, angle_max > angle_min, 0 <= range_min < range_max")
        self.samples = int(samples)
        self.angle_min, self.angle_max = float(angle_min), float(angle_max)
        self.angle_increment = (self.angle_max - self.angle_min) / (self.samples - 1)
        self.range_min, self.range_max = float(range_min), float(range_max)
        self.noise_sd = float(noise_sd)
        self.rng = np.random.default_rng(seed)
        angles = self.angle_min + self.angle_increment * np.arange(self.samples)
        # unit directions in the sensor frame (x forward, y left), one row per ray
        self._dirs = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)

    def rays(self, position, quaternion):
        """(from, to) arrays (samples x 3) in the world frame for a sensor at this pose."""
        dirs = self._dirs @ quat_to_matrix(quaternion).T
        origin = np.asarray(position, dtype=float)
        return origin + dirs * self.range_min, origin + dirs * self.range_max

    def planar_directions(self, quaternion):
        """Unit ray directions (samples x 2) in the world's horizontal plane, for the
        sensor's heading (its yaw; the scan plane is taken as horizontal)."""
        rot = quat_to_matrix(quaternion)
        yaw = np.arctan2(rot[1, 0], rot[0, 0])
        c, s = np.cos(yaw), np.sin(yaw)
        dx, dy = self._dirs[:, 0], self._dirs[:, 1]
        return np.stack([c * dx - s * dy, s * dx + c * dy], axis=1)

    def ranges_from_distances(self, distances):
        """Noisy ranges [m] (float32) from exact distances, inf kept where there is no hit."""
        distances = np.asarray(distances, dtype=float)
        hit = np.isfinite(distances)
        fractions = np.where(hit, (distances - self.range_min) / (self.range_max - self.range_min), 0.0)
        return self.ranges(fractions, hit)

    def ranges(self, fractions, hit):
        """Ranges [m] from hit fractions along (range_min..range_max); inf where no hit.

        fractions: array of hit fractions in [0, 1]; hit: boolean array.
        """
        r = self.range_min + np.asarray(fractions, dtype=float) * (self.range_max - self.range_min)
        if self.noise_sd > 0:
            r = r + self.rng.normal(0.0, self.noise_sd, r.shape)
        r = np.clip(r, self.range_min, self.range_max)
        return np.where(hit, r, np.inf).astype(np.float32)


class CameraModel:
    """Pinhole camera with square pixels and the principal point at the image centre."""

    def __init__(self, width=640, height=480, hfov=1.047, near=0.1, far=20.0):
        if width < 1 or height < 1 or not 0 < hfov < math.pi or not 0 < near < far:
            raise ValueError("camera: need width, height >= 1, 0 < hfov < pi, 0 < near < far")
        self.width, self.height = int(width), int(height)
        self.hfov, self.near, self.far = float(hfov), float(near), float(far)
        self.fx = (self.width / 2.0) / math.tan(self.hfov / 2.0)
        self.fy = self.fx
        # pixel centres at integer coordinates (OpenCV/ROS convention)
        self.cx = (self.width - 1) / 2.0
        self.cy = (self.height - 1) / 2.0
        self.vfov = 2.0 * math.atan((self.height / 2.0) / self.fy)

    @property
    def K(self):
        return [self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0]

    @property
    def P(self):
        return [self.fx, 0.0, self.cx, 0.0, 0.0, self.fy, self.cy, 0.0, 0.0, 0.0, 1.0, 0.0]

    def view_target_up(self, position, quaternion):
        """Eye, target and up vector for a camera link with x forward and z up."""
        rot = quat_to_matrix(quaternion)
        eye = np.asarray(position, dtype=float)
        return eye, eye + rot[:, 0], rot[:, 2]

    def linear_depth(self, zbuffer):
        """Metric depth [m] along the optical axis from an OpenGL depth buffer in [0, 1];
        NaN where nothing was drawn (at the far plane), as a depth camera reports no return."""
        zb = np.asarray(zbuffer, dtype=np.float32)
        depth = self.far * self.near / (self.far - (self.far - self.near) * zb)
        depth[zb >= 1.0] = np.nan
        return depth


class ImuModel:
    """IMU readings from the body's pose and velocities.

    Orientation is reported in the world (ENU) frame, angular velocity in the body frame,
    linear acceleration as specific force in the body frame (a - g), so a robot at rest
    reads +9.81 m/s^2 along its z axis, as a real IMU does.
    """

    def __init__(self, gravity=(0.0, 0.0, -9.81), gyro_noise_sd=0.0, accel_noise_sd=0.0,
                 yaw_noise_sd=0.0, yaw_drift_rate=0.0, seed=1):
        self.gravity = np.asarray(gravity, dtype=float)
        self.gyro_noise_sd = float(gyro_noise_sd)
        self.accel_noise_sd = float(accel_noise_sd)
        self.yaw_noise_sd = float(yaw_noise_sd)
        self.yaw_drift_rate = float(yaw_drift_rate)
        self.rng = np.random.default_rng(seed)
        self._last_velocity = None
        self._last_time = None

    def reset(self):
        self._last_velocity = None
        self._last_time = None

    def reading(self, t, quaternion, linear_velocity, angular_velocity):
        """(orientation xyzw, angular velocity body, specific force body) at time t [s]."""
        rot = quat_to_matrix(quaternion)
        v = np.asarray(linear_velocity, dtype=float)
        if self._last_time is None or t <= self._last_time:
            accel = np.zeros(3)
        else:
            accel = (v - self._last_velocity) / (t - self._last_time)
        self._last_velocity, self._last_time = v, t
        gyro = rot.T @ np.asarray(angular_velocity, dtype=float)
        force = rot.T @ (accel - self.gravity)
        if self.gyro_noise_sd > 0:
            gyro = gyro + self.rng.normal(0.0, self.gyro_noise_sd, 3)
        if self.accel_noise_sd > 0:
            force = force + self.rng.normal(0.0, self.accel_noise_sd, 3)
        q = np.asarray(quaternion, dtype=float)
        yaw_error = self.yaw_drift_rate * t
        if self.yaw_noise_sd > 0:
            yaw_error += self.rng.normal(0.0, self.yaw_noise_sd)
        if yaw_error:
            q = quaternion_multiply((0.0, 0.0, math.sin(yaw_error / 2), math.cos(yaw_error / 2)), q)
        return q, gyro, force
