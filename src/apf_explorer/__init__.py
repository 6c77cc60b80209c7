"""apf_explorer: APF-planned marker search for a differential-drive robot, on ROS 1 and PyBullet."""
