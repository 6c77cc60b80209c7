# Topics `rosbag record` stores during a mission (record:=true in launch/mission.launch),
# read back by `rosrun apf_explorer analyze_bag` (apf_explorer.analysis). Everything the
# analysis (report chapter 8, Figs. 8 and 15-21) needs, without raw images: a 300 s
# mission is then about 100 MB instead of several GB (640 x 480 rgb8 at 10 Hz alone is
# 9 MB/s). /clock is not recorded: `rosbag play --clock` regenerates it.
# Rates are nominal, in simulated time.

topics:
  # -- odometry and its reference (Figs. 8, 17, 18, 19) --------------------------------
  - /odom                                   # nav_msgs/Odometry, 200 Hz, odometry node
  - /ground_truth/odom                      # nav_msgs/Odometry, 100 Hz, simulator (p3d)
  - /imu                                    # sensor_msgs/Imu, 150 Hz (yaw source, Fig. 19)
  # -- wheels (Figs. 15, 21) -----------------------------------------------------------
  - /diff_wheels/vel                        # std_msgs/Float32MultiArray [l, r] rad/s, 200 Hz
  - /joint_states                           # sensor_msgs/JointState, 50 Hz
  - /left_wheel_velocity_controller/command   # std_msgs/Float64 rad/s, 100 Hz, no header
  - /right_wheel_velocity_controller/command  # std_msgs/Float64 rad/s, 100 Hz, no header
  # -- controller and mission (Fig. 20, outcome) ---------------------------------------
  - /navigation/tracking_error              # std_msgs/Float64, norm of eq. 46 on B [m], 100 Hz
  - /mission/status                         # the navigation node's state line
  - /mission/result                         # std_msgs/String JSON, latched, once at the end: events
  - /aruco_marker_publisher/markers_list    # std_msgs/UInt32MultiArray, ids seen per frame
  # -- lidar, map (Fig. 16) -------------------------------------------------------------
  - /scan                                   # sensor_msgs/LaserScan, 40 Hz, ~3 kB each
  - /map                                    # nav_msgs/OccupancyGrid, latched (mapping node)
  # -- simulator health ----------------------------------------------------------------
  - /sim/contacts                           # std_msgs/UInt32 running count, 10 Hz
  - /sim/real_time_factor                   # std_msgs/Float64, once per simulated second

# Added by record_tf:=true: the frames, to replay the bag in rviz (the analysis reads none
# of them; /tf alone is ~270 messages per simulated second, a fifth of the bag, and the
# recorder's cost is per message).
tf:
  - /tf                                     # odom -> robot_footprint 200 Hz, map -> odom, wheels
  - /tf_static                              # robot_state_publisher's fixed frames, latched

# Added by the launch option that records images (about 9 MB/s of simulated time each).
images:
  - /camera/rgb/image_raw                   # sensor_msgs/Image rgb8 640x480, 10 Hz
  - /aruco_marker_publisher/result          # sensor_msgs/Image, detections drawn, 10 Hz

# The rates [Hz, simulated] the mission's recorder takes these topics at: what the
# analysis reads (plots and mean/max errors over minutes need no more). Their publishers
# send the recorder one message per tick of this rate (apf_explorer.simrate.Thinning);
# every other subscriber, a `rosbag record` of your own included, still gets every
# message. The bag says what it holds on /mission/record_rates. The recorder's cost is
# per message: these take it from ~1,060 to ~420 messages per simulated second.
# mission.launch record_full_rate:=true records every message. bench/rates checks the
# loops' full rates with a recorder of its own.
rates:
  /odom: 50.0                               # of 200
  /ground_truth/odom: 50.0                  # of 100
  /imu: 50.0                                # of 150
  /diff_wheels/vel: 50.0                    # of 200
  /left_wheel_velocity_controller/command: 50.0    # of 100
  /right_wheel_velocity_controller/command: 50.0   # of 100
  /navigation/tracking_error: 50.0          # of 100
  /scan: 10.0                               # of 40
