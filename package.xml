<?xml version="1.0"?>
<package format="3">
  <name>apf_explorer</name>
  <version>0.1.0</version>
  <description>
    A differential-drive robot that searches three rooms for an ArUco marker, planned online
    with an artificial potential field and tracked by an input-output linearization
    controller, simulated in PyBullet. A Python re-implementation of a Gazebo/C++ project.
  </description>
  <maintainer email="maintainers@users.noreply.apfexplorer.example">apf_explorer maintainers</maintainer>
  <license>MIT</license>

  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>python3-setuptools</build_depend>
  <build_depend>message_generation</build_depend>
  <exec_depend>message_runtime</exec_depend>

  <depend>std_msgs</depend>
  <depend>std_srvs</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>visualization_msgs</depend>
  <depend>rosgraph_msgs</depend>
  <depend>tf2_msgs</depend>

  <test_depend>rostest</test_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>rosbag</exec_depend>
  <exec_depend>roslaunch</exec_depend>

  <test_depend>rostest</test_depend>
</package>
