"""Wheel-encoder (+ IMU yaw) odometry integration, technical report chapter 4.

The rospy-free core of the ``odometry`` node:

* wheel speeds [rad/s] -> unicycle (v, w) with eqs. (1) and (2)
  (:func:`apf_explorer.kinematics.wheels_to_unicycle`), optionally corrected by the
  UMBmark factors of :mod:`apf_explorer.odometry.umbmark` (per-wheel radius factors
  c_L, c_R and the wheelbase factor E_b);
* second-order Runge-Kutta integration, eqs. (8)-(10)::

      x_{k+1}   = x_k + v_k Ts cos(theta_k + w_k Ts / 2)          (8)
      y_{k+1}   = y_k + v_k Ts sin(theta_k + w_k Ts / 2)          (9)
      theta_{k+1} = theta_k + w_k Ts                              (10)

  from the initial pose (11)-(13). With the IMU as yaw source (the report's final
  design) theta_{k+1} is the IMU yaw and the midpoint heading of (8)-(9) is the mean
  of the previous and the current IMU yaw (taken on the circle, so it is right across
  the -pi/pi seam);
* world-frame velocities, eqs. (14)-(16), for whoever wants them
  (:meth:`OdometryIntegrator.world_velocity`); the node publishes the twist in the
  child frame instead (REP 105);
* a simple diagonal pose covariance that grows with what has been driven (see
  :class:`OdometryIntegrator`).

Angles are in radians, wrapped to [-pi, pi); lengths in metres; times in seconds.
"""
import math

from apf_explorer.geometry import mean_angle, wrap_angle  # noqa: F401 (mean_angle re-exported)
from apf_explorer.kinematics import wheels_to_unicycle
from apf_explorer.robotgeometry import NOMINAL

YAW_SOURCES = ('imu', 'encoders')

# Variance given to the pose and twist components a planar odometry does not estimate
# (z, roll, pitch; vz, wx, wy): large, as diff_drive_controller does, meaning "unknown".
UNOBSERVED_VARIANCE = 1e6


def rk2_position(x, y, v, dt, mid):
    """The position update of report eqs. (8), (9): (x, y) after ``dt`` [s] at v [m/s]
    along the midpoint heading ``mid`` [rad] (theta_k + w_k Ts / 2 with encoder yaw, the
    mean of two IMU yaws on the circle with the IMU)."""
    d = v * dt
    return x + d * math.cos(mid), y + d * math.sin(mid)


def rk2_step(x, y, yaw, v, w, dt):
    """One second-order Runge-Kutta step, report eqs. (8)-(10).

    Returns (x, y, yaw) after ``dt`` seconds at constant v [m/s], w [rad/s]; yaw is
    wrapped to [-pi, pi). The heading is exact for constant w; the position differs
    from the exact arc by a factor sinc(w dt / 2) ~ 1 - (w dt)^2 / 24 along the chord.
    """
    x, y = rk2_position(x, y, v, dt, yaw + 0.5 * w * dt)     # (8), (9)
    return x, y, wrap_angle(yaw + w * dt)                   # (10)


