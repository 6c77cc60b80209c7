"""Configuration of the simulation engine (no PyBullet import, so a node can check its
parameters before PyBullet prints its banner)."""
import dataclasses


@dataclasses.dataclass
class SimConfig:
    """Everything the engine needs; the node fills it from ~params (config/sim.yaml)."""
    physics_dt: float = 0.001          # [s] physics step
    spawn_x: float = 0.0               # [m]
    spawn_y: float = 0.0               # [m]
    spawn_yaw: float = 0.0             # [rad]
    seed: int = 0                      # noise seed
    wheel_friction: float = 1.0        # lateral friction of the driven wheels
    caster_stiffness: float = 2e4      # [N/m] soft caster contact (weight stays on the wheels)
    caster_damping: float = 500.0      # [N s/m]
    # wheel PID (config/controllers.yaml)
    pid_p: float = 100.0
    pid_i: float = 0.01
    pid_d: float = 10.0
    torque_limit: float = 3.0          # [N m]
    i_clamp: float = 1.0               # [N m]
    effective_inertia: float = 0.0     # [kg m^2] J per wheel; 0 = from the URDF masses
    # lidar
    lidar_samples: int = 720
    lidar_angle_min: float = -1.57     # [rad]
    lidar_angle_max: float = 1.57      # [rad]
    lidar_range_min: float = 0.10      # [m]
    lidar_range_max: float = 30.0      # [m]
    lidar_noise_sd: float = 0.01       # [m]
    lidar_backend: str = "analytic"    # analytic (planar, upright worlds) | pybullet
    # imu
    imu_gyro_noise_sd: float = 0.0     # [rad/s]
    imu_accel_noise_sd: float = 0.0    # [m/s^2]
    imu_yaw_noise_sd: float = 0.0      # [rad]
    imu_yaw_drift_rate: float = 0.0    # [rad/s]
    # camera
    camera_width: int = 640
    camera_height: int = 480
    camera_hfov: float = 1.047         # [rad]
    camera_near: float = 0.1           # [m]
    camera_far: float = 20.0           # [m]
    camera_renderer: str = "raycast"   # raycast (sim/raycam.py; PyBullet for other worlds) | pybullet
    texture_filter: str = "nearest"  # raycast's texture sampling: trilinear | nearest (raycam)
    contact_check_period: int = 10     # [steps] between contact checks
