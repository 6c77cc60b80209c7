# Wheel velocity controllers (the original's ros_control: velocity PID per wheel, gains
# from the Gazebo ROS control tutorial). Loaded under /sim/wheel_pid.
wheel_pid:
  p: 100.0                 # [N m / (rad/s)] proportional gain
  i: 0.01                  # [N m / rad] integral gain
  d: 10.0                  # [N m s / (rad/s)] derivative gain
  i_clamp: 1.0             # [N m] bound on the integral term
  torque_limit: 3.0        # [N m] motor torque limit per wheel (about where the wheels
                           # would slip)
  effective_inertia: 0.0   # [kg m^2] inertia seen by a wheel; 0 = wheel + half the robot's
                           # mass at the radius