class OdometryIntegrator(object):
    """Dead-reckoning state: pose, velocities, distance, covariance.

    Construction arguments (the node's private parameters of the same names):

    - wheel_radius [m], wheel_separation [m]: nominal geometry (default: the URDF's,
      :data:`apf_explorer.robotgeometry.NOMINAL`).
    - left_radius_factor, right_radius_factor (1.0): c_L, c_R; the effective wheel
      radii are c_L * wheel_radius and c_R * wheel_radius.
    - wheelbase_factor (1.0): E_b; the effective wheelbase is E_b * wheel_separation.
    - initial_x [m], initial_y [m], initial_yaw [rad] (0, 0, 0): pose after reset().
    - yaw_source: 'imu' (yaw from the IMU, relative to the IMU reading taken as
      reference, plus initial_yaw) or 'encoders' (yaw integrated from w, eq. 10).
    - Covariance model (diagonal, x y z roll pitch yaw, no cross terms)::

          var_x = var_y = cov_initial_xy  + cov_k_distance * distance
          var_yaw       = cov_initial_yaw + cov_k_angle * angle       (encoders)
          var_yaw       = cov_initial_yaw + cov_imu_yaw_rate * t      (imu)

      distance [m] = sum |v| Ts is the path length, angle [rad] = sum |w| Ts the total
      angle turned, t [s] the time integrated since reset. Linear growth is the random
      walk of independent per-metre (per-radian) errors; the IMU yaw does not
      accumulate wheelbase error, only a small drift. Defaults: cov_initial_xy 1e-6 m^2,
      cov_initial_yaw 1e-6 rad^2, cov_k_distance 1e-3 m^2/m, cov_k_angle 2e-3 rad^2/rad,
      cov_imu_yaw_rate 1e-6 rad^2/s. z, roll and pitch carry UNOBSERVED_VARIANCE.
    - Twist covariance (constant, child frame): twist_var_v [(m/s)^2] (1e-4) for vx and
      vy (vy is held near zero by the non-holonomic constraint), twist_var_w
      [(rad/s)^2] (1e-3) for wz, UNOBSERVED_VARIANCE for vz, wx, wy.

    Call :meth:`step` once per sample; read ``x, y, yaw, v, w, distance, angle,
    var_xy, var_yaw`` or :meth:`pose_covariance` / :meth:`twist_covariance`.
    """

    def __init__(self, wheel_radius=NOMINAL.radius, wheel_separation=NOMINAL.separation,
                 left_radius_factor=1.0, right_radius_factor=1.0, wheelbase_factor=1.0,
                 initial_x=0.0, initial_y=0.0, initial_yaw=0.0, yaw_source='imu',
                 cov_initial_xy=1e-6, cov_initial_yaw=1e-6, cov_k_distance=1e-3,
                 cov_k_angle=2e-3, cov_imu_yaw_rate=1e-6, twist_var_v=1e-4,
                 twist_var_w=1e-3):
        if yaw_source not in YAW_SOURCES:
            raise ValueError("yaw_source must be one of %s, not %r" % (YAW_SOURCES, yaw_source))
        for name, value in (('wheel_radius', wheel_radius),
                            ('wheel_separation', wheel_separation),
                            ('left_radius_factor', left_radius_factor),
                            ('right_radius_factor', right_radius_factor),
                            ('wheelbase_factor', wheelbase_factor)):
            if not value > 0.0:
                raise ValueError("%s must be > 0, not %r" % (name, value))
        self.wheel_radius = float(wheel_radius)
        self.wheel_separation = float(wheel_separation)
        self.left_radius_factor = float(left_radius_factor)
        self.right_radius_factor = float(right_radius_factor)
        self.wheelbase_factor = float(wheelbase_factor)
        self.effective_separation = self.wheelbase_factor * self.wheel_separation
        self.initial_x = float(initial_x)
        self.initial_y = float(initial_y)
        self.initial_yaw = wrap_angle(float(initial_yaw))
        self.yaw_source = yaw_source
        self.use_imu = yaw_source == 'imu'
        self.cov_initial_xy = float(cov_initial_xy)
        self.cov_initial_yaw = float(cov_initial_yaw)
        self.cov_k_distance = float(cov_k_distance)
        self.cov_k_angle = float(cov_k_angle)
        self.cov_imu_yaw_rate = float(cov_imu_yaw_rate)
        self.twist_var_v = float(twist_var_v)
        self.twist_var_w = float(twist_var_w)
        self.reset()

    # -- state ---------------------------------------------------------------------
    def reset(self):
        """Back to the initial pose, eqs. (11)-(13) (initial_x, initial_y, initial_yaw: 0 in
        the report); forget the IMU reference and the travelled path."""
        self.x = self.initial_x
        self.y = self.initial_y
        self.yaw = self.initial_yaw
        self.v = 0.0
        self.w = 0.0
        self.distance = 0.0   # [m] path length, sum |v| Ts
        self.angle = 0.0      # [rad] total angle turned, sum |w| Ts
        self.elapsed = 0.0    # [s] time integrated since reset
        self.steps = 0
        self.imu_reference = None
        self.reference_yaw = self.initial_yaw   # [rad] the odom yaw imu_reference means
        self.var_xy = self.cov_initial_xy
        self.var_yaw = self.cov_initial_yaw

    def set_pose(self, x, y, yaw, raw_imu_yaw=None):
        """Put the estimate at (x [m], y [m], yaw [rad]) as told (a reset_pose after the
        robot was moved), the covariance back to its initial values; the path driven
        (distance, angle, elapsed) goes on. With the IMU as yaw source ``raw_imu_yaw``,
        the IMU's latest yaw [rad], is taken as the reading that now means ``yaw``; None:
        the next reading is (the reference is re-taken)."""
        self.x, self.y, self.yaw = float(x), float(y), wrap_angle(float(yaw))
        self.v = self.w = 0.0
        self.reference_yaw = self.yaw
        self.imu_reference = None if raw_imu_yaw is None else float(raw_imu_yaw)
        self.var_xy = self.cov_initial_xy
        self.var_yaw = self.cov_initial_yaw

    def set_imu_reference(self, raw_yaw):
        """Take ``raw_yaw`` (IMU yaw [rad]) as the reading that means ``reference_yaw``
        (``initial_yaw`` since the last reset)."""
        self.imu_reference = float(raw_yaw)

    def imu_to_odom_yaw(self, raw_yaw):
        """IMU yaw [rad] -> odom-frame yaw: relative to the reference, plus reference_yaw.

        Takes ``raw_yaw`` as the reference if there is none yet.
        """
        if self.imu_reference is None:
            self.set_imu_reference(raw_yaw)
        return wrap_angle(self.reference_yaw + (raw_yaw - self.imu_reference))

    # -- maths ---------------------------------------------------------------------
    def unicycle(self, w_left, w_right):
        """Wheel speeds [rad/s] -> (v [m/s], w [rad/s]), eqs. (1)-(2) with calibration."""
        return wheels_to_unicycle(self.left_radius_factor * w_left,
                                  self.right_radius_factor * w_right,
                                  self.wheel_radius, self.effective_separation)

    def step(self, w_left, w_right, dt, imu_yaw=None):
        """Advance by ``dt`` [s] with wheel speeds w_left, w_right [rad/s].

        ``imu_yaw``: the raw IMU yaw [rad] at the end of the step; required when
        yaw_source is 'imu', ignored otherwise. A non-positive dt changes nothing but v
        and w. Returns (x, y, yaw).
        """
        v, w = self.unicycle(w_left, w_right)
        self.v = v
        self.w = w
        if not dt > 0.0:
            return self.x, self.y, self.yaw
        if self.use_imu:
            if imu_yaw is None:
                raise ValueError("yaw_source is 'imu': step() needs imu_yaw")
            yaw_new = self.imu_to_odom_yaw(imu_yaw)
            self.x, self.y = rk2_position(self.x, self.y, v, dt,
                                          mean_angle(self.yaw, yaw_new))   # (8), (9)
            self.yaw = yaw_new
            self.var_yaw += self.cov_imu_yaw_rate * dt
        else:
            self.x, self.y, self.yaw = rk2_step(self.x, self.y, self.yaw, v, w, dt)
            self.var_yaw += self.cov_k_angle * abs(w) * dt
        travelled = abs(v) * dt
        self.distance += travelled
        self.angle += abs(w) * dt
        self.elapsed += dt
        self.steps += 1
        self.var_xy += self.cov_k_distance * travelled
        return self.x, self.y, self.yaw

    def hold(self):
        """No usable input this sample: keep the pose, report zero velocity."""
        self.v = 0.0
        self.w = 0.0

    def world_velocity(self):
        """(x_dot, y_dot, theta_dot) in the odom frame, report eqs. (14)-(16)."""
        return self.v * math.cos(self.yaw), self.v * math.sin(self.yaw), self.w

    # -- covariances -----------------------------------------------------------------
    def pose_covariance(self):
        """6x6 row-major pose covariance (x y z roll pitch yaw) as a list of 36 floats."""
        cov = [0.0] * 36
        cov[0] = cov[7] = self.var_xy
        cov[14] = cov[21] = cov[28] = UNOBSERVED_VARIANCE
        cov[35] = self.var_yaw
        return cov

    def twist_covariance(self):
        """6x6 row-major twist covariance (vx vy vz wx wy wz), constant."""
        cov = [0.0] * 36
        cov[0] = cov[7] = self.twist_var_v
        cov[14] = cov[21] = cov[28] = UNOBSERVED_VARIANCE
        cov[35] = self.twist_var_w
        return cov
