# Simulator node (~params of /sim), standing in for Gazebo and its plugins.
physics_dt: 0.001          # [s] physics step (Gazebo's 1 ms)
clock_rate: 100.0          # [Hz sim] /clock publication: the rate of the loops that wake on it
                           # (planner and controller 100 Hz), the recorder's and rviz's time
coarse_clock_rate: 20.0    # [Hz sim] sim/coarse_clock: the same time for the nodes that need
                           # no more (mission.launch remaps the /clock of the ArUco node, the
                           # robot_state_publisher, paths and supervisor here): every
                           # node receives every tick of its clock, which costs CPU in each
fine_clock_rate: 200.0     # [Hz sim] sim/fine_clock: the same for the 200 Hz odometry (its
                           # /clock is remapped here). The lockstep holds at the finest tick
synchronous_publishing: true  # send clock, sensors and ground truth from the simulator's loop
                           # (rospy queue_size None) instead of one hand-over thread per
                           # subscriber (not measured on its own: see bench/rtf); false:
                           # rospy's queued publishers (a stalled subscriber never blocks)
real_time_factor: 1.0      # pacing: 1 real time, 0 as fast as possible, 2 twice as fast
command_timeout: 0.5       # [s sim] a wheel whose last finite command (its wheel topic or
                           # cmd_vel, whichever came last) is older than this is set to 0
                           # (diff_drive_controller's cmd_vel_timeout, 0.5 s): a dead
                           # commander, or one sending only NaN/inf, stops the robot; 0 = never.
                           # cmd_vel is converted with the URDF's nominal wheel radius and
                           # separation (robot_xacro), not the true_wheel_* below
gui: false                 # PyBullet window (needs a display)
seed: 0                    # noise seed (lidar, imu)
robot_xacro: ""            # robot description xacro; "" = urdf/robot.urdf.xacro (the nominal
                           # geometry; the true one: the true_wheel_* parameters below)
world_frame: map           # frame of /sim/world_markers and ground truth (world == map at start)
base_frame: robot_footprint  # child frame of the ground truth

# Lockstep (sim/lockstep.py): hold simulated time while one of these topics' header
# stamps lags by more than the slack, so starved nodes never miss ticks. Empty: free
# running, as Gazebo. mission.launch sets /odom and the navigation's setpoints.
lockstep_topics: []        # hold simulated time while one of these topics' header stamps
                           # lags by more than the slack; empty: free running
lockstep_frame_topics: []  # lockstep topics published once per camera frame (a vision
                           # node's frame-processed stamp; not also in lockstep_topics):
                           # their slack is one camera period more, so time is held the
                           # slack past the frame the node is working on, and its
                           # one-frame queue drops none. mission.launch sets
                           # the ArUco node's ~processed: every frame is detected, as on an
                           # idle machine, however loaded the machine is
lockstep_slack: 0.02       # [s sim] how far the simulator may run ahead of each topic
lockstep_timeout: 2.0      # [s wall] a topic silent this long is ignored until it returns
startup_timeout: 20.0      # [s wall] with lockstep topics, time starts once their publishers
                           # are connected to the simulator and every subscriber of its
                           # topics is connected, or after this long (0: at once)
lockstep_rate: 100.0       # [Hz sim] the rate asked of those topics' publishers
                           # (apf_explorer.simrate.request_rates; 0 = every message): one
                           # stamp per 10 ms is plenty for a 20 ms slack

# Spawn pose (launch args x y yaw); the base of the mission is the origin.
x: 0.0                     # [m] spawn x in the world frame (launch arg)
y: 0.0                     # [m] spawn y (launch arg)
yaw: 0.0                   # [rad] spawn heading (launch arg)

# Publication rates in simulated time
encoder_rate: 200.0        # [Hz] /diff_wheels/vel (the odometry samples at 200 Hz)
joint_states_rate: 50.0    # [Hz] /joint_states (joint_state_controller)
ground_truth_rate: 100.0   # [Hz] /ground_truth/odom (p3d plugin)
imu_rate: 150.0            # [Hz] /imu
scan_rate: 40.0            # [Hz] /scan
camera_rate: 10.0          # [Hz] /camera/* (rendered only while someone subscribes)
contacts_rate: 10.0        # [Hz] /sim/contacts

