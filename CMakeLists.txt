cmake_minimum_required(VERSION 3.0.2)
project(apf_explorer)

find_package(catkin REQUIRED)
catkin_python_setup()
catkin_package()

# Node executables (thin: import apf_explorer.<role>.node and run main()).
catkin_install_python(PROGRAMS
  nodes/sim
  nodes/odometry
  nodes/path_publisher
  nodes/mission_supervisor
  nodes/analyze_bag
  nodes/slam_gmapping
  nodes/map_saver
  nodes/aruco_marker_publisher
  nodes/navigation
  nodes/fault_injector
  nodes/check_config
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

install(DIRECTORY launch config urdf worlds rviz
  DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  # Launch files are checked by test/integration (pytest, driving roslaunch); the
  # ROS-free cores by test/unit. Both run from `make test`.
endif()
