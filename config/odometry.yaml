# Parameters of the odometry node (apf_explorer.odometry.node.OdometryNode), loaded
# into its private namespace by launch/odometry.launch. Technical report chapter 4.

# -- loop ----------------------------------------------------------------------------
rate: 200.0              # [Hz] loop rate in simulated time; Ts is the measured time between
                         # iterations, so a skipped tick is integrated over 2/rate. The
                         # report's 200 Hz, twice the controller's
stale_timeout: 0.2       # [s] no encoder (or, with yaw_source imu, IMU) message for this long
                         # in simulated time holds the pose
warn_period: 2.0         # [s] throttle period of the repeated warnings
max_wheel_speed: 100.0   # [rad/s] an encoder speed beyond this is absurd: the message is
                         # refused as missing data (10 m/s at r 0.1 m)
quaternion_tolerance: 0.1  # [-] an IMU orientation whose norm is farther than this from 1
                         # (or not finite) is refused as missing data

# -- yaw source ------------------------------------------------------------------------
yaw_source: imu          # imu (yaw from the IMU orientation, relative to the first IMU
                         # message, plus initial_yaw) or encoders (passive odometry, eq.
                         # 10); set by the launch arg odometry:=imu|passive

# -- geometry: robot_description's (the URDF's), read once at start-up -------------------
wheel_radius: 0.0        # [m] radius of both driven wheels; 0 = robot_description's, a value
                         # overrides it (a calibration)
wheel_separation: 0.0    # [m] wheelbase, the distance between the wheels' contact lines; 0 =
                         # robot_description's, a value overrides it (a calibration)

# -- UMBmark calibration (apf_explorer.odometry.umbmark); 1.0 = none ------------------
wheelbase_factor: 1.0    # [-] UMBmark E_b: effective wheelbase = E_b * wheel_separation
left_radius_factor: 1.0  # [-] UMBmark c_L: left wheel radius = c_L * wheel_radius
right_radius_factor: 1.0 # [-] UMBmark c_R: right wheel radius = c_R * wheel_radius
calibration_file: ""     # YAML written by umbmark.write_calibration_yaml; when set, its
                         # three factors replace the three above

# -- initial pose in the odom frame (report eqs. 11-13) ------------------------------
initial_x: 0.0           # [m] initial pose in the odom frame, eq. 11
initial_y: 0.0           # [m] eq. 12
initial_yaw: 0.0         # [rad] eq. 13

# -- frames (REP 105) ---------------------------------------------------------------------
odom_frame: odom               # header.frame_id of /odom and the tf parent
base_frame: robot_footprint    # child_frame_id of /odom and the tf child

# -- covariance (diagonal; grows with what has been driven) --------------------------
# var_x = var_y = cov_initial_xy + cov_k_distance * distance travelled
# var_yaw = cov_initial_yaw + cov_k_angle * |angle turned|     (yaw_source encoders)
# var_yaw = cov_initial_yaw + cov_imu_yaw_rate * time          (yaw_source imu)
cov_initial_xy: 1.0e-6   # [m^2] initial variance of x and y
cov_initial_yaw: 1.0e-6  # [rad^2] initial variance of the yaw
cov_k_distance: 1.0e-3   # [m^2/m] growth of var_x, var_y per metre driven: sigma ~ 3 cm
                         # after 1 m, ~ 0.3 m after 100 m
cov_k_angle: 2.0e-3      # [rad^2/rad] growth of var_yaw per radian turned (yaw_source
                         # encoders): sigma ~ 0.11 rad (6 deg) after one full turn
cov_imu_yaw_rate: 1.0e-6 # [rad^2/s] growth of var_yaw per second (yaw_source imu: the
                         # IMU's drift): sigma ~ 0.018 rad after 316 s
twist_var_v: 1.0e-4      # [(m/s)^2] variance of vx and vy, constant
twist_var_w: 1.0e-3      # [(rad/s)^2] variance of wz, constant
