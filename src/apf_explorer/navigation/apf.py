"""Online artificial-potential-field (APF) planner, technical report section 6.1.

Rospy-free. Positions are (x, y) in the odometry frame [m], angles [rad], times [s].

* Attractive field, eqs. (17)-(21): conic beyond ``switch_radius`` (1 m) from the goal,
  paraboloidal inside it::

      U_a2 = k_a |e|,    f_a2 = k_a e / |e|      |e| >  1          (17), (18)
      U_a1 = k_a |e|^2,  f_a1 = k_a e            |e| <= 1          (19), (20)

  with e = q_g - q_odom. Both the potential and the force are continuous at |e| = 1
  (eq. 21). Note that (20) is the gradient of k_a |e|^2 / 2, not of (19); we follow the
  equations as printed: the force, which moves the robot, is (20), and the potential,
  which only enters the local-minimum test (35), is (19).
* Repulsive field, eqs. (22)-(29): every lidar return in a sector ahead of the robot
  (90 degrees wide) is a "fake obstacle" at (24); each one nearer than eta_0 adds::

      U_r,i = k_r / gamma (1/eta_i - 1/eta_0)^gamma                               (25)
      f_r,i = k_r / eta_i^2 (1/eta_i - 1/eta_0)^(gamma - 1) (q - q_obst,i) / eta_i  (26), (27)

  summed over the p obstacles (28), (29). The original C++ code wrote the 1/gamma of
  (25) as the integer division 1/2 (= 0, so U_r was always 0) and hard-coded the
  exponent of (26) as 1; we follow the report: k_r / gamma with a real division and
  gamma - 1 as the exponent (equal to 1 for the report's gamma = 2).
  The ray angles are eq. (23) written with the scan's own angle_min instead of
  -pi/2, and the obstacle points are placed from the lidar's mounting pose on the
  robot (0.15 m ahead of the centre in this robot) rather than from the robot's centre
  as the report's (24) does; eta_i (22) is then the true distance from the robot.
* Total field and double integration, eqs. (30)-(34)::

      U_t = U_a + sum U_r,i                                   (30)
      f_t = f_a + sum f_r,i                                   (31)
      a   = f_t - k q_dot          (damping, eq. 34)
      sp_v[k+1] = sp_v[k] + a dt                              (32)
      sp_q[k+1] = sp_q[k] + sp_v[k] dt                        (33)

  q_dot is the robot's velocity in the odometry frame (from /odom's pose yaw and its
  child-frame twist). ``max_speed`` optionally clamps |sp_v| (anti wind-up when the
  robot cannot follow; the report had none: 0 disables it).
* Local minimum, eq. (35): |f_t| < 0.05 and U_t > 0.5 and not at the start of the
  navigation, here "at least ``lm_grace`` seconds since the last reset", held for
  ``lm_persist`` seconds (0 = a single cycle, as the report).
"""
import math
from dataclasses import dataclass

import numpy as np


@dataclass
class ApfGains:
    """Gains and thresholds of the planner; the defaults are the report's (section 6.1.4,
    eqs. 21, 25, 35; dt the 10 ms sample time), as config/navigation.yaml's
    ``profiles: report`` (held equal by test_paramschema)."""
    k_a: float = 1.6            # attractive gain, eqs. (17)-(20)
    k_r: float = 0.08           # repulsive gain, eqs. (25), (26)
    k_d: float = 2.5            # damping gain k, eq. (34) [1/s]
    eta_0: float = 2.0          # range of influence [m]
    gamma: float = 2.0          # repulsive exponent, eq. (25)
    sector: float = math.pi / 2.0   # full width of the sector ahead [rad]
    switch_radius: float = 1.0  # conic <-> paraboloid switch, eq. (21) [m]
    dt: float = 0.01            # nominal sample time [s]
    max_speed: float = 0.0      # clamp of |sp_v| [m/s]; 0 = none (report)
    lm_force: float = 0.05      # eq. (35): |f_t| below this ...
    lm_potential: float = 0.5   # ... and U_t above this
    lm_grace: float = 1.0       # [s] after a reset before eq. (35) may fire
    lm_persist: float = 0.0     # [s] eq. (35) must hold this long (0 = one cycle)


def attractive(position, goal, k_a, switch_radius=1.0):
    """Attractive force and potential at ``position`` toward ``goal``, eqs. (17)-(21).

    Returns (force (2,), potential). Conic beyond ``switch_radius``, paraboloidal inside.
    """
    e = np.asarray(goal, dtype=float) - np.asarray(position, dtype=float)
    dist = float(math.hypot(e[0], e[1]))
    if dist > switch_radius:
        return k_a * e / dist, k_a * dist                   # (18), (17)
    return k_a * e, k_a * dist * dist                        # (20), (19)


def scan_obstacles(ranges, angle_min, angle_increment, pose, laser_pose=(0.0, 0.0, 0.0),
                   sector=math.pi / 2.0, range_min=0.0, range_max=float('inf')):
    """World points of the lidar returns in the sector ahead, eqs. (23), (23.1), (24).

    ``ranges`` [m] as in sensor_msgs/LaserScan (inf / nan / out of [range_min,
    range_max] = no return); ``pose`` (x, y, yaw) of the robot in the odometry frame
    when the scan was taken; ``laser_pose`` (x, y, yaw) of the lidar in the robot frame.
    A ray is kept when its direction, relative to the robot's heading, is within
    +-sector/2. Returns an (N, 2) array.
    """
    r = np.asarray(ranges, dtype=float)
    i = np.arange(r.size)
    rel = angle_min + i * angle_increment + laser_pose[2]    # (23) without the yaw
    keep = (np.isfinite(r) & (r >= range_min) & (r <= range_max)
            & (np.abs(rel) <= sector / 2.0 + 1e-9))
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    lx = x + c * laser_pose[0] - s * laser_pose[1]
    ly = y + s * laser_pose[0] + c * laser_pose[1]
    ang = rel[keep] + yaw                                    # (23)
    rk = r[keep]
    return np.column_stack((lx + rk * np.cos(ang), ly + rk * np.sin(ang)))   # (24)


