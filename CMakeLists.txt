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
  # Launch-level checks a ROS user runs (catkin_make run_tests, or rostest apf_explorer
  # <file>); `make test` runs the first two (test/integration/test_rostest.py). The ROS-free cores
  # are checked by test/unit, the rest of the launches by test/integration (pytest).
  add_rostest(test/rostest/sim_topics.test)
  add_rostest(test/rostest/odometry.test)
  add_rostest(test/rostest/short_mission.test)
endif()
