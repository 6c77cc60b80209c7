# Parameters of the odometry node (apf_explorer.odometry.node.OdometryNode), loaded
# into its private namespace by launch/odometry.launch. Technical report chapter 4.

# -- loop ----------------------------------------------------------------------------
rate: 200.0              # [Hz] simulated time; the report's 200 Hz, twice the controller's
stale_timeout: 0.2       # [s] no encoder (or imu, in imu mode) message this long: hold the pose
warn_period: 2.0         # [s] throttle period of repeated warnings
max_wheel_speed: 100.0   # [rad/s] an encoder speed beyond this is absurd (10 m/s at r 0.1 m):
                         # such a diff_wheels/vel message is refused as missing data
quaternion_tolerance: 0.1  # [-] an imu orientation whose norm is farther than this from 1
                         # (or not finite) is refused as missing data

# -- yaw source ------------------------------------------------------------------------
yaw_source: imu          # imu | encoders; set by the launch arg odometry:=imu|passive

# -- geometry (the URDF's) --------------------------------------------------------------
wheel_radius: 0.1        # [m] nominal radius of both driven wheels
wheel_separation: 0.4    # [m] nominal wheelbase (distance between wheel contact lines)

# -- UMBmark calibration (apf_explorer.odometry.umbmark); 1.0 = none ------------------
wheelbase_factor: 1.0    # [-] E_b: effective wheelbase = E_b * wheel_separation
left_radius_factor: 1.0  # [-] c_L: left wheel radius = c_L * wheel_radius
right_radius_factor: 1.0 # [-] c_R: right wheel radius = c_R * wheel_radius
calibration_file: ""     # YAML from umbmark.write_calibration_yaml; overrides the 3 factors

# -- initial pose in the odom frame (report eqs. 11-13) ------------------------------
initial_x: 0.0           # [m]
initial_y: 0.0           # [m]
initial_yaw: 0.0         # [rad]

# -- frames (REP 105) ---------------------------------------------------------------------
odom_frame: odom               # header.frame_id of /odom and tf parent
base_frame: robot_footprint    # child_frame_id of /odom and tf child

# -- covariance (diagonal; grows with what has been driven) --------------------------
# var_x = var_y = cov_initial_xy + cov_k_distance * distance travelled
# var_yaw = cov_initial_yaw + cov_k_angle * |angle turned|     (yaw_source encoders)
# var_yaw = cov_initial_yaw + cov_imu_yaw_rate * time          (yaw_source imu)
cov_initial_xy: 1.0e-6   # [m^2]
cov_initial_yaw: 1.0e-6  # [rad^2]
cov_k_distance: 1.0e-3   # [m^2/m]     i.e. sigma ~ 3 cm after 1 m, ~ 0.3 m after 100 m
cov_k_angle: 2.0e-3      # [rad^2/rad] i.e. sigma ~ 0.11 rad (6 deg) after one full turn
cov_imu_yaw_rate: 1.0e-6 # [rad^2/s]   IMU yaw drift, i.e. sigma ~ 0.018 rad after 316 s
twist_var_v: 1.0e-4      # [(m/s)^2] vx and vy, constant
twist_var_w: 1.0e-3      # [(rad/s)^2] wz, constant
