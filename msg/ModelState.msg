# The fields of gazebo_msgs/ModelState (gazebo_msgs is not in Debian): a model's pose and
# twist in reference_frame. apf_explorer's simulator moves the robot only, upright, at
# rest, in the world frame (src/apf_explorer/sim/placement.py says what it refuses).
string model_name            # the robot's name in its URDF (<robot name=...>)
geometry_msgs/Pose pose      # [m], unit quaternion; z is ignored (set down on its wheels)
geometry_msgs/Twist twist    # must be zero
string reference_frame       # '', 'world' or the simulator's ~world_frame (map)