def repulsive(position, obstacles, k_r, eta_0, gamma=2.0):
    """Repulsive force and potential of the fake obstacles nearer than eta_0.

    Eqs. (22), (25)-(29). ``obstacles`` is an (N, 2) array of points. Returns
    (force (2,), potential, p = number of obstacles inside eta_0, nearest distance or inf).
    """
    q = np.asarray(position, dtype=float)
    pts = np.asarray(obstacles, dtype=float).reshape(-1, 2)
    if pts.size == 0:
        return np.zeros(2), 0.0, 0, float('inf')
    diff = q - pts                                           # q_robot - q_obstacle
    eta = np.hypot(diff[:, 0], diff[:, 1])                   # (22)
    near = (eta < eta_0) & (eta > 1e-6)
    nearest = float(eta.min())
    if not np.any(near):
        return np.zeros(2), 0.0, 0, nearest
    eta, diff = eta[near], diff[near]
    term = 1.0 / eta - 1.0 / eta_0
    potential = float(np.sum(k_r / gamma * term ** gamma))  # (25), (28)
    mag = k_r / eta ** 2 * term ** (gamma - 1.0)             # (26)
    grad = diff / eta[:, None]                               # (27)
    force = np.sum(mag[:, None] * grad, axis=0)              # (29)
    return force, potential, int(eta.size), nearest


@dataclass
class ApfStep:
    """What one planner cycle computed (forces are accelerations [m/s^2])."""
    f_a: np.ndarray
    f_r: np.ndarray
    f_t: np.ndarray          # eq. (31), without damping
    accel: np.ndarray        # f_t - k q_dot, integrated by (32)
    u_a: float
    u_r: float
    u_t: float               # eq. (30)
    obstacles: int           # p
    nearest: float           # nearest fake obstacle [m] (inf if none)
    sp_q: np.ndarray         # position setpoint after this cycle
    sp_v: np.ndarray         # velocity setpoint after this cycle
    local_minimum: bool      # eq. (35) (with the grace and persistence rules)


class ApfPlanner:
    """The report's online APF planner: forces -> velocity and position setpoints.

    Call :meth:`reset` with the robot's position before the first :meth:`step`, and
    whenever the setpoints must restart from the robot (new goal after a rotation, end
    of a local-minimum manoeuvre: "the velocity setpoint is set to 0, the position one
    to the current position").
    """

    def __init__(self, gains=None):
        self.gains = gains or ApfGains()
        self.sp_q = np.zeros(2)
        self.sp_v = np.zeros(2)
        self.since_reset = 0.0      # [s] integrated time since the last reset
        self._lm_time = 0.0         # [s] how long eq. (35) has held

    def reset(self, position):
        self.sp_q = np.array(position, dtype=float)
        self.sp_v = np.zeros(2)
        self.since_reset = 0.0
        self._lm_time = 0.0

    def fields(self, position, goal, obstacles, eta_0=None):
        """Attractive + repulsive fields at ``position`` (no state change); ``eta_0``
        overrides the gains' range of influence [m] (None: the gains')."""
        g = self.gains
        f_a, u_a = attractive(position, goal, g.k_a, g.switch_radius)
        f_r, u_r, p, nearest = repulsive(position, obstacles, g.k_r,
                                         g.eta_0 if eta_0 is None else eta_0, g.gamma)
        return f_a, u_a, f_r, u_r, p, nearest

    def step(self, position, velocity, goal, obstacles, dt=None, eta_0=None, max_speed=None):
        """One cycle: fields at the robot's ``position`` with its world ``velocity``;
        total field, damping and double integration, eqs. (30)-(34), and the
        local-minimum test, eq. (35).

        ``dt`` defaults to the nominal sample time; ``eta_0`` [m] and ``max_speed`` [m/s]
        override the gains' range of influence and setpoint speed clamp for this cycle
        (the mission's global fallback: the planned path keeps away from obstacles, the
        APF only repels what comes near). Returns an :class:`ApfStep`.
        """
        g = self.gains
        dt = g.dt if dt is None else dt
        f_a, u_a, f_r, u_r, p, nearest = self.fields(position, goal, obstacles, eta_0)
        f_t = f_a + f_r                                           # (31)
        u_t = u_a + u_r                                           # (30)
        accel = f_t - g.k_d * np.asarray(velocity, dtype=float)  # (34)
        old_v = self.sp_v
        new_v = old_v + accel * dt                                # (32)
        clamp = g.max_speed if max_speed is None else max_speed
        if clamp > 0.0:
            speed = math.hypot(new_v[0], new_v[1])
            if speed > clamp:
                new_v = new_v * (clamp / speed)
        self.sp_q = self.sp_q + old_v * dt                        # (33)
        self.sp_v = new_v
        self.since_reset += dt
        fired = (math.hypot(f_t[0], f_t[1]) < g.lm_force and u_t > g.lm_potential
                 and self.since_reset >= g.lm_grace)              # (35)
        self._lm_time = self._lm_time + dt if fired else 0.0
        local_min = fired and self._lm_time >= g.lm_persist - 1e-9
        return ApfStep(f_a, f_r, f_t, accel, u_a, u_r, u_t, p, nearest,
                       self.sp_q.copy(), self.sp_v.copy(), local_min)
