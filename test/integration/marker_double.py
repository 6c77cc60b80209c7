#!/usr/bin/env python3
"""TEST DOUBLE of the ArUco node, for the navigation integration tests only.

It does not look at any image: it publishes ``/aruco_marker_publisher/markers_list``
(std_msgs/UInt32MultiArray, empty when nothing is readable) at ``~rate`` Hz of simulated
time from the simulator's ground truth (``/ground_truth/odom``, which only tests may
read) and the marker geometry of the world file. A marker counts as read when it is
within ``~read_range`` of the camera (0.2 m ahead of robot_footprint), inside the
camera's horizontal field of view ``~hfov``, facing the camera within
``~facing_limit_deg``, and not hidden by a wall or cylinder. The real node
(apf_explorer.vision) replaces it in mission.launch. Nothing subscribes to the camera,
so the simulator renders no image, which keeps the tests fast.

Usage: marker_double.py _world:=/abs/rooms.world [_read_range:=2.5] [_rate:=10]
"""
import math
import os
import sys

import rospy
from nav_msgs.msg import Odometry
from std_msgs.msg import UInt32MultiArray

from apf_explorer.geometry import quaternion_yaw

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'unit'))
from kinematic_world import Geometry, visible_markers  # noqa: E402


def main():
    from apf_explorer import rosguard
    rosguard.install()      # before init_node: see apf_explorer.rosguard
    rospy.init_node('aruco_marker_publisher')
    world = rospy.get_param('~world')
    read_range = float(rospy.get_param('~read_range', 2.5))
    hfov = float(rospy.get_param('~hfov', 1.047))
    facing = math.radians(float(rospy.get_param('~facing_limit_deg', 60.0)))
    rate_hz = float(rospy.get_param('~rate', 10.0))
    geometry = Geometry.from_world(world)
    pose = [None]

    def on_truth(msg):
        p = msg.pose.pose
        q = p.orientation
        yaw = quaternion_yaw((q.x, q.y, q.z, q.w))
        pose[0] = (p.position.x, p.position.y, yaw)

    rospy.Subscriber('/ground_truth/odom', Odometry, on_truth, queue_size=1)
    pub = rospy.Publisher('/aruco_marker_publisher/markers_list', UInt32MultiArray,
                          queue_size=10)
    rospy.loginfo("marker_double (TEST DOUBLE): markers %s, read range %.2f m",
                  [m.id for m in geometry.markers], read_range)
    rate = rospy.Rate(rate_hz)
    while not rospy.is_shutdown():
        if pose[0] is not None:
            ids = visible_markers(geometry, pose[0], read_range, hfov, facing)
            pub.publish(UInt32MultiArray(data=ids))
        try:
            rate.sleep()
        except rospy.ROSTimeMovedBackwardsException:
            continue
        except rospy.ROSInterruptException:
            break


if __name__ == '__main__':
    main()
