"""Configuration of the simulation engine (no PyBullet import, so a node can check its
parameters before PyBullet prints its banner).

The engine's parameters are declared once, in :data:`ENGINE_PARAMS` (the simulator
node's ``~params``, config/sim.yaml and config/controllers.yaml; the node's SCHEMA
includes them); :class:`SimConfig`, what the engine takes, is made from them: one field
per parameter with its default (field names in :data:`FIELDS` where they differ).
"""
import dataclasses
import math

from apf_explorer.paramschema import Param

ENGINE_PARAMS = (
    Param('physics_dt', 0.001, float, 's', "physics step", minimum=1e-4, maximum=0.01),
    Param('seed', 0, int, '', "noise seed (lidar, imu)", minimum=0),
    Param('x', 0.0, float, 'm', "spawn x in the world frame (launch arg)"),
    Param('y', 0.0, float, 'm', "spawn y (launch arg)"),
    Param('yaw', 0.0, float, 'rad', "spawn heading (launch arg)"),
    Param('lidar_samples', 720, int, '', "beams per scan", minimum=2),
    Param('lidar_angle_min', -1.57, float, 'rad', "first beam", minimum=-math.pi),
    Param('lidar_angle_max', 1.57, float, 'rad', "last beam", maximum=math.pi),
    Param('lidar_range_min', 0.10, float, 'm', "shortest reading", minimum=0.0),
    Param('lidar_range_max', 30.0, float, 'm', "longest reading", above=0),
    Param('lidar_noise_sd', 0.01, float, 'm', "Gaussian range noise", minimum=0.0),
    Param('lidar_backend', 'analytic', str, '', "analytic: numpy planar ray casting, exact "
          "for worlds of upright boxes/cylinders | pybullet: rayTestBatch on the physics "
          "world", choices=('analytic', 'pybullet')),
    Param('imu_gyro_noise_sd', 0.0, float, 'rad/s', "white noise on the angular velocity",
          minimum=0.0),
    Param('imu_accel_noise_sd', 0.0, float, 'm/s^2', "white noise on the acceleration",
          minimum=0.0),
    Param('imu_yaw_noise_sd', 0.0, float, 'rad', "white noise on the reported yaw",
          minimum=0.0),
    Param('imu_yaw_drift_rate', 0.0, float, 'rad/s', "constant drift of the reported yaw"),
    Param('camera_width', 640, int, 'px', "image width", minimum=1),
    Param('camera_height', 480, int, 'px', "image height", minimum=1),
    Param('camera_hfov', 1.047, float, 'rad', "horizontal field of view", minimum=0.01,
          maximum=3.0),
    Param('camera_near', 0.1, float, 'm', "near clipping distance", above=0),
    Param('camera_far', 20.0, float, 'm', "far clipping distance", above=0),
    Param('camera_renderer', 'raycast', str, '', "raycast: numpy, one planar ray per image "
          "column (sim/raycam.py) | pybullet: TinyRenderer", choices=('raycast', 'pybullet')),
    Param('texture_filter', 'anisotropic', str, '', "raycast's texture sampling: nearest "
          "(TinyRenderer's nearest texel) | anisotropic (rip-mapped bilinear, the footprint's "
          "own shape) | trilinear (mip-mapped bilinear)",
          choices=('nearest', 'trilinear', 'anisotropic')),
    Param('wheel_friction', 1.0, float, '', "lateral friction coefficient of the driven "
          "wheels", above=0),
    Param('caster_stiffness', 2e4, float, 'N/m', "soft caster contacts' stiffness",
          minimum=0.0),
    Param('caster_damping', 500.0, float, 'N s/m', "soft caster contacts' damping",
          minimum=0.0),
    Param('merge_fixed_links', True, bool, '', "lump the URDF's fixed-joint links into "
          "their parents, as Gazebo does (the body, two wheels and two swivel casters; false: "
          "nine links)"),
    # the wheel velocity PIDs (config/controllers.yaml)
    Param('wheel_pid/p', 100.0, float, 'N m / (rad/s)', "proportional gain", minimum=0.0),
    Param('wheel_pid/i', 0.01, float, 'N m / rad', "integral gain", minimum=0.0),
    Param('wheel_pid/d', 10.0, float, 'N m s / (rad/s)', "derivative gain", minimum=0.0),
    Param('wheel_pid/i_clamp', 1.0, float, 'N m', "bound on the integral term",
          minimum=0.0),
    Param('wheel_pid/torque_limit', 3.0, float, 'N m', "motor torque limit per wheel",
          above=0),
    Param('wheel_pid/effective_inertia', 0.0, float, 'kg m^2', "inertia seen by a wheel; "
          "0 = wheel + half the robot's mass at the radius", minimum=0.0),
)

#: parameter -> SimConfig field, where they differ
FIELDS = {'x': 'spawn_x', 'y': 'spawn_y', 'yaw': 'spawn_yaw', 'wheel_pid/p': 'pid_p',
          'wheel_pid/i': 'pid_i', 'wheel_pid/d': 'pid_d'}


def field_name(param_name):
    """The SimConfig field of engine parameter ``param_name``."""
    return FIELDS.get(param_name, param_name.split('/')[-1])


SimConfig = dataclasses.make_dataclass(
    'SimConfig',
    [(field_name(p.name), p.kind, p.default) for p in ENGINE_PARAMS]
    + [('contact_check_period', int, 10)],    # [steps] between contact checks
    namespace={'__doc__': "Everything the engine needs, one field per parameter of "
                          "ENGINE_PARAMS with its default (the node fills it from its "
                          "~params), and contact_check_period [steps] between contact "
                          "checks.",
               '__module__': __name__})


def sim_config(values, **extra):
    """A :class:`SimConfig` of the engine parameters' ``values`` ({parameter: value}, e.g.
    the node's ``SCHEMA.read(...).group('engine')``) and ``extra`` fields."""
    return SimConfig(**{field_name(k): v for k, v in values.items()}, **extra)