# Hokuyo lidar (original: 720 rays over -1.57..1.57, 0.10..30 m, noise sd 0.01)
lidar_samples: 720         # beams per scan
lidar_angle_min: -1.57     # [rad] first beam
lidar_angle_max: 1.57      # [rad] last beam
lidar_range_min: 0.10      # [m] shortest reading
lidar_range_max: 30.0      # [m] longest reading
lidar_noise_sd: 0.01       # [m] Gaussian range noise
lidar_backend: analytic    # analytic: numpy planar ray casting, exact for worlds of upright
                           # boxes/cylinders | pybullet: rayTestBatch on the physics world.
                           # analytic is ~10x faster; the sim falls back to pybullet for any
                           # other world

# IMU noise (off by default; the fault-injection tests switch it on)
imu_gyro_noise_sd: 0.0     # [rad/s] white noise on the angular velocity
imu_accel_noise_sd: 0.0    # [m/s^2] white noise on the acceleration
imu_yaw_noise_sd: 0.0      # [rad] white noise on the reported yaw
imu_yaw_drift_rate: 0.0    # [rad/s] constant drift of the reported yaw

# RGB-D camera (original: 640 x 480, horizontal FOV 1.047 rad, clip 0.1..20)
camera_width: 640          # [px] image width
camera_height: 480         # [px] image height
camera_hfov: 1.047         # [rad] horizontal field of view
camera_near: 0.1           # [m] near clipping distance
camera_far: 20.0           # [m] far clipping distance
camera_renderer: raycast   # raycast: numpy, one planar ray per image column (sim/raycam.py)
                           # | pybullet: TinyRenderer. raycast: the same image as PyBullet's
                           # but for cylinders, 6-7.5 ms CPU a frame here (TinyRenderer
                           # 124-133 ms, loaded); the sim falls back to pybullet, with a log
                           # line, for a world of other shapes
texture_filter: anisotropic # raycast's texture sampling: nearest (TinyRenderer's nearest
                           # texel) | anisotropic (rip-mapped bilinear, the footprint's own
                           # shape) | trilinear (mip-mapped bilinear). anisotropic: each
                           # pixel averages its own footprint, long across a face seen
                           # obliquely, as a GPU's anisotropic filtering (the ArUco node's
                           # perspective_remove_ignored_margin_per_cell 0.3 goes with it);
                           # against TinyRenderer supersampled 8 x 8 the nearest of the
                           # three (test_texture_filter), 5.0 ms a frame against nearest's
                           # 3.6 (bench/camera_cost). nearest: unfiltered, PyBullet's
                           # renderer's image; markers read further than a filtering
                           # renderer would (README, ArUco). trilinear: GL_LINEAR_MIPMAP_
                           # LINEAR, one square level, blurs oblique faces along the rows
camera_process: false      # true: render in a second process (the other core) while the
                           # simulation runs on; false: in the simulator's loop at the tick
camera_latency: 0.005      # [s sim] with camera_process: a frame is published exactly this
                           # long after its stamp (the time of its pose), the simulation
                           # waiting there for it if it is not drawn yet; never earlier

# True robot geometry, to reproduce systematic odometry errors on purpose (report ch. 4,
# UMBmark). 0 = nominal (the URDF's: separation 0.4 m, radii 0.1 m). The odometry keeps
# using the nominal values of config/odometry.yaml.
true_wheel_separation: 0.0 # [m] true wheelbase; 0 = nominal
true_left_wheel_radius: 0.0  # [m] true left wheel radius; 0 = nominal
true_right_wheel_radius: 0.0 # [m] true right wheel radius; 0 = nominal
wheel_friction: 1.0        # lateral friction coefficient of the driven wheels
# Soft caster contacts: the weight stays on the driven wheels (rigid casters took 90 % of
# it: the wheels slipped)
caster_stiffness: 20000.0  # [N/m] soft caster contacts' stiffness
caster_damping: 500.0      # [N s/m] soft caster contacts' damping
merge_fixed_links: true    # lump the URDF's fixed-joint links into their parents, as Gazebo does (the body, two wheels and two swivel casters; false: nine links)
